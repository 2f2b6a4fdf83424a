# Inverted pendulum on a cart (K. Ogata, "Modern Control Engineering", 5th ed., Prentice
# Hall 2010, Example 12-6: M = 2 kg, m = 0.1 kg, l = 0.5 m, g = 9.81 m/s^2), linearized about
# the upright position, states [theta, theta_dot, x, x_dot], input: the force on the cart [N].
# Discretized by a zero-order hold with dt = 0.02 s (scipy.signal.cont2discrete).
# Open-loop unstable (eigenvalue 1.095) with a double integrator on the unit circle; three
# outputs for one input (n_y != n_u): the angle, the cart position, and a cart accelerometer
# x_ddot = -m g / M theta + u / M, whose direct feedthrough makes D != 0. Noise levels and the
# Q parameters are this project's choice.
name: cart-pendulum
plant:
  dt: 0.02
  A: [[1.004123, 0.02002748, 0.0, 0.0],
      [0.4125861, 1.004123, 0.0, 0.0],
      [-9.816738e-05, -6.542695e-07, 1.0, 0.02],
      [-9.823479e-03, -9.816738e-05, 0.0, 1.0]]
  B: [[-0.0002], [-0.020027], [0.0001], [0.010001]]
  C: [[1, 0, 0, 0], [0, 0, 1, 0], [-0.4905, 0, 0, 0]]
  D: [[0], [0], [0.5]]
  noise:
    process_cov: [[1.0e-6, 0, 0, 0], [0, 1.0e-6, 0, 0], [0, 0, 1.0e-6, 0], [0, 0, 0, 1.0e-6]]
    measurement_cov: [[1.0e-5, 0, 0], [0, 1.0e-5, 0], [0, 0, 1.0e-3]]
design:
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
  switch_off: {horizon: 3000}   # 60 s at dt = 0.02 s: the slow post-filter modes must decay (A_R^horizon ~ 0)
  stealthy:
    Psi: {gain: [[0.05, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
