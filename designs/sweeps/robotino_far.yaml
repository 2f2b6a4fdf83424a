# Thresholds, detection delays and switch-off delays of designs/robotino.yaml against the false-alarm
# rate alpha = design.far, from 1e-1 to 1e-5 (9 values, logarithmically spaced).
#
#   cpsdesign sweep designs/sweeps/robotino_far.yaml -o results-far
#
# Every point is a synth and a verify of the false-alarm, fault, attack and switch suites (100 runs per
# arm; at alpha = 1e-5 the false-alarm claims see about one alarm in their 1e5 samples per detector, so
# they test only that alarms are rare). The table holds every mode's thresholds (threshold.attack.<mode>,
# threshold.switch_off.<mode>, threshold.fault) as columns, and the claims fault.detection.delay,
# attack.detection.delay, switch.on.delay and switch.off.delay in its claims column: the measured and
# predicted median delays are in each claim's description, the share of runs within the predicted
# median is its value. summary.md and pareto.png show alpha against the attack threshold.
#
# The stealthy-attack detectors are left out (unset): their GLR threshold is calibrated on 200 000
# simulated windows and needs at least 100 exceedances, so synth stops with exit code 3 for
# alpha < 5e-4 (measured: the robotino file as it is fails at the 4 smallest alphas of this grid).
base: ../robotino.yaml
unset: [design.stealthy, scenarios.stealthy]
grid:
  - path: design.far
    logspace: {start: -1, stop: -5, num: 9}
verify:
  scenarios: [far, fault, attack, switch]
  runs: 100
  seed: 0
summary:
  objectives:
    - {column: design.far, sense: min}
    - {column: threshold.attack.nominal, sense: min}
    - {column: threshold.switch_off.nominal, sense: min}
