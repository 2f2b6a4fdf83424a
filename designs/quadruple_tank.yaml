# Quadruple-tank process (K. H. Johansson, "The quadruple-tank process: a multivariable
# laboratory process with an adjustable zero", IEEE Trans. Control Syst. Technol. 8(3),
# 456-465, 2000): the continuous-time linearized model of its eq. (3) at the minimum-phase
# operating point P-, from its parameters (A1 = A3 = 28 cm^2, A2 = A4 = 32 cm^2, a1 = a3 =
# 0.071 cm^2, a2 = a4 = 0.057 cm^2, g = 981 cm/s^2, h0 = 12.4, 12.7, 1.8, 1.4 cm, k1 = 3.33,
# k2 = 3.35 cm^3/Vs, gamma1 = 0.70, gamma2 = 0.60, kc = 0.50 V/cm): time constants
# T_i = A_i / a_i sqrt(2 h0_i / g) = 62.70, 90.34, 23.89, 29.99 s, A = [[-1/T1, 0, A3/(A1 T3), 0],
# [0, -1/T2, 0, A4/(A2 T4)], [0, 0, -1/T3, 0], [0, 0, 0, -1/T4]], B = [[gamma1 k1/A1, 0],
# [0, gamma2 k2/A2], [0, (1 - gamma2) k2/A3], [(1 - gamma1) k1/A4, 0]], C = kc [I 0] (printed to
# 10 digits). Sampled by synth with a zero-order hold at sample_time = 1 s. Inputs: pump
# voltages [V]; outputs: level sensors of the two lower tanks [V]. Noise levels and the Q
# parameters are this project's choice (the paper's style: Q_uMC Q_r2 = -1.5 I nominal, -900 I
# reconfigured); the process noise intensity 1e-4 I is the earlier discrete 1e-4 I per 1 s
# sample, measurement_cov the covariance of one sampled measurement.
name: quadruple-tank
plant:
  continuous: true
  A: [[-0.01594810112, 0, 0.04185849126, 0],
      [0, -0.01106987005, 0, 0.03334113388],
      [0, 0, -0.04185849126, 0],
      [0, 0, 0, -0.03334113388]]
  B: [[0.08325, 0],
      [0, 0.0628125],
      [0, 0.04785714286],
      [0.03121875, 0]]
  C: [[0.5, 0, 0, 0], [0, 0.5, 0, 0]]
  noise:
    process_intensity: [[1.0e-4, 0, 0, 0], [0, 1.0e-4, 0, 0], [0, 0, 1.0e-4, 0], [0, 0, 0, 1.0e-4]]
    measurement_cov: [[1.0e-3, 0], [0, 1.0e-3]]
  faults:
    F_f: [[1], [0]]          # offset of level sensor 1 (an output fault: unchanged by sampling)
design:
  sample_time: 1.0
  discretization: zoh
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
