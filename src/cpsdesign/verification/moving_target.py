"""Structural and specification claims of a design's moving-target modes (Theorem ``th1``), for ``verify``.

Nothing stored is trusted: each mode's filters are rebuilt from its stored ``F_i``, ``L_i`` and the nominal
gains (:func:`cpsdesign.synthesis.moving_target.moving_target_mode`, which checks the realization), compared with the
stored ones by frequency response. A gain the embedded plant file derives (LQ weights, Kalman scales) is not
re-derived and compared at a fixed tolerance (a Riccati solver's result depends on its scaling and on the
floating-point kernels): it is checked by its optimality conditions
(:func:`cpsdesign.synthesis.kalman.lq_check`), one Newton step from the stored gain, against a bound set by
the gain's condition number.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from ..errors import CpsDesignError
from ..lti.systems import circle_grid, freqresp, is_schur, spectral_radius
from ..lti.tolerances import LQ_COND_MAX, LQ_DATA_RTOL, MOVING_TARGET_RTOL, ROUNDING_RTOL
from ..plantfile.moving_target import GainSpec
from ..plantfile.read import Plant
from ..synthesis.moving_target import MovingTargetMode, mode_gain_checks, moving_target_mode
from ..synthesis.pipeline import Design
from .claims import Claim, claim_failed, claim_le

__all__ = ["UNEVALUABLE", "gains_claim", "moving_target_claims"]

#: What a recomputation from a tampered bundle may raise (a failed claim, not an internal error): the design's
#: own checks, and the Riccati / linear-algebra solvers' errors on numbers far outside any design
#: (``ArithmeticError`` covers slycot's SlycotArithmeticError).
UNEVALUABLE = (CpsDesignError, ValueError, ArithmeticError, np.linalg.LinAlgError)


def _rel_response(a, b, z) -> float:
    Gb = freqresp(b, z)
    return float(np.abs(freqresp(a, z) - Gb).max() / max(np.abs(Gb).max(), 1e-300))


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300))


def _unstable(i: int, p: Plant, m: MovingTargetMode, spec: GainSpec) -> str | None:
    """Why mode ``i``'s ``A + B F_i`` or ``A - L_i C`` is not Schur within the spec's ``max_radius``, or ``None``."""
    for name, M in (("A + B F_i", p.A + p.B @ m.F_i), ("A - L_i C", p.A - m.L_i @ p.C)):
        rho = spectral_radius(M)
        if not is_schur(M) or (spec.max_radius is not None and rho > spec.max_radius):
            limit = "" if spec.max_radius is None else f", max_radius {spec.max_radius:g}"
            return f"mode {i}: {name} has spectral radius {rho:.9g} (Schur{limit} needed)"
    return None


def gains_claim(i: int, p: Plant, m: MovingTargetMode, spec: GainSpec) -> Claim:
    """``specification.moving_target.gains.<i>``: mode ``i``'s stored ``F_i``, ``L_i`` (Theorem ``th1``) are what
    its spec asks for.

    A given gain is compared with the stored one (a copy: :data:`ROUNDING_RTOL`). A derived gain ``G`` (``F_i``
    of LQ weights; ``L_i`` of Kalman scales, ``eq-observer-ka``, by duality) is checked by its optimality
    conditions: ``e = ||G - G_next||_F / ||G||_F`` for one Newton step ``G_next``, to first order the relative
    distance from the optimal gain of the stored plant and the plant file's weights, must be at most
    ``max(1, cond) * LQ_DATA_RTOL``, ``cond`` the gain's relative condition number (data correct to
    :data:`LQ_DATA_RTOL` cannot move the optimum further). The problem must be well conditioned
    (``cond <= LQ_COND_MAX``), and ``A + B F_i``, ``A - L_i C`` Schur within the spec's ``max_radius``. The
    claim's text states ``e``, ``cond`` and the bound of each gain; its value and bound are the largest ``e``
    and the smallest bound.
    """
    id_, kind = f"specification.moving_target.gains.{i}", "specification"
    try:
        why = _unstable(i, p, m, spec)
        if why is not None:
            return claim_failed(id_, kind, why)
        value, bound, parts = 0.0, np.inf, []
        for gain, given, stored in (("F_i", spec.F, m.F_i), ("L_i", spec.L, m.L_i)):
            if given is not None:
                e = _rel(stored, given)
                value, bound = max(value, e), min(bound, ROUNDING_RTOL)
                parts.append(f"{gain} vs the given gain {e:.2g} (bound {ROUNDING_RTOL:g})")
        for key, c in mode_gain_checks(p.A, p.B, p.C, p.Sigma_w, p.Sigma_nu, spec, m.F_i, m.L_i).items():
            gain = "F_i" if key.startswith("F") else "L_i"
            if not c.cond <= LQ_COND_MAX:
                return claim_failed(id_, kind, f"mode {i}: the Riccati problem of {gain} ({key}) is ill-conditioned "
                                    f"(condition number {c.cond:.3g} > {LQ_COND_MAX:g}): its gain is not determined")
            value, bound = max(value, c.error), min(bound, c.bound)
            parts.append(f"{gain} ({key}): Newton-step distance {c.error:.2g}, cond {c.cond:.3g}, bound {c.bound:.3g}")
    except UNEVALUABLE as exc:
        return claim_failed(id_, kind, f"mode {i}: {exc}")
    return claim_le(id_, kind, f"mode {i}: stored gains vs the plant file's (given: relative difference; LQ / Kalman: "
                    f"relative distance from the optimal gain by one Newton step, at most max(1, cond) * "
                    f"{LQ_DATA_RTOL:g}, cond the gain's relative condition number; A + B F_i, A - L_i C Schur): "
                    + "; ".join(parts), value, bound if np.isfinite(bound) else ROUNDING_RTOL)


def moving_target_claims(d: Design) -> Iterator[Claim]:
    """Claims ``moving_target.*`` (structural) and ``specification.moving_target*``; none when neither the design
    nor its plant file has a moving target."""
    asked, mt = d.plant_file.design.moving_target, d.moving_target
    if asked is None and mt is None:
        return
    if asked is None or mt is None:
        yield claim_failed("specification.moving_target", "specification",
                           "the plant file asks for design.moving_target but the design has none" if mt is None else
                           "the design has moving-target modes its plant file does not ask for")
        return
    p = d.plant
    yield claim_le("specification.moving_target.kappa", "specification",
                   f"moving-target modes: {mt.kappa} designed, {len(asked.modes)} asked (absolute difference)",
                   abs(mt.kappa - len(asked.modes)), 0)
    same_rule = mt.switching == asked.switching
    yield claim_le("specification.moving_target.switching", "specification",
                   f"switching rule {mt.switching} vs the plant file's {asked.switching} (0: equal)",
                   0.0 if same_rule else 1.0, 0.0)
    _, z = circle_grid(200)
    for i, (m, spec) in enumerate(zip(mt.modes, asked.modes)):
        yield gains_claim(i, p, m, spec)
        try:
            re = moving_target_mode(p.A, p.B, p.C, p.D, d.F, d.kalman.L, m.F_i, m.L_i, p.dt)
        except UNEVALUABLE as exc:
            yield claim_failed(f"moving_target.realization.{i}", "structural", f"mode {i}: {exc}")
            continue
        yield claim_le(f"moving_target.realization.{i}", "structural",
                       f"mode {i}: its plant side's map (y, v) -> u vs the nominal one and V_0i X vs X_i + Q_i N_hat_i "
                       "on 200 frequencies (relative, th1)", re.error, MOVING_TARGET_RTOL)
        stored = max(_rel_response(getattr(m, q), getattr(re, q), z) for q in ("Q_i", "prefilter", "V_0i"))
        yield claim_le(f"moving_target.filters.{i}", "structural",
                       f"mode {i}: stored Q_i, X_i + Q_i N_hat_i, V_0i vs rebuilt from F_i, L_i (relative, 200 "
                       "frequencies)", stored, MOVING_TARGET_RTOL)
