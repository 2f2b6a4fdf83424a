"""Discrete-time H-infinity analysis and synthesis by LMIs (cvxpy + Clarabel).

Every problem is a cvxpy problem with named variables solved by Clarabel; every result is
re-checked by :func:`cpsdesign.lti.norms.hinf_norm` (level-set method, no LMI) and a Schur
test, and the gamma returned is that recomputed one.

* :mod:`.solver` -- settings, solving with status handling, timing, :class:`Certificate`.
* :mod:`.analysis` -- :func:`hinf_norm_lmi`, ``||G||_inf`` by the bounded-real lemma.
* :mod:`.matching` -- :func:`model_matching`, ``min_{Q in RH_inf} ||T1 + T2 Q||_inf``
  (or ``||T1 + Q T2||_inf``), the form of the paper's ``eq16-21a`` and ``eq16-21b``, as
  full-information control by the elimination LMI of :mod:`.full_information`.
* :mod:`.normalized` -- the model-matching problem on a balanced minimal joint realization,
  scaled, with an orthonormal decision input (what every route of :func:`model_matching`
  works on).
* :mod:`.level` -- the full-information DARE test and level bisection of the level-first
  route of :func:`model_matching` (the level and coordinates of its one LMI solve).
* :mod:`.riccati` -- :func:`riccati_hinf_bisection`, a slycot cross-check for tests and
  benchmarks only; no design step depends on it.
"""

from .analysis import NormLMI, hinf_norm_lmi
from .matching import (
    COND_R_OK, GAIN_OK, HSV_RTOL, LEVEL_RTOL, MAX_RECOORDINATIONS, MM_FORMULATION, R_BOUND, ModelMatching,
    joint_realization, model_matching,
)
from .riccati import RiccatiReference, riccati_hinf_bisection
from .solver import ANALYSIS_SETTINGS, DEFAULT_SETTINGS, SOLVER, Certificate, SolverSettings

__all__ = [
    "ANALYSIS_SETTINGS", "COND_R_OK", "Certificate", "DEFAULT_SETTINGS", "GAIN_OK",
    "HSV_RTOL", "LEVEL_RTOL", "MAX_RECOORDINATIONS", "MM_FORMULATION",
    "ModelMatching", "NormLMI", "R_BOUND", "RiccatiReference",
    "SOLVER", "SolverSettings", "hinf_norm_lmi", "joint_realization",
    "model_matching", "riccati_hinf_bisection",
]
