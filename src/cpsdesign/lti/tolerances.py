"""Named numerical tolerances shared by several modules (in the spirit of python-control's ``config.defaults``).

Every tolerance that more than one module uses with the same meaning is defined here once, with what
it bounds and why it has its value. Tolerances that belong to one algorithm only (the re-coordination
bounds of :mod:`cpsdesign.synthesis.lmi.matching`, the quadrature accuracy of :mod:`cpsdesign.verification.quadform`, ...)
stay next to that algorithm. Where two places use *different* values for the same kind of purpose,
both values are kept and named distinctly (e.g. :data:`COND_MAX` and :data:`FEEDTHROUGH_COND_MAX`):
unifying them would change designs.

Unlike python-control's ``config.defaults`` the values are constants, not a mutable dictionary: a
bundle's claims are re-checked against these numbers by ``cpsdesign verify``, and a process-wide
switch that changed them would make a verdict depend on hidden state. :data:`defaults` lists them
by name (read-only) for inspection and documentation.
"""

from __future__ import annotations

import sys
from types import MappingProxyType

__all__ = [
    "BEZOUT_TOL", "COND_MAX", "DARE_TOL", "FEEDTHROUGH_COND_MAX", "GRAMIAN_DOUBLING_TOL", "GRID_EPS", "HSV_RTOL", "INVERSE_COND_WARN", "LQ_COND_MAX", "LQ_COND_WARN",
    "LQ_DATA_RTOL", "MOVING_TARGET_RTOL", "ORTHOGONALITY_ATOL",
    "RANK_GAP_MIN", "RANK_NOISE_PER_DIM", "REDUCE_GRID_POINTS", "REDUCTION_MARGIN_WARN", "REDUCE_MATCH_RTOL", "ROUNDING_RTOL", "SCHUR_MARGIN", "SYNTH_REDUCE_HSV_RTOL",
    "SYNTH_REDUCE_MATCH_RTOL", "VERIFY_RTOL", "WHITENESS_TOL", "defaults",
]

# ----------------------------------------------------------------------------- systems and matrices

#: Stability margin: a system counts as stable when its spectral radius is at most
#: ``1 - SCHUR_MARGIN``: above the rounding of an eigenvalue computation (about 1e-15 for
#: well-conditioned eigenvalues), so that a pole on the unit circle is never counted as stable.
SCHUR_MARGIN = 1e-9

#: A matrix that is inverted to close a loop (``I - D`` of :func:`cpsdesign.lti.systems.inv_I_minus`, the
#: simulator's algebraic loop ``I - D_uMC D_r2``) counts as singular when its condition number exceeds this: the inverse would lose
#: more than 12 of the 16 significant digits.
COND_MAX = 1e12

#: The stricter limit of :mod:`cpsdesign.synthesis.resilient` on feedthrough matrices of the problem (55)
#: data (``D`` of ``Q_r2`` counted as of full column rank, ``I + D_r2 D_Q`` counted as invertible):
#: a design built on a nearly singular one would be improper in all but name. Same kind of test as
#: :data:`COND_MAX`, a different value (kept: it decides which branch of the synthesis runs).
FEEDTHROUGH_COND_MAX = 1e10

#: Hankel singular values may be dropped by :func:`cpsdesign.lti.systems.balanced_minimal` only when they
#: are at most ``HSV_RTOL`` times the largest (and only below a gap, :data:`RANK_GAP_MIN`): at 1e-12 they
#: are at the rounding level of the Gramians themselves, i.e. the states are hidden.
HSV_RTOL = 1e-12

#: Gap rule of every rank decision (:func:`cpsdesign.lti.reduction.gap_rank`, docs/decisions.md "Rank
#: decisions"): a cut needs at least this ratio between the last kept and the first dropped singular
#: value, so that a relative change of the values by less than ``RANK_GAP_MIN`` cannot move it.
RANK_GAP_MIN = 1e3

#: Rounding level of computed singular values relative to the largest, per dimension: a relative value
#: of at most ``RANK_NOISE_PER_DIM * n`` (``100 eps n``, 4e-13 for n = 18) is indistinguishable from 0,
#: and a kept value must exceed it (a gap is measured from a number, not from rounding).
RANK_NOISE_PER_DIM = 100 * sys.float_info.epsilon

#: :func:`cpsdesign.lti.reduction.gramian_factor` stops squaring ``A`` when ``||A^(2^k)||_2`` is at most
#: this: the remaining terms of the Gramian series are then below ``eps**2`` of the first.
GRAMIAN_DOUBLING_TOL = 1e-17

#: :func:`cpsdesign.lti.systems.reduced_if_exact` accepts a reduced realization when its frequency response
#: differs from the original by at most this times the response's peak on the unit-circle grid:
#: the reduction must be exact to working precision, not an approximation.
REDUCE_MATCH_RTOL = 1e-10

#: Looser reduction of the synthesis data of :mod:`cpsdesign.synthesis.resilient` (``H = Q_uMC (I - Q_r2
#: Q_uMC)^-1`` and the synthesized ``Q_uMC``): products of the paper's diagonal ``Q``'s cancel exactly
#: in theory but only to about 1e-10 in floating point, and the synthesis must see the cancelled,
#: minimal realization. Different values from :data:`HSV_RTOL` / :data:`REDUCE_MATCH_RTOL` for the
#: same purpose (kept: they determine the realizations the LMIs are solved on).
SYNTH_REDUCE_HSV_RTOL = 1e-10
SYNTH_REDUCE_MATCH_RTOL = 1e-8

#: Points ``theta`` in ``[0, pi]`` of the unit-circle grid on which a reduction is checked.
REDUCE_GRID_POINTS = 400

# ----------------------------------------------------------------------------- checks and claims

#: Slack of every check of an H-infinity level by the independent level-set norm
#: (:func:`cpsdesign.lti.norms.hinf_norm`): a synthesized controller or parameter counts as verified
#: when its recomputed norm is at most its level times ``1 + VERIFY_RTOL``, a stored level may lie
#: at most this much below the recomputed one, and a lower bound may exceed an exact level by at
#: most this much. The LMI solvers reach about 1e-8; 1e-6 leaves room for the back-off and the
#: conditioning of the bounded-real-lemma LMIs without hiding a wrong design.
VERIFY_RTOL = 1e-6

#: Relative tolerance of a quantity recomputed by the same formula from the same data (rounding
#: only: thresholds, gains, stored levels against their recomputation).
ROUNDING_RTOL = 1e-9

#: Whiteness of the post-filtered residual ``R Q_r1 r_y`` (Theorem th6): largest error of its
#: covariance and lag-1..10 autocovariances against ``I`` and ``0``, from a Lyapunov solve whose
#: rounding is about 1e-12 on the case study; checked at design time and by ``verify``.
WHITENESS_TOL = 1e-8

#: Bezout identity ``[X Y; -N_hat M_hat][M -Y_hat; N X_hat] = I``: largest entry error on the
#: unit-circle grid of :func:`cpsdesign.lti.factorization.bezout_residual` (an identity: rounding only).
BEZOUT_TOL = 1e-10

#: Relative residual of the filtering DARE of the Kalman residual generator.
DARE_TOL = 1e-10

#: A moving-target mode (Theorem th1) realizes the nominal plant side when the frequency responses of the two
#: maps ``(y, v) -> u`` differ by at most this times the nominal one's peak on the unit-circle grid; ``verify``
#: bounds the switched loop's outputs against the nominal loop's by this relative to their peak. The identity is
#: exact, so only rounding of products of realizations of the plant's size remains (robotino 5e-16).
MOVING_TARGET_RTOL = 1e-9

#: Relative accuracy of the data ``A, B, Q, R`` that an LQ (or, by duality, Kalman) gain is checked against
#: (:func:`cpsdesign.synthesis.kalman.lq_check`): a stored gain passes when its first-order relative distance
#: from the optimal gain of its data is at most ``max(1, cond) * LQ_DATA_RTOL``, ``cond`` the gain's relative
#: condition number. That exceeds the effect of data perturbed by 1e-12 (the verdict-stability test) and of a
#: solver's backward error (1e-15 after refinement) by three orders of magnitude or more, and rejects a gain
#: 1e-3 off as long as ``cond < LQ_COND_MAX``.
LQ_DATA_RTOL = 1e-9

#: ``synth`` warns when an LQ / Kalman gain's relative condition number exceeds this (rounding alone then moves
#: the gain by more than ``LQ_COND_WARN * 2.2e-16``, about 2e-12: four digits lost) ...
LQ_COND_WARN = 1e4
#: ... and refuses it above this: the claim's bound ``LQ_COND_MAX * LQ_DATA_RTOL = 1e-3`` could no longer tell
#: the gain from one 1e-3 off (the weights do not determine the gain to that accuracy).
LQ_COND_MAX = 1e6

#: ``synth`` warns when a matrix it inverts (a loop's feedthrough ``I - D_uMC D_r2``, the residual covariance
#: ``Sigma_ry``, a post-filter's ``Sigma_r,1``) has a 2-norm condition number above this: the inverse then
#: loses more than 8 of the 16 significant digits (the hard limits stay :data:`COND_MAX` and
#: :data:`FEEDTHROUGH_COND_MAX`).
INVERSE_COND_WARN = 1e8

#: ``synth`` warns when a rank decision of a reduction (:func:`cpsdesign.lti.reduction.gap_rank`) has a
#: margin below this many decades: a relative change of the singular values by a factor of 10 could move it.
REDUCTION_MARGIN_WARN = 1.0

# ----------------------------------------------------------------------------- time grid

#: An orthogonal matrix (the attacker's ``U`` of ``eq-sa-de1``) may deviate from ``U U^T = I`` by at most
#: this in every entry: above the rounding of a product of orthogonal factors (about 1e-15 per entry),
#: below any deliberate non-orthogonality.
ORTHOGONALITY_ATOL = 1e-10

#: Relative slack (in samples) of the time grid: an event at ``t`` seconds takes effect from the
#: first sample ``k`` with ``k >= t / dt - GRID_EPS``, so that 50 s at ``dt = 0.1`` is sample 500
#: although ``50 / 0.1 = 499.99999999999994`` (:mod:`cpsdesign.lti.timegrid`).
GRID_EPS = 1e-9

#: All of the above by name (read-only).
defaults = MappingProxyType({name: globals()[name] for name in __all__ if name != "defaults"})
