"""Small helpers on discrete-time LTI systems (python-control ``StateSpace``).

These are the shared vocabulary of every algorithm module: building state-space
objects from matrices, reading them back, Schur tests, frequency responses on the
unit circle and the bundle's ``SS`` dictionary form ``{A, B, C, D, dt}``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, overload

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DesignError
from .reduction import RankDecision, gap_rank, gramian_factor
from .tolerances import COND_MAX, HSV_RTOL, REDUCE_GRID_POINTS, REDUCE_MATCH_RTOL, SCHUR_MARGIN

__all__ = [
    "Array", "SCHUR_MARGIN", "balanced_minimal", "block_diag", "circle_grid", "freqresp", "inv_I_minus",
    "is_schur", "lsim", "named", "psd_sqrt", "reduced_if_exact", "settle_samples", "siso_tf_to_ss", "spectral_radius",
    "require_finite", "ss", "ss_data", "ss_to_dict", "static_gain", "stationary_autocovariances",
    "transpose", "uncontrollable_modes", "unit_circle",
]

Array = NDArray[np.float64]


def require_finite(what: str, *arrays: ArrayLike, error: type[Exception] = DesignError) -> None:
    """Raise ``error`` (a :class:`DesignError` by default) naming ``what`` unless every entry of
    ``arrays`` is finite: the guard after each numerical step that can overflow (Riccati and
    Lyapunov solves, stackings), so that no NaN or Inf travels on into a design."""
    for a in arrays:
        a = np.asarray(a)
        if a.size and not np.all(np.isfinite(a)):
            bad = int(np.count_nonzero(~np.isfinite(a)))
            raise error(f"{what} has {bad} non-finite entr{'y' if bad == 1 else 'ies'} (an overflow in the "
                        "numerical step; check the scaling of the plant and of the parameters)")


def ss(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike, dt: float) -> ct.StateSpace:
    """Build a discrete ``StateSpace`` from matrices, allowing zero states.

    Parameters
    ----------
    A, B, C, D : array_like
        Realization; ``A`` may be empty (``0 x 0``) for a static gain, in which case
        ``B`` and ``C`` may be given as empty lists.
    dt : float
        Sample time in seconds.
    """
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    A = np.asarray(A, dtype=float)
    n = A.shape[0] if A.size else 0
    A = A.reshape(n, n)
    B = np.asarray(B, dtype=float).reshape(n, m)
    C = np.asarray(C, dtype=float).reshape(p, n)
    return ct.StateSpace(A, B, C, D, dt, remove_useless_states=False)


def named(sys: ct.StateSpace, inputs: str | list[str], outputs: str | list[str],
          name: str | None = None) -> ct.StateSpace:
    """A copy of ``sys`` whose signals carry names, so it can be wired by ``control.interconnect``.

    A string ``"r_y"`` names the signals ``r_y[0], r_y[1], ...`` (python-control's vector
    convention); a list names them one by one. The realization is unchanged.
    """
    A, B, C, D = ss_data(sys)

    def labels(spec: str | list[str], n: int) -> list[str]:
        return [f"{spec}[{i}]" for i in range(n)] if isinstance(spec, str) else list(spec)

    kw = {} if name is None else {"name": name}
    return ct.StateSpace(A, B, C, D, sys.dt, inputs=labels(inputs, D.shape[1]),
                         outputs=labels(outputs, D.shape[0]), remove_useless_states=False, **kw)


def ss_data(sys: ct.StateSpace) -> tuple[Array, Array, Array, Array]:
    """Return ``(A, B, C, D)`` of a state-space system as float arrays."""
    return (
        np.asarray(sys.A, dtype=float),
        np.asarray(sys.B, dtype=float),
        np.asarray(sys.C, dtype=float),
        np.asarray(sys.D, dtype=float),
    )


def spectral_radius(A: ArrayLike) -> float:
    """Largest eigenvalue modulus of ``A`` (0 for an empty matrix)."""
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def is_schur(A: ArrayLike, margin: float = SCHUR_MARGIN) -> bool:
    """True when every eigenvalue of ``A`` lies in the disc ``|z| <= 1 - margin``."""
    return spectral_radius(A) <= 1.0 - margin


def settle_samples(systems: Sequence[ct.StateSpace], decay: float = 1e-6) -> int:
    """Samples after which every mode of ``systems`` has decayed by the factor ``decay``.

    ``ceil(ln(decay) / ln(rho))`` for the largest spectral radius ``rho`` of the systems'
    state matrices, and at least the largest number of states (a nilpotent matrix,
    ``rho = 0``, vanishes after that many steps). An estimate from the spectral radii: a
    Jordan block or a cascade of equal poles decays more slowly by a polynomial factor.

    Raises
    ------
    ValueError
        If ``decay`` is not in ``(0, 1)``.
    DesignError
        If a system is not stable (it never settles).
    """
    if not 0.0 < decay < 1.0:
        raise ValueError(f"decay: expected a number in (0, 1); found {decay}")
    n, worst = 0, 0
    for sys in systems:
        A = ss_data(sys)[0]
        rho = spectral_radius(A)
        if rho >= 1.0:
            raise DesignError(f"a system with spectral radius {rho:.6g} >= 1 never settles")
        n = max(n, A.shape[0])
        if rho > 0.0:
            worst = max(worst, math.ceil(math.log(decay) / math.log(rho)))
    return max(n, worst)


def circle_grid(n_points: int, *, include_nyquist: bool = True) -> tuple[Array, NDArray[np.complex128]]:
    """``n_points`` equally spaced angles ``theta`` on ``[0, pi]`` and the points ``z = exp(j theta)``.

    The upper half of the unit circle, from ``z = 1`` (DC) to ``z = -1`` (the Nyquist frequency,
    left out with ``include_nyquist=False``): the frequency grid of every check on the unit circle
    (a real system's response on the lower half is the conjugate).
    """
    theta = np.linspace(0.0, np.pi, n_points, endpoint=include_nyquist)
    return theta, np.exp(1j * theta)


def unit_circle(dt: float, n_points: int = 200, *, include_nyquist: bool = True) -> tuple[Array, NDArray[np.complex128]]:
    """A frequency grid ``omega`` in rad/s on ``[0, pi/dt]`` and the points ``z = exp(j omega dt)`` (:func:`circle_grid`)."""
    theta, z = circle_grid(n_points, include_nyquist=include_nyquist)
    return theta / dt, z


def freqresp(sys: ct.StateSpace, z: ArrayLike) -> NDArray[np.complex128]:
    """Evaluate ``C (zI - A)^{-1} B + D`` at the points ``z``; shape ``(len(z), p, m)``."""
    A, B, C, D = ss_data(sys)
    pts = np.atleast_1d(np.asarray(z, dtype=np.complex128))
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(np.complex128), (pts.size, *D.shape)).copy()
    pencil = pts[:, None, None] * np.eye(n) - A[None, :, :]
    resp = C[None] @ np.linalg.solve(pencil, np.broadcast_to(B, (pts.size, *B.shape))) + D[None]
    return resp  # type: ignore[return-value]  # numpy's stubs type float64 @ complex128 as float64


def ss_to_dict(sys: ct.StateSpace) -> dict:
    """The bundle's ``SS`` form: ``{A, B, C, D, dt}`` as lists of rows (``A = []`` if static)."""
    A, B, C, D = ss_data(sys)
    return {
        "A": A.tolist(),
        "B": B.tolist(),
        "C": C.tolist(),
        "D": D.tolist(),
        "dt": float(sys.dt),
    }


def static_gain(K: ArrayLike, dt: float) -> ct.StateSpace:
    """A static gain ``K`` as a zero-state ``StateSpace``."""
    K = np.atleast_2d(np.asarray(K, dtype=float))
    return ss(np.zeros((0, 0)), np.zeros((0, K.shape[1])), np.zeros((K.shape[0], 0)), K, dt)


def siso_tf_to_ss(num: ArrayLike, den: ArrayLike, dt: float) -> ct.StateSpace:
    """A proper SISO transfer function (descending powers of ``z``) in state space."""
    return ct.tf2ss(ct.tf(np.asarray(num, float), np.asarray(den, float), dt))


def block_diag(systems: list[ct.StateSpace]) -> ct.StateSpace:
    """Block-diagonal interconnection (``control.append``) of several systems."""
    return ct.append(*systems) if len(systems) > 1 else systems[0]


def transpose(sys: ct.StateSpace) -> ct.StateSpace:
    """The transposed system ``G(z)^T = (A^T, C^T, B^T, D^T)``."""
    A, B, C, D = ss_data(sys)
    return ss(A.T, C.T, B.T, D.T, sys.dt)


def inv_I_minus(H: ct.StateSpace) -> ct.StateSpace:
    """``(I - H)^{-1}`` for a square ``H`` with ``I - D`` invertible (same states as ``H``).

    ``u = e + H u`` gives ``u = (I - D)^{-1} (e + C x)`` and
    ``x^+ = (A + B (I - D)^{-1} C) x + B (I - D)^{-1} e``.
    """
    A, B, C, D = ss_data(H)
    p = D.shape[0]
    S = np.eye(p) - D
    if np.linalg.cond(S) > COND_MAX:
        raise np.linalg.LinAlgError("I - D is singular: (I - H)^{-1} is not proper")
    SiC, Si = np.linalg.solve(S, C), np.linalg.inv(S)
    return ss(A + B @ SiC, B @ Si, SiC, Si, H.dt)


def psd_sqrt(W: NDArray[np.floating]) -> Array:
    """A factor ``L`` with ``L L^T = W`` for a symmetric ``W >= 0`` (eigenvalues clipped at 0)."""
    w, V = np.linalg.eigh(0.5 * (W + W.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


@overload
def balanced_minimal(sys: ct.StateSpace, rtol: float = ..., *,
                     decision: Literal[False] = ...) -> tuple[ct.StateSpace, Array]: ...
@overload
def balanced_minimal(sys: ct.StateSpace, rtol: float = ..., *,
                     decision: Literal[True]) -> tuple[ct.StateSpace, Array, RankDecision]: ...
def balanced_minimal(sys: ct.StateSpace, rtol: float = HSV_RTOL, *, decision: bool = False) \
        -> tuple[ct.StateSpace, Array] | tuple[ct.StateSpace, Array, RankDecision]:
    """Balanced realization of a stable system with the states of negligible Hankel singular value removed.

    How many states are kept is decided by :func:`~cpsdesign.lti.reduction.gap_rank` on the Hankel
    singular values: states are dropped only below a gap of at least
    :data:`~cpsdesign.lti.tolerances.RANK_GAP_MIN` whose dropped side lies below ``max(rtol, noise)``
    and whose kept side lies above the rounding level, so that rounding cannot change the count; the
    H-infinity error of the removal is at most ``2 * sum(dropped hsv)``. Square-root method on
    Gramian factors built directly (:func:`~cpsdesign.lti.reduction.gramian_factor`), so that Hankel
    singular values are accurate to about ``eps`` relative to the largest and exactly non-minimal
    realizations are handled.

    Parameters
    ----------
    sys : control.StateSpace
        Stable discrete system.
    rtol : float
        No Hankel singular value above ``rtol`` times the largest is dropped.
    decision : bool
        Also return the rank decision.

    Returns
    -------
    reduced : control.StateSpace
        The balanced truncation; ``sys`` itself when the decision is ambiguous (nothing dropped
        although a value is at the rounding level, :attr:`~cpsdesign.lti.reduction.RankDecision.ambiguous`):
        such states cannot be balanced, and keeping the given realization is exact.
    hsv : array
        All Hankel singular values of ``sys`` (descending).
    decision : RankDecision
        Only with ``decision=True``: the rank decision and its margin.
    """
    A, B, C, D = ss_data(sys)
    if A.shape[0] == 0:
        dec = gap_rank(np.zeros(0), rtol)
        return (sys, np.zeros(0), dec) if decision else (sys, np.zeros(0))
    Lc, Lo = gramian_factor(A, B), gramian_factor(A.T, C.T)
    require_finite("the Gramian factors of the balanced reduction", Lc, Lo)
    U, s, Vt = np.linalg.svd(Lo.T @ Lc)
    dec = gap_rank(s, rtol)
    r = dec.rank
    if r == 0:
        red = static_gain(D, sys.dt)
    elif dec.ambiguous:
        red = sys
    else:
        Sr = 1.0 / np.sqrt(s[:r])
        T = Lc @ Vt[:r].T * Sr
        Ti = (Sr[:, None] * U[:, :r].T) @ Lo.T
        red = ss(Ti @ A @ T, Ti @ B, C @ T, D, sys.dt)
    return (red, s, dec) if decision else (red, s)


def lsim(sys: ct.StateSpace, u: ArrayLike, x0: ArrayLike | None = None) -> Array:
    """Response of a discrete ``StateSpace`` to an input sequence, batched over leading axes.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete system with ``m`` inputs and ``p`` outputs.
    u : array_like, shape (..., T, m)
        Input samples; leading axes (e.g. Monte Carlo runs) are simulated in parallel.
    x0 : array_like, shape (..., n), optional
        Initial state (zero by default).

    Returns
    -------
    (..., T, p) array
        ``y(k) = C x(k) + D u(k)``, ``x(k+1) = A x(k) + B u(k)``.
    """
    A, B, C, D = ss_data(sys)
    u = np.asarray(u, dtype=float)
    if u.shape[-1] != D.shape[1]:
        raise ValueError(f"input has {u.shape[-1]} channels, the system {D.shape[1]}")
    y = u @ D.T
    n = A.shape[0]
    if n == 0:
        return y
    x = np.zeros(u.shape[:-2] + (n,)) if x0 is None else np.array(x0, dtype=float)
    xs = np.empty(u.shape[:-1] + (n,))
    # The state recursion is inherently sequential; everything else is one matmul.
    Bu = u @ B.T
    At = A.T
    for k in range(u.shape[-2]):
        xs[..., k, :] = x
        x = x @ At + Bu[..., k, :]
        if k % 8 == 0:
            # A decaying free response would otherwise turn subnormal, which is very slow.
            x[np.abs(x) < 1e-200] = 0.0
    return y + xs @ C.T


def stationary_autocovariances(sys: ct.StateSpace, Sigma_in: ArrayLike, max_lag: int) -> Array:
    """Autocovariances ``E[y(k + l) y(k)^T]``, ``l = 0..max_lag``, of a stable system driven by white noise.

    For ``x+ = A x + B w``, ``y = C x + D w`` with ``w`` white, ``E w w^T = Sigma_in``, the
    stationary state covariance solves the Lyapunov equation ``X = A X A^T + B Sigma_in B^T``
    and ``Gamma(0) = C X C^T + D Sigma_in D^T``,
    ``Gamma(l) = C A^{l-1} (A X C^T + B Sigma_in D^T)`` for ``l >= 1``.

    Returns
    -------
    (max_lag + 1, p, p) array

    Raises
    ------
    DesignError
        If ``sys`` is not stable (no stationary covariance) or the Lyapunov solution is not finite.
    """
    import scipy.linalg as sla

    A, B, C, D = ss_data(sys)
    S = np.atleast_2d(np.asarray(Sigma_in, dtype=float))
    p = D.shape[0]
    out = np.zeros((max_lag + 1, p, p))
    out[0] = D @ S @ D.T
    if A.shape[0] == 0:
        return out
    if not is_schur(A):
        raise DesignError(f"stationary covariance of an unstable system (spectral radius {spectral_radius(A):.6g})")
    X = sla.solve_discrete_lyapunov(A, B @ S @ B.T)
    require_finite("the stationary state covariance (Lyapunov equation)", X)
    out[0] += C @ X @ C.T
    G = A @ X @ C.T + B @ S @ D.T
    for lag in range(1, max_lag + 1):
        out[lag] = C @ G
        G = A @ G
    return out


@overload
def reduced_if_exact(sys: ct.StateSpace, hsv_rtol: float = ..., match_rtol: float = ..., n_points: int = ..., *,
                     method: str = ..., decision: Literal[False] = ...) -> ct.StateSpace: ...
@overload
def reduced_if_exact(sys: ct.StateSpace, hsv_rtol: float = ..., match_rtol: float = ..., n_points: int = ..., *,
                     method: str = ..., decision: Literal[True]) -> tuple[ct.StateSpace, RankDecision | None]: ...
def reduced_if_exact(sys: ct.StateSpace, hsv_rtol: float = HSV_RTOL, match_rtol: float = REDUCE_MATCH_RTOL,
                     n_points: int = REDUCE_GRID_POINTS, *, method: str = "balanced",
                     decision: bool = False) -> ct.StateSpace | tuple[ct.StateSpace, RankDecision | None]:
    """A reduced realization of ``sys`` if it matches ``sys`` on the unit circle, else ``sys``.

    Accepted when ``max |G_r(z) - G(z)| <= match_rtol * max |G(z)|`` on the :func:`circle_grid`
    of ``n_points`` points: the reduction must be exact to working precision.

    Parameters
    ----------
    sys : control.StateSpace
    hsv_rtol : float
        Relative Hankel singular value below which :func:`balanced_minimal` drops a state.
    match_rtol : float
        Largest accepted relative mismatch of the frequency responses.
    n_points : int
        Points of the check grid.
    method : {"balanced", "minreal"}
        ``"balanced"``: :func:`balanced_minimal` (``sys`` must be stable); ``"minreal"``:
        ``control.minreal`` (pole-zero cancellation, ``hsv_rtol`` unused), whose failure leaves
        ``sys`` unchanged.
    decision : bool
        Also return the rank decision of the accepted balanced reduction (``None`` for
        ``"minreal"`` or when the reduction is rejected).

    Returns
    -------
    control.StateSpace, or (control.StateSpace, RankDecision or None) with ``decision=True``
    """
    if method == "minreal":
        try:
            red = _accept_if_exact(sys, ss(*ss_data(ct.minreal(sys, verbose=False)), sys.dt), match_rtol, n_points)
        except Exception:  # noqa: BLE001 -- keep the unreduced realization
            red = sys
        return (red, None) if decision else red
    if method != "balanced":
        raise ValueError(f"reduced_if_exact: method must be 'balanced' or 'minreal', not {method!r}")
    bal, _, dec = balanced_minimal(sys, rtol=hsv_rtol, decision=True)
    red = _accept_if_exact(sys, bal, match_rtol, n_points)
    return (red, dec if red is bal else None) if decision else red


def _accept_if_exact(sys: ct.StateSpace, red: ct.StateSpace, match_rtol: float, n_points: int) -> ct.StateSpace:
    _, z = circle_grid(n_points)
    ref = freqresp(sys, z)
    err = np.abs(freqresp(red, z) - ref).max()
    return red if err <= match_rtol * max(np.abs(ref).max(), 1e-300) else sys


def uncontrollable_modes(A: Array, B: Array, *, tol: float = 1e-9) -> list[complex]:
    """Eigenvalues ``lambda`` of ``A`` with ``|lambda| >= 1`` that fail the PBH rank test of ``(A, B)``.

    An empty list means ``(A, B)`` is stabilizable; by duality, ``uncontrollable_modes(A.T, C.T)``
    lists the undetectable modes of ``(A, C)``.
    """
    n = A.shape[0]
    bad = []
    scale = max(1.0, np.linalg.norm(A, 2), np.linalg.norm(B, 2) if B.size else 0.0)
    for lam in np.linalg.eigvals(A):
        if abs(lam) < 1.0 - 1e-12:
            continue
        pencil = np.hstack([A - lam * np.eye(n), B])
        s = np.linalg.svd(pencil, compute_uv=False)
        if s[-1] <= tol * scale:
            bad.append(complex(lam))
    return bad
