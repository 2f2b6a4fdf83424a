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
