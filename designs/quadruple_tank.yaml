# Quadruple-tank process (K. H. Johansson, "The quadruple-tank process: a multivariable
# laboratory process with an adjustable zero", IEEE Trans. Control Syst. Technol. 8(3),
# 456-465, 2000): the linearized model of its eq. (3) at the minimum-phase operating point
# P- (h0 = 12.4, 12.7, 1.8, 1.4 cm; k1 = 3.33, k2 = 3.35 cm^3/Vs; gamma1 = 0.70,
# gamma2 = 0.60; kc = 0.50 V/cm; time constants 62.7, 90.3, 23.9, 30.0 s), discretized by a
# zero-order hold with dt = 1 s (scipy.signal.cont2discrete). Inputs: pump voltages [V];
# outputs: level sensors of the two lower tanks [V]. Noise levels and the Q parameters are
# this project's choice (the paper's style: Q_uMC Q_r2 = -1.5 I nominal, -900 I reconfigured).
name: quadruple-tank
plant:
  dt: 1.0
  A: [[0.984178, 0.0, 0.040667, 0.0],
      [0.0, 0.988991, 0.0, 0.032610],
      [0.0, 0.0, 0.959005, 0.0],
      [0.0, 0.0, 0.0, 0.967209]]
  B: [[0.082590, 0.000983],
      [0.000513, 0.062466],
      [0.0, 0.046869],
      [0.030704, 0.0]]
  C: [[0.5, 0, 0, 0], [0, 0.5, 0, 0]]
  noise:
    process_cov: [[1.0e-4, 0, 0, 0], [0, 1.0e-4, 0, 0], [0, 0, 1.0e-4, 0], [0, 0, 0, 1.0e-4]]
    measurement_cov: [[1.0e-3, 0], [0, 1.0e-3]]
  faults:
    F_f: [[1], [0]]          # offset of level sensor 1
design:
  state_feedback:
    lqr: {Q: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], R: [[0.1, 0], [0, 0.1]]}
  far: 0.01
  modes:
    nominal:
      Q_r1: {diag: [{num: [1], den: [1, -0.1]}, {num: [1], den: [1, -0.1]}]}
      Q_r2: {diag: [{num: [-0.15, -0.06], den: [1, 0.1]}, {num: [-0.15, -0.045], den: [1, 0.1]}]}
      Q_uMC: {diag: [{num: [10, 1], den: [1, 0.4]}, {num: [10, 1], den: [1, 0.3]}]}
    reconfigured:
      Q_r2: {diag: [{num: [-90, -36], den: [1, 0.1]}, {num: [-90, -27], den: [1, 0.1]}]}
      Q_uMC: {synthesize: {target_gamma: 1.0e-3}}
      Q_r1: synthesize
  switch_off: {s: 30, horizon: 3000, L0: 1.0e-3}   # slow tanks: A_R^horizon must vanish
  stealthy:
    Psi: {gain: [[0.05, 0, 1, 0], [0, 0.05, 0, 1]]}
