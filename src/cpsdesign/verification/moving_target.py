"""Structural and specification claims of a design's moving-target modes (Theorem ``th1``), for ``verify``.

Nothing stored is trusted: each mode's filters are rebuilt from its stored ``F_i``, ``L_i`` and the nominal
gains (:func:`cpsdesign.synthesis.moving_target.moving_target_mode`, which checks the realization), compared with the
stored ones by frequency response, and the gains are recomputed from what the embedded plant file asks for.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from ..errors import CpsDesignError
from ..lti.systems import circle_grid, freqresp
from ..lti.tolerances import MOVING_TARGET_RTOL, ROUNDING_RTOL
from ..synthesis.moving_target import mode_gains, moving_target_mode
from ..synthesis.pipeline import Design
from .claims import Claim, claim_failed, claim_le

__all__ = ["UNEVALUABLE", "moving_target_claims"]

#: What a recomputation from a tampered bundle may raise (a failed claim, not an internal error): the design's
#: own checks, and the Riccati / linear-algebra solvers' errors on numbers far outside any design
#: (``ArithmeticError`` covers slycot's SlycotArithmeticError).
UNEVALUABLE = (CpsDesignError, ValueError, ArithmeticError, np.linalg.LinAlgError)


def _rel_response(a, b, z) -> float:
    Gb = freqresp(b, z)
    return float(np.abs(freqresp(a, z) - Gb).max() / max(np.abs(Gb).max(), 1e-300))


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300))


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
        try:
            F_i, L_i = mode_gains(p.A, p.B, p.C, p.Sigma_w, p.Sigma_nu, spec)
            err = max(_rel(m.F_i, F_i), _rel(m.L_i, L_i))
            yield claim_le(f"specification.moving_target.gains.{i}", "specification",
                           f"mode {i}: stored F_i, L_i vs the plant file's (given, LQ or Kalman; relative)", err,
                           ROUNDING_RTOL)
        except UNEVALUABLE as exc:
            yield claim_failed(f"specification.moving_target.gains.{i}", "specification", f"mode {i}: {exc}")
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
