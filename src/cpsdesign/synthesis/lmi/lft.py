"""The lower LFT of a generalized plant and a controller (the closed loop of an H-infinity design).

Used by the Riccati reference (:mod:`cpsdesign.synthesis.lmi.riccati`) to check every SB10DD controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from ...lti.systems import Array, ss, ss_data

__all__ = ["lft_closed_loop"]


@dataclass(frozen=True)
class _Partition:
    """Blocks of a generalized plant: inputs ``[w; u]``, outputs ``[z; y]``."""

    A: Array
    B1: Array
    B2: Array
    C1: Array
    C2: Array
    D11: Array
    D12: Array
    D21: Array
    D22: Array


def _partition(P: ct.StateSpace, n_u: int, n_y: int) -> _Partition:
    A, B, C, D = ss_data(P)
    m1, p1 = B.shape[1] - n_u, C.shape[0] - n_y
    if m1 < 0 or p1 < 0:
        raise ValueError(f"plant has {B.shape[1]} inputs / {C.shape[0]} outputs; "
                         f"n_u={n_u}, n_y={n_y} do not fit")
    return _Partition(A, B[:, :m1], B[:, m1:], C[:p1], C[p1:], D[:p1, :m1], D[:p1, m1:],
                      D[p1:, :m1], D[p1:, m1:])


def lft_closed_loop(P: ct.StateSpace, K: ct.StateSpace, n_u: int, n_y: int) -> ct.StateSpace:
    """Lower LFT ``w -> z`` of the plant ``P`` and the controller ``u = K y``.

    ``P`` has inputs ``[w; u]`` and outputs ``[z; y]``.

    The algebraic loop ``y = ... + D22 u``, ``u = ... + Dk y`` is solved exactly
    (``I - D22 Dk`` must be invertible). States: plant's, then controller's.
    """
    g = _partition(P, n_u, n_y)
    Ak, Bk, Ck, Dk = ss_data(K)
    n, nk = g.A.shape[0], Ak.shape[0]
    E = np.linalg.inv(np.eye(n_y) - g.D22 @ Dk)
    # y = E (C2 x + D22 Ck xk + D21 w);  u = Ck xk + Dk y
    Yx, Yk, Yw = E @ g.C2, E @ g.D22 @ Ck, E @ g.D21
    Ux, Uk, Uw = Dk @ Yx, Ck + Dk @ Yk, Dk @ Yw
    Acl = np.block([[g.A + g.B2 @ Ux, g.B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.vstack([g.B1 + g.B2 @ Uw, Bk @ Yw])
    Ccl = np.hstack([g.C1 + g.D12 @ Ux, g.D12 @ Uk])
    Dcl = g.D11 + g.D12 @ Uw
    return ss(Acl.reshape(n + nk, n + nk), Bcl.reshape(n + nk, -1),
              Ccl.reshape(g.C1.shape[0], n + nk), Dcl, P.dt)
