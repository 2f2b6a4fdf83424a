# Inverted pendulum on a cart (K. Ogata, "Modern Control Engineering", 5th ed., Prentice
# Hall 2010, Example 12-6: M = 2 kg, m = 0.1 kg, l = 0.5 m, g = 9.81 m/s^2), linearized about
# the upright position, states [theta, theta_dot, x, x_dot], input: the force on the cart [N].
# Given in Ogata's continuous-time form (A: (M + m) g / (M l) = 20.601, -m g / M = -0.4905;
# B: -1 / (M l), 1 / M) and sampled by synth with a zero-order hold at sample_time = 0.02 s.
# Open-loop unstable (sampled eigenvalue 1.095) with a double integrator (on the unit circle
# after sampling); three outputs for one input (n_y != n_u): the angle, the cart position, and
# a cart accelerometer x_ddot = -m g / M theta + u / M, whose direct feedthrough makes D != 0.
# Noise levels and the Q parameters are this project's choice: the process noise intensity
# 5e-5 I is the earlier discrete 1e-6 I per sample divided by the sample time; measurement_cov
# is the covariance of one sampled measurement.
name: cart-pendulum
plant:
  continuous: true
  A: [[0, 1, 0, 0],
      [20.601, 0, 0, 0],
      [0, 0, 0, 1],
      [-0.4905, 0, 0, 0]]
  B: [[0], [-1], [0], [0.5]]
  C: [[1, 0, 0, 0], [0, 0, 1, 0], [-0.4905, 0, 0, 0]]
  D: [[0], [0], [0.5]]
  noise:
    process_intensity: [[5.0e-5, 0, 0, 0], [0, 5.0e-5, 0, 0], [0, 0, 5.0e-5, 0], [0, 0, 0, 5.0e-5]]
    measurement_cov: [[1.0e-5, 0, 0], [0, 1.0e-5, 0], [0, 0, 1.0e-3]]
design:
  sample_time: 0.02
  discretization: zoh
  state_feedback:
    lqr: {Q: [[10, 0, 0, 0], [0, 1, 0, 0], [0, 0, 10, 0], [0, 0, 0, 1]], R: [[1]]}
  far: 0.01
  modes:
    nominal:
      Q_r1: {diag: [{num: [0.5], den: [1, -0.5]}, {num: [0.5], den: [1, -0.5]}, {num: [0.5], den: [1, -0.5]}]}
      Q_r2: {gain: [[-0.1], [0.0], [0.0]]}
      Q_uMC: {ss: {A: [[0.5]], B: [[1, 0, 0]], C: [[0.5]], D: [[1, 0, 0]]}}
    # n_u < n_y: (56) fixes Q_r1 only through Q_uMC (I - Q_r2 Q_uMC)^-1 Q_r1 (1 x 3); synth completes
    # the rank of the synthesized Q_r1 in the free directions so that Theorem th6's post-filter exists.
    reconfigured:
      Q_r1: synthesize
      Q_r2: {gain: [[-1.0], [0.0], [0.0]]}
      Q_uMC: {synthesize: {target_gamma: 0.2}}
  switch_off: {horizon: 3000}   # 60 s at sample_time = 0.02 s: the slow post-filter modes must decay (A_R^horizon ~ 0)
  stealthy:
    Psi: {gain: [[0.05, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
