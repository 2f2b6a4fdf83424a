"""The work of one member of a fixed-design sweep: the nominal design evaluated on the member plant.

The nominal design is synthesized once, at the base plant, by :func:`~.run.run_sweep`, and reaches the
workers as its bundle document (plain data; every worker rebuilds the :class:`~cpsdesign.synthesis.pipeline.Design`
once, :func:`nominal_design`). :func:`evaluate_member` is what a worker runs per member: it never
raises for a member that fails (an invalid member plant, a member of other dimensions, a bug); the
failure is the member's outcome.
"""

from __future__ import annotations

import math
import time
from typing import Any, Mapping, Sequence

from .job import CLAIMS_FAILED, OK, PointResult, claim_rows, record_error
from .points import Point

__all__ = ["DETECTORS", "evaluate_member", "member_columns", "nominal_design"]

#: The detectors evaluated per mode (:data:`cpsdesign.verification.robust.DETECTORS`).
DETECTORS = ("fault", "attack")

_CACHE: dict[str, Any] = {}


def member_columns(modes: Sequence[str]) -> list[tuple[str, str]]:
    """(column, type) of a member's results: the radii of its ``A + B F`` and ``A - L C`` (nominal
    ``F``, ``L``), the worst loop radius and false-alarm factor over the modes, and per mode the loop's
    radius, ``gamma_r_y`` on the member beside the nominal one (``eq16-21b``), ``gamma_theta_a``
    (``eq16-21a``, plant independent) and every detector's predicted and measured false-alarm rate."""
    cols = [("member.rho_A_plus_BF", "float"), ("member.rho_A_minus_LC", "float"),
            ("member.radius_max", "float"), ("member.far_factor_max", "float"),
            ("far.alpha", "float"), ("far.interval_lower", "float"), ("far.interval_upper", "float")]
    for m in modes:
        cols += [(f"member.spectral_radius.{m}", "float"), (f"gamma_r_y.{m}", "float"),
                 (f"gamma_r_y_nominal.{m}", "float"), (f"gamma_theta_a.{m}", "float")]
        for det in DETECTORS:
            cols += [(f"far.predicted.{det}.{m}", "float"), (f"far.measured.{det}.{m}", "float"),
                     (f"far.measured_lower.{det}.{m}", "float"), (f"far.measured_upper.{det}.{m}", "float")]
    return cols


def nominal_design(doc: dict, key: str):
    """The :class:`~cpsdesign.synthesis.pipeline.Design` of the bundle document ``doc`` (rebuilt once per process;
    ``key`` identifies it: the sweep's fingerprint)."""
    if key not in _CACHE:
        from ..bundle.io import from_document
        from ..bundle.schema import BundleDoc

        _CACHE.clear()
        _CACHE[key] = from_document(BundleDoc.model_validate(doc))
    return _CACHE[key]


def _factor(predicted: float | None, alpha: float) -> float:
    """How many times ``predicted`` is above or below ``alpha`` (``>= 1``; ``inf`` for a rate of 0)."""
    if predicted is None:
        return math.inf
    if predicted <= 0:
        return math.inf
    return max(predicted / alpha, alpha / predicted)


def _values(ev) -> dict[str, Any]:
    out: dict[str, Any] = {"member.rho_A_plus_BF": ev.rho_A_plus_BF, "member.rho_A_minus_LC": ev.rho_A_minus_LC}
    radii, factors = [], []
    for name, m in ev.modes.items():
        radii.append(m.spectral_radius)
        out.update({f"member.spectral_radius.{name}": m.spectral_radius, f"gamma_r_y.{name}": m.gamma_r_y,
                    f"gamma_r_y_nominal.{name}": m.gamma_r_y_nominal, f"gamma_theta_a.{name}": m.gamma_theta_a})
        if not m.detectors:
            factors.append(math.inf)
        for r in m.detectors:
            factors.append(_factor(r.predicted, r.alpha))
            lo, hi = r.measured_interval or (None, None)
            out.update({"far.alpha": r.alpha, "far.interval_lower": r.interval[0], "far.interval_upper": r.interval[1],
                        f"far.predicted.{r.detector}.{name}": r.predicted, f"far.measured.{r.detector}.{name}": r.measured,
                        f"far.measured_lower.{r.detector}.{name}": lo, f"far.measured_upper.{r.detector}.{name}": hi})
    out["member.radius_max"] = max(radii) if radii else None
    out["member.far_factor_max"] = max(factors) if factors else None
    return out


def evaluate_member(nominal: dict, key: str, plant_doc: dict, point: Point, options: Mapping[str, Any],
                    keep_claims: bool = True) -> PointResult:
    """Evaluate the nominal design (bundle document ``nominal``) on the member plant of ``point``.

    Parameters
    ----------
    nominal : dict
        The nominal design's bundle document (:func:`cpsdesign.bundle.io.to_document`).
    key : str
        Its identity for the per-process cache (:func:`nominal_design`).
    plant_doc : dict
        The member's plant document (:func:`cpsdesign.sweep.points.apply_point`).
    point : Point
        The member's parameters, id and seed (the root of its Monte Carlo).
    options : mapping
        ``runs`` and ``samples`` of :func:`cpsdesign.verification.robust.evaluate_on_member`.
    keep_claims : bool
        Keep every claim in the record's ``claims``.

    Returns
    -------
    PointResult
        ``record`` holds ``point_id``, the parameters, ``seed``, ``outcome`` (``ok`` when every
        ``robust.*`` claim passes, ``claims_failed``, ``error``), ``error``, ``message`` (the failed
        claims and the evaluation's notes), the :func:`member_columns`, ``n_claims``, ``n_failed``,
        ``failed_claims``, ``claims`` and ``evaluate_seconds``.
    """
    from ..plantfile.read import parse_plant_section
    from ..verification.robust import evaluate_on_member

    rec: dict[str, Any] = {"point_id": point.id, **point.params, "seed": point.seed, "outcome": OK,
                           "error": "", "message": ""}
    error: type[BaseException] | None = None
    passed: bool | None = None
    t0 = time.perf_counter()
    try:
        d = nominal_design(nominal, key)
        member = parse_plant_section(plant_doc, source=f"member {point.id}")
        ev = evaluate_on_member(d, member, runs=int(options["runs"]), samples=int(options["samples"]),
                                seed=point.seed)
        rec.update(_values(ev))
        failed = list(ev.failed)
        passed = not failed
        rec.update({"n_claims": len(ev.claims), "n_failed": len(failed), "failed_claims": ",".join(failed)})
        if keep_claims:
            rec["claims"] = claim_rows(ev.claims)
        msg = [f"{len(failed)} claim(s) failed: {', '.join(failed)}"] if failed else []
        rec.update(outcome=CLAIMS_FAILED if failed else OK, message="; ".join(msg + list(ev.notes)))
    except Exception as exc:  # noqa: BLE001 -- a failed member is recorded, never fatal
        error = record_error(rec, exc)
    rec["evaluate_seconds"] = time.perf_counter() - t0
    return PointResult(rec, error, passed)
