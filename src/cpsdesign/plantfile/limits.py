"""The documented limits of cpsdesign's inputs (plant files and bundles).

Every size and magnitude a plant file or a bundle can set is bounded here, so that a hostile or
mistaken input ends in a one-line error instead of an allocation of many GiB, a numerical
overflow or a computation that does not finish. The limits are far above what a design of the
paper's kind needs (the three example plants have at most 4 states, 3 channels, first-order
transfer functions and 6 Monte Carlo seconds per run) and below what the numerics support: the
user reference is ``docs/plant-file.md`` (section "Limits") and ``docs/bundle-format.md``.
"""

from __future__ import annotations

__all__ = [
    "MAX_BUNDLE_BYTES", "MAX_CHANNELS", "MAX_DT", "MAX_GLR_WINDOW", "MAX_HORIZON", "MAX_MAGNITUDE", "MAX_MODES",
    "MAX_FAR_SAMPLES", "MAX_NONCENTRALITY", "MAX_PLANT_BYTES", "MAX_RUNS", "MAX_S", "MAX_SCENARIO_SAMPLES", "MAX_STATES",
    "MAX_STORED_MAGNITUDE", "MAX_STORED_STATES", "MAX_SWITCH_OFF_BYTES", "MAX_TF_ORDER", "MIN_DT", "MIN_MAGNITUDE",
    "switch_off_bytes",
]

#: Largest plant file read (bytes).
MAX_PLANT_BYTES = 16 * 2 ** 20
#: Largest ``bundle.json`` read (bytes); a design of a hundred states is far below it.
MAX_BUNDLE_BYTES = 256 * 2 ** 20
#: Most plant states ``n_x`` (and states of one given ``ss`` parameter): the LMIs of problems (55)
#: and (56) grow with the square of the state dimension.
MAX_STATES = 100
#: Most inputs ``n_u``, outputs ``n_y`` and fault inputs ``n_f``.
MAX_CHANNELS = 20
#: Most states of a system stored in a bundle (an innovation filter or ``Gamma`` stacks the states of
#: the plant and of several parameters).
MAX_STORED_STATES = 10 * MAX_STATES
#: Highest degree of the denominator of one transfer function in ``diag``.
MAX_TF_ORDER = 20
#: Largest magnitude of a matrix entry or transfer-function coefficient (relative to the leading
#: denominator coefficient) and of ``switch_off.L0``: products of a few such numbers stay far from
#: the float range, and 1e12 is already beyond any physical scaling of a sampled plant.
MAX_MAGNITUDE = 1e12
#: Smallest magnitude of a non-zero matrix entry: reciprocals and squares of smaller ones (1e-300 as
#: a gain) overflow or vanish in the design's products; the bundle stores numbers up to 1e50.
MIN_MAGNITUDE = 1e-50
#: Largest magnitude of a number stored in a bundle: a design of inputs within MAX_MAGNITUDE stays far
#: below it, and products of six such numbers remain finite.
MAX_STORED_MAGNITUDE = 1e50
#: Most modes of a design (each mode is a full design and a set of Monte Carlo suites).
MAX_MODES = 16
#: Largest switch-off window parameter ``s`` (window ``s + 1`` samples).
MAX_S = 10_000
#: Largest switch-off ``horizon`` (the paper's gamma), also the search limit of a chosen one.
MAX_HORIZON = 100_000
#: Largest memory the switch-off stacking ``H`` may take (bytes, :func:`switch_off_bytes`).
MAX_SWITCH_OFF_BYTES = 2 ** 30
#: Largest noncentrality ``L_u^2`` of the switch-off threshold's noncentral chi-square quantile: its
#: independent Poisson-series confirmation takes seconds at 1e3 and minutes at 1e4.
MAX_NONCENTRALITY = 1e3
#: Largest GLR window (samples): the derived detector schedule and the stealthy suite grow with it.
MAX_GLR_WINDOW = 10_000
#: Smallest and largest sample time ``dt`` (seconds): a nanosecond to thirty years; outside it the
#: detector schedule and the scenario times (seconds, turned into samples of dt) leave the float range.
MIN_DT = 1e-9
MAX_DT = 1e9
#: Most Monte Carlo runs per scenario arm (``scenarios.runs`` and ``--runs``).
MAX_RUNS = 10_000
#: Longest scenario (samples of ``dt``; every time in ``scenarios`` is at most this many samples):
#: a run of a million samples takes seconds, so a suite of MAX_RUNS such runs stays within hours.
MAX_SCENARIO_SAMPLES = 1_000_000
#: Most samples per detector of the false-alarm claims (``verify --far-samples``): about an alarm rate of
#: 1e-6; the robotino design simulates about 1e5 such samples a second, so this is hours.
MAX_FAR_SAMPLES = 1_000_000_000
#: Samples per detector and second of the false-alarm suite (the robotino design, one core), for estimates.
FAR_SAMPLES_PER_SECOND = 1e5


def switch_off_bytes(s: int, horizon: int, n_y: int) -> int:
    """Bytes of the switch-off stacking ``H`` (``(s+1) n_y x (horizon+s+1) n_y``) with its block
    intermediate and index arrays (:func:`cpsdesign.detectors.switch_off_matrix`), estimated before
    anything is allocated."""
    cells = (int(s) + 1) * (int(horizon) + int(s) + 1)
    return 8 * cells * (2 * int(n_y) * int(n_y) + 1)
