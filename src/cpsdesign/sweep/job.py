"""The work of one point: synth + verify in-process, as one flat record.

:func:`evaluate_point` is what a Dask worker runs. It never raises for a point that fails: the
failure (invalid plant, a design step, the solver, infeasibility, a failed claim, or a bug) is the
point's outcome, with the exception's class and message.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ..errors import CpsDesignError
from .points import Point

__all__ = ["CLAIMS_FAILED", "DELAY_CLAIMS", "ERROR", "OK", "PointResult", "claim_rows", "delay_columns", "design_columns",
           "evaluate_point", "record_error"]

#: Outcomes of a point.
OK, CLAIMS_FAILED, ERROR = "ok", "claims_failed", "error"


@dataclass(frozen=True)
class PointResult:
    """A point's record (column -> value) and the class of the exception that ended it, if any."""

    record: dict[str, Any]
    error: type[BaseException] | None
    passed: bool | None


def design_columns(modes: Sequence[str]) -> list[tuple[str, str]]:
    """(column, type) of the design numbers kept per point: every mode's gamma levels (problems
    ``eq16-21a``/``eq16-21b``), thresholds and switch-off horizon; the traditional gamma and the fault threshold."""
    cols = [("gamma.traditional", "float"), ("threshold.fault", "float")]
    for m in modes:
        cols += [(f"gamma_theta_a.{m}", "float"), (f"gamma_r_y.{m}", "float"),
                 (f"threshold.attack.{m}", "float"), (f"threshold.switch_off.{m}", "float"),
                 (f"threshold.stealthy_additive.{m}", "float"), (f"threshold.stealthy_multiplicative.{m}", "float"),
                 (f"switch_off.horizon.{m}", "int")]
    return cols


#: The verify claims whose measured and predicted median delays (``Claim.details``) become columns.
DELAY_CLAIMS = ("fault.detection.delay", "attack.detection.delay", "switch.on.delay", "switch.off.delay")
_DELAY_KEYS = (("measured_s", "measured_median_delay_s"), ("predicted_s", "predicted_median_delay_s"))


def delay_columns() -> list[tuple[str, str]]:
    """(column, type) of the median delays in seconds kept per verified point: ``<claim id>.measured_s``
    and ``<claim id>.predicted_s`` for each of :data:`DELAY_CLAIMS` (null when the point's verify has no
    such claim, or when more than half of its runs raised no alarm)."""
    return [(f"{cid}.{col}", "float") for cid in DELAY_CLAIMS for col, _ in _DELAY_KEYS]


def _delay_values(claims) -> dict[str, float | None]:
    out: dict[str, float | None] = {name: None for name, _ in delay_columns()}
    for c in claims:
        if c.id in DELAY_CLAIMS:
            for col, key in _DELAY_KEYS:
                v = c.details.get(key)
                out[f"{c.id}.{col}"] = float(v) if v is not None and math.isfinite(v) else None
    return out


def _design_values(d) -> dict[str, Any]:
    out: dict[str, Any] = {"gamma.traditional": float(d.traditional.gamma),
                           "threshold.fault": float(d.fault_detector.threshold)}
    for name, m in d.modes.items():
        sa, sm = m.stealthy_additive, m.stealthy_multiplicative
        out.update({f"gamma_theta_a.{name}": float(m.gamma_theta_a), f"gamma_r_y.{name}": float(m.gamma_r_y),
                    f"threshold.attack.{name}": float(m.attack.threshold),
                    f"threshold.switch_off.{name}": float(m.switch_off.threshold.r2_threshold),
                    f"threshold.stealthy_additive.{name}": None if sa is None else float(sa.threshold),
                    f"threshold.stealthy_multiplicative.{name}": None if sm is None else float(sm.threshold),
                    f"switch_off.horizon.{name}": int(m.switch_off.bounds.horizon)})
    return out


def _num(x: float | None) -> float | None:
    return None if x is None else float(x)


def claim_rows(claims) -> list[dict[str, Any]]:
    """Claims as the rows of the table's ``claims`` column."""
    return [{"id": c.id, "kind": c.kind, "value": _num(c.value), "relation": c.relation, "bound": _num(c.bound),
             "lower": _num(c.lower), "upper": _num(c.upper), "p_value": _num(c.p_value), "level": _num(c.level),
             "passed": bool(c.passed), "description": c.description} for c in claims]


def record_error(rec: dict[str, Any], exc: BaseException) -> type[BaseException]:
    """Record ``exc`` as the outcome of a point (or member) in ``rec``; return its class.

    The message is the library error's own (:class:`~cpsdesign.errors.CpsDesignError`), or for any
    other exception its class name and message (a bug or a resource error: recorded, never fatal).
    """
    error = type(exc)
    message = str(exc) if isinstance(exc, CpsDesignError) else f"{error.__name__}: {exc}"
    rec.update(outcome=ERROR, error=error.__name__, message=message)
    return error


def evaluate_point(plant_doc: dict, point: Point, verify_options: Mapping[str, Any] | None,
                   keep_claims: bool = True) -> PointResult:
    """Synthesize and verify the plant document of ``point``.

    Parameters
    ----------
    plant_doc : dict
        The point's plant document (:func:`cpsdesign.sweep.points.apply_point`).
    point : Point
        Its parameters, id and seed (the seed of every Monte Carlo stream of its verify).
    verify_options : mapping or None
        ``scenarios`` and ``runs`` of :func:`cpsdesign.verification.pipeline.verify`; ``None``: synth only.
    keep_claims : bool
        Keep every claim (id, value, bound, verdict, description) in the record's ``claims``.

    Returns
    -------
    PointResult
        ``record`` holds ``point_id``, the parameters, ``seed``, ``outcome`` (``ok``,
        ``claims_failed`` or ``error``), ``error`` (the exception's class name), ``message``, the
        :func:`design_columns`, ``n_claims``, ``n_failed``, ``failed_claims``, ``claims`` and the
        seconds of synth and verify.
    """
    from ..plantfile.read import parse_plant
    from ..synthesis.pipeline import design
    from ..verification.pipeline import verify

    rec: dict[str, Any] = {"point_id": point.id, **point.params, "seed": point.seed, "outcome": OK,
                           "error": "", "message": "", "synth_seconds": None, "verify_seconds": None}
    error: type[BaseException] | None = None
    passed: bool | None = None
    t0 = time.perf_counter()
    try:
        d = design(parse_plant(plant_doc, source=f"point {point.id}"))
        rec["synth_seconds"] = time.perf_counter() - t0
        rec.update(_design_values(d))
        if verify_options is not None:
            t1 = time.perf_counter()
            report = verify(d, seed=point.seed, runs=verify_options.get("runs"),
                            scenarios=verify_options.get("scenarios", "all"), label=f"point {point.id}")
            rec["verify_seconds"] = time.perf_counter() - t1
            failed = [c.id for c in report.claims if not c.passed]
            passed = not failed
            rec.update(_delay_values(report.claims))
            rec.update({"n_claims": len(report.claims), "n_failed": len(failed), "failed_claims": ",".join(failed)})
            if keep_claims:
                rec["claims"] = claim_rows(report.claims)
            if failed:
                rec.update(outcome=CLAIMS_FAILED, message=f"{len(failed)} claim(s) failed: {', '.join(failed)}")
    except Exception as exc:  # noqa: BLE001 -- a failed point is recorded, never fatal
        error = record_error(rec, exc)
    if rec["synth_seconds"] is None:
        rec["synth_seconds"] = time.perf_counter() - t0
    for key in ("synth_seconds", "verify_seconds"):
        if rec[key] is not None and not math.isfinite(rec[key]):
            rec[key] = None
    return PointResult(rec, error, passed)
