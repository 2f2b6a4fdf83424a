"""The model-matching problem normalized for synthesis: balanced, minimal, scaled, full-rank ``u``.

:func:`normalize` turns ``min_Q ||T1 + T2 Q||_inf`` into full-information data on a balanced
minimal joint realization of ``[T1 T2]`` with the output scaled so that ``Q = 0`` has level 1
and the decision input orthonormalized, the form every route of
:func:`cpsdesign.synthesis.lmi.matching` works on.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import control as ct
import numpy as np

from ...lti.reduction import RankDecision, decide_rank
from ...lti.systems import Array, balanced_minimal, ss_data
from .full_information import Elimination, FIData, joint_realization
from .solver import Timer

__all__ = ["HSV_RTOL", "NormalizedProblem", "RANK_RTOL", "normalize"]

#: States of a joint realization whose Hankel singular value is below ``HSV_RTOL`` times the
#: largest are dropped before synthesis: such values are at the rounding level of the Gramian
#: square roots (about ``sqrt(machine eps)``), i.e. the states are hidden, and keeping them
#: only makes the Lyapunov variable ill-conditioned. The error of the removal is at most
#: ``2 * sum(dropped hsv)``, and every design is verified on the caller's realization anyway.
HSV_RTOL = 1e-8
#: Directions of the decision input whose singular value of ``[B2; D12]`` is at most
#: ``RANK_RTOL`` times the largest, below a gap (:func:`cpsdesign.lti.reduction.gap_rank`), have no
#: effect and are dropped; a value at or below it without a gap is refused (rank undecided).
RANK_RTOL = 1e-10


@dataclass(frozen=True)
class NormalizedProblem:
    """The right-side problem on a balanced minimal joint realization of ``[T1 T2]``.

    ``z`` is scaled by ``s = 1 / ||T1||_inf`` (``Q = 0`` has level 1), and the decision input
    is normalized, ``u = Tu u~`` with ``[B2; D12] = [B2u; D12u] Tu`` of orthonormal columns
    (``rank`` of them). ``B2u``, ``D12u`` act on the caller's ``u``. ``rank_decision`` is the
    decision of ``rank`` on the singular values of ``[B2u; D12u]`` (with its margin).
    """

    A: Array
    B1: Array
    B2u: Array
    C1: Array
    D11: Array
    D12u: Array
    Tu: Array
    rank: int
    s: float
    hsv: Array
    dt: float
    rank_decision: RankDecision | None = None

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def fi_data(self, T: Array, Ti: np.ndarray) -> FIData:
        """The full-information data in the coordinates ``x = T x~`` (``Ti = T^{-1}``)."""
        return FIData(Ti @ self.A @ T, Ti @ self.B1, Ti @ (self.B2u @ self.Tu), self.C1 @ T,
                      self.D11, self.D12u @ self.Tu)

    def elimination(self, T: Array, eps: float, timer: Timer) -> tuple[Elimination, FIData]:
        """:class:`Elimination` (margin ``eps``) in the coordinates ``x = T x~``, and its data.

        The construction time is added to ``timer.setup``.
        """
        data = self.fi_data(T, np.linalg.inv(T))
        t0 = time.perf_counter()
        el = Elimination(data, eps)
        timer.setup += time.perf_counter() - t0
        return el, data


def normalize(T1r: ct.StateSpace, T2r: ct.StateSpace, joint: ct.StateSpace | None,
              g_T1: float, *, source: str = "T2") -> NormalizedProblem:
    """The right-side problem ``min ||T1r + T2r Q||`` as a :class:`NormalizedProblem`.

    ``joint`` is a realization of ``[T1r T2r]`` sharing states (default: the block one);
    ``g_T1 = ||T1r||_inf`` sets the output scaling; ``source`` names the YAML choice that ``T2``
    comes from, for the error of an undecided rank.

    Raises
    ------
    DesignError
        If the rank of ``[B2u; D12u]`` is undecided (no gap; :func:`cpsdesign.lti.reduction.decide_rank`).
    """
    m = ss_data(T1r)[3].shape[1]
    q = ss_data(T2r)[3].shape[1]
    J = joint if joint is not None else joint_realization(T1r, T2r)
    Jb, hsv = balanced_minimal(J, rtol=HSV_RTOL)
    A, B, C, D = ss_data(Jb)
    B1, B2u = B[:, :m], B[:, m:]
    s = 1.0 / g_T1 if g_T1 > 0.0 else 1.0
    C1, D11, D12u = s * C, s * D[:, :m], s * D[:, m:]
    sv, Vt = (np.linalg.svd(np.vstack([B2u, D12u]), full_matrices=False)[1:]
              if q else (np.zeros(0), np.zeros((0, 0))))
    dec = decide_rank(sv, RANK_RTOL, what=f"the decision input [B2; D12] of T2, set by {source}",
                      fix=f"change {source} so that T2's input directions are clearly independent "
                          "or clearly dependent")
    r = dec.rank
    Tu = Vt[:r].T / sv[:r]
    return NormalizedProblem(A, B1, B2u, C1, D11, D12u, Tu, r, s, hsv, T1r.dt, dec)
