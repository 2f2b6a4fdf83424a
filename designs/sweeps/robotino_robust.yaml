# Does the robotino design survive a 5 % identification error in A?
#
#   cpsdesign sweep designs/sweeps/robotino_robust.yaml -o results-robust
#
# fixed_design: the design of designs/robotino.yaml is synthesized ONCE, at the file's plant, and that
# design (F, L, Sigma_ry, both modes' Q's, thresholds) is evaluated unchanged on 50 seeded members whose
# every entry of plant.A is a (1 + 0.05 u), u ~ U(-1, 1) (the bound: +-5 % per entry). Per member and
# mode: the closed loop's spectral radius, gamma_r_y of problem (56) on the member's factors with the
# nominal F, L, and the false-alarm rates of J_rel and of the attack detector at their nominal thresholds,
# predicted exactly from the member loop's stationary law (with the reference's mean) and measured by
# 20 seeded runs of 2000 samples (docs/sweep.md, "A fixed design over a plant family").
#
# Measured (2 workers, 10 s to 14 s on a shared machine, 0.21 s per member): every member's loop is stable (largest radius 0.4695,
# nominal 0.4482); gamma_r_y of the nominal mode on the members spans [6.150, 6.381] (nominal 6.2406),
# of the reconfigured mode [1.187, 1.216] (nominal 1.188). The false-alarm rates rise: J_rel's predicted
# rate spans [0.01012, 0.01348] (median 0.01061) for alpha = 0.01, and 22 of the 50 members fail
# robust.far.* (the rate leaves alpha's interval [0.0092, 0.01082], i.e. verify at 1e5 samples would
# notice); the worst, member 28, raises every rate by the factor 1.348. Every measured rate agrees with
# its prediction (no robust.far_measured.* claim fails; the 200 standardized differences have mean -0.16
# and standard deviation 1.06). With relative: 0.1 instead, 46 of 50 fail (worst factor 2.78).
base: ../robotino.yaml
fixed_design: true
family:
  seed: 0
  members: 50
  draws:
    - {path: plant.A, perturb: {relative: 0.05}}
robust:
  runs: 20
  samples: 2000
  seed: 0
summary:
  best: 10
