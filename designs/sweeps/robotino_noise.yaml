# The noise ratio Sigma_w / Sigma_v of designs/robotino.yaml, recovered from the paper's nominal
# gamma_ry = 6.2406 (the paper publishes gamma_ry, not the noise covariances).
#
#   cpsdesign sweep designs/sweeps/robotino_noise.yaml -o results-noise
#
# process_cov is set equal to measurement_cov (1e-4 I), so the scale factor of process_cov IS the
# ratio. The search starts from the bracket [0.05, 0.5]; each round synthesizes 4 equally spaced
# interior points of the bracket at once (one Dask task each) and keeps the fifth of it in which
# gamma_r_y.nominal - 6.2406 changes sign (the ends are evaluated in the first round too), so 6
# rounds shrink the width 0.45 to 0.45 / 5^6 = 2.9e-5 <= 1e-4: the ratio is bracketed to 1e-4 by
# 2 + 6 x 4 = 26 synth runs (verify is off: only the design's gamma is needed). The summary reports
# the final bracket and the linear interpolation of the crossing in it. Measured: [0.1872608,
# 0.1872896], interpolated 0.187279; the plant file's hand-found 0.18728 lies inside.
base: ../robotino.yaml
set:
  plant.noise.process_cov: [[1.0e-4, 0, 0], [0, 1.0e-4, 0], [0, 0, 1.0e-4]]
search:
  path: plant.noise.process_cov
  label: noise_ratio
  scale: [0.05, 0.5]
  target: {column: gamma_r_y.nominal, value: 6.2406}
  tolerance: 1.0e-4
  points_per_round: 4
verify: false
summary:
  objectives: [{column: gamma_r_y.nominal, sense: target, target: 6.2406}]
