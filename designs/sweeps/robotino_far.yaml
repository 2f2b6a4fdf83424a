# Thresholds, detection delays and switch-off delays of designs/robotino.yaml against the false-alarm
# rate alpha = design.far, from 1e-1 to 1e-5 (9 values, logarithmically spaced).
#
#   cpsdesign sweep designs/sweeps/robotino_far.yaml -o results-far
#
# Every point is a synth and a verify of the false-alarm, fault, attack and switch suites (100 runs per
# arm; at alpha = 1e-5 the false-alarm claims see about one alarm in their 1e5 samples per detector, so
# they test only that alarms are rare). The table holds every mode's thresholds (threshold.attack.<mode>,
# threshold.switch_off.<mode>, threshold.fault) and the measured and predicted median delays of the
# claims fault.detection.delay, attack.detection.delay, switch.on.delay and switch.off.delay
# (<claim>.measured_s, <claim>.predicted_s) as columns. summary.md and pareto.png show alpha against
# the attack threshold and the attack detection delay.
#
# Measured (seed 0, 100 runs, 2 workers, 21 s; every claim of every point passes): median delays in s,
# measured / predicted
#
#   alpha     attack thr  switch-off thr  fault det.   attack det.  switch-on    switch-off
#   1e-1        6.251       110.9          0 / 0        0 / 0        0 / 0        2.7 / 2.7
#   3.16e-2     8.831       120.0          0.1 / 0.1    0.1 / 0.1    0.1 / 0.1    2.5 / 2.5
#   1e-2       11.34        127.7          0.2 / 0.3    0.2 / 0.2    0.2 / 0.2    2.3 / 2.3
#   3.16e-3    13.82        134.6          0.4 / 0.6    0.5 / 0.5    0.5 / 0.5    2.1 / 2.1
#   1e-3       16.27        141.0          0.9 / 1.3    1.2 / 1.0    0.8 / 1.0    2.0 / 2.0
#   3.16e-4    18.69        146.9          3.1 / 2.6    2.15 / 1.9   2.2 / 1.9    1.9 / 1.9
#   1e-4       21.11        152.5          6.25 / 5.4   3.7 / 3.8    3.75 / 3.8   1.7 / 1.8
#   3.16e-5    23.51        157.9          10.4 / 11.3  6.35 / 7.7   7.45 / 7.7   1.6 / 1.6
#   1e-5       25.90        163.1          20 / 23.7    14.2 / 15.7  15.85 / 15.7 1.5 / 1.5
#
# Lowering alpha from 1e-2 to 1e-5 raises the attack threshold from 11.3 to 25.9 and the attack detection
# delay from 0.2 s to about 15 s; the switch-off delay falls (2.3 s to 1.5 s), since its rho^2 < c
# threshold rises with the chi-square quantile.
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
    - {column: attack.detection.delay.measured_s, sense: min}
    - {column: switch.off.delay.measured_s, sense: min}
