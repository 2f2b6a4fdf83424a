# Robotino leader-follower case study ("An experimental study" in the paper).
# A, B and the Q parameters are the paper's. The paper publishes the feedforward T but not
# the LQ weights: F = B^-1 (I - A) - T reproduces T exactly (C = I, D = 0). It does not
# publish the noise covariances: the ratio Sigma_w / Sigma_v = 0.18728 reproduces its
# nominal gamma_ry = 6.2406.
name: robotino-follower
plant:
  dt: 0.1
  A: [[0.428, 0.020, 0.0001],
      [0.026, 0.419, 0.0037],
      [0.284, -0.09, 0.2922]]
  B: [[-0.685e-4, 0.025e-4, 0.655e-4],
      [0.406e-4, -0.803e-4, 0.344e-4],
      [4.012e-4, 3.494e-4, 3.346e-4]]
  C: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
  D: [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
  noise:
    process_cov: [[1.8728e-5, 0, 0], [0, 1.8728e-5, 0], [0, 0, 1.8728e-5]]
    measurement_cov: [[1.0e-4, 0, 0], [0, 1.0e-4, 0], [0, 0, 1.0e-4]]
  faults:
    F_f: [[1], [0], [0]]          # bias on sensor 1
design:
  state_feedback:
    gain: [[-9.088057, 3.499165, -12.459135],
           [-14.705829, 7.023477, -10.324587],
           [-13.434122, 0.478763, -10.424954]]
  far: 0.01
  modes:
    nominal:
      Q_r1: {diag: [{num: [1], den: [1, -0.1]}, {num: [1], den: [1, -0.1]}, {num: [1], den: [1, -0.1]}]}
      Q_r2: {diag: [{num: [-0.15, -0.06], den: [1, 0.1]}, {num: [-0.15, -0.045], den: [1, 0.1]}, {num: [-0.15, -0.03], den: [1, 0.1]}]}
      Q_uMC: {diag: [{num: [10, 1], den: [1, 0.4]}, {num: [10, 1], den: [1, 0.3]}, {num: [10, 1], den: [1, 0.2]}]}
    reconfigured:
      Q_r2: {diag: [{num: [-90, -36], den: [1, 0.1]}, {num: [-90, -27], den: [1, 0.1]}, {num: [-90, -18], den: [1, 0.1]}]}
      Q_uMC: {diag: [{num: [10, 1], den: [1, 0.4]}, {num: [10, 1], den: [1, 0.3]}, {num: [10, 1], den: [1, 0.2]}]}
      Q_r1: synthesize
  switch_off: {s: 30, horizon: 500, L0: 1.0e-4, convention: paper}
  stealthy:
    Psi: {gain: [[0.05, 0, 0, 1, 0, 0], [0, 0.05, 0, 0, 1, 0], [0, 0, 0.05, 0, 0, 1]]}
    schedule: {regular: 15.0, additive: 5.0, multiplicative: 5.0}   # the paper's detector switching period of 25 s
  moving_target:                          # Theorem th1 (the paper gives no modes: a choice of three LQ / Kalman pairs)
    # LQ weights Q = I, R = 1e-6, 1e-7, 1e-8 I: the gains of Q = 1e6, 1e7, 1e8 I, R = I (only the ratio matters),
    # scaled so that Q and B R^-1 B^T (B of order 1e-4) are of comparable size. The gains' condition numbers
    # are 2.9, 3.9, 4.8 (synth warns above 1e4); slycot's dlqr missed the optimum by up to 2e-2 on the old scaling.
    modes:
      - {F: {lqr: {Q: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], R: [[1.0e-6, 0, 0], [0, 1.0e-6, 0], [0, 0, 1.0e-6]]}},
         L: {kalman: {measurement_scale: 4.0}}}
      - {F: {lqr: {Q: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], R: [[1.0e-7, 0, 0], [0, 1.0e-7, 0], [0, 0, 1.0e-7]]}},
         L: {kalman: {measurement_scale: 0.25}}}
      - {F: {lqr: {Q: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], R: [[1.0e-8, 0, 0], [0, 1.0e-8, 0], [0, 0, 1.0e-8]]}},
         L: {kalman: {process_scale: 4.0}}, max_radius: 0.99}
    switching: {rule: random, dwell: 20, seed_source: {env: CPSDESIGN_MTD_SEED}}   # a new mode every 2 s
# The case study's experiments (section "An experimental study"), simulated by `cpsdesign verify`
# and drawn by `cpsdesign report`. Choices where the paper is silent are marked.
scenarios:
  runs: 100
  reference: [0.1, 0.05, 0.02]            # target velocities v_bar (not published: a slow constant choice)
  fault:                                  # "Fault detection and fault-tolerant control"
    fault:
      input: {plant: 0}                   # bias of sensor 1 (plant.faults.F_f)
      signal: {gaussian: {mean: 0.025, var: 1.0e-6}}
      start: 50.0
      end: 200.0                          # kept on through the FTC interval (choice: [50, 125] s read as detection)
    detection: {start: 50.0, end: 125.0}
    reconfiguration: {mode: reconfigured, start: 125.0}
    duration: 200.0
  attack:                                 # eq-attack1 over [50, 150] s
    attacks:
      - {channel: a_uMC, signal: {sinusoid: {amplitude: [0.05, 0, -0.05], omega: 0.6283185307179586}},
         start: 50.0, end: 150.0}         # 0.05 sin(0.2 pi k)
      - {channel: a_ryu, signal: {gaussian: {mean: [0, -0.025, 0], var: [0, 1.0e-10, 0]}},
         start: 50.0, end: 150.0}
    reconfiguration: {mode: reconfigured, start: 100.0, end: 150.0}
    duration: 150.0
  switch:                                 # periodic attacks in [20, 170] s; on/off pattern not published: 25 s / 25 s
    pattern: {start: 20.0, end: 170.0, on_duration: 25.0, off_duration: 25.0}
  traditional:
    reconfiguration: {start: 100.0, end: 150.0}
  stealthy:
    eavesdrop: {start: 5.0, end: 15.0}    # the attacker records r_yu in a regular phase (choice)
    multiplicative: {start: 25.0, end: 50.0}          # Pi_a = -I
    additive:
      a_uMC: {sinusoid: {amplitude: [0.05, 0, -0.05], omega: 0.6283185307179586, offset: [1, 0, 1]}}
      start: 75.0
      end: 100.0
    duration: 100.0
report:
  paper_comparison: true
  outputs: [{name: v_x, unit: m/s}, {name: v_y, unit: m/s}, {name: omega, unit: rad/s}]
