"""The design bundle (SPEC §4.2): a directory holding ``bundle.json`` and ``manifest.json``.

Writing is atomic: everything goes to a temporary sibling directory that is renamed into
place only when complete, so a failed run leaves no bundle behind. Reading validates the
format with a strict schema and raises :class:`~cpsdesign.errors.BundleError`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict, ValidationError

from . import __version__
from .design import Design
from .errors import BundleError, OutputExistsError
from .lti import ss_to_dict
from .schema import problems_from_validation

FORMAT = "cpsdesign-bundle/1"
BUNDLE_FILE = "bundle.json"
MANIFEST_FILE = "manifest.json"


def _m(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def bundle_dict(d: Design) -> dict[str, Any]:
    """The JSON document of a design (SPEC §4.2)."""
    p = d.plant
    modes = {}
    for name, m in d.modes.items():
        modes[name] = {
            "Q_r1": ss_to_dict(m.Q_r1),
            "Q_r2": ss_to_dict(m.Q_r2),
            "Q_uMC": ss_to_dict(m.Q_uMC),
            "gamma_theta_a": m.gamma_theta_a,
            "gamma_r_y": m.gamma_r_y,
            "origin": dict(m.origin),
            "certificates": {q: c.to_dict() for q, c in m.certificates.items()},
            "detectors": _mode_detectors(m),
        }
    return {
        "format": FORMAT,
        "generator": f"cpsdesign {__version__}",
        "name": p.name,
        "plant": {
            "A": _m(p.A), "B": _m(p.B), "C": _m(p.C), "D": _m(p.D), "dt": p.dt,
            "Sigma_w": _m(p.Sigma_w), "Sigma_nu": _m(p.Sigma_nu),
            "E_f": _m(p.E_f), "F_f": _m(p.F_f),
        },
        "gains": {"F": _m(d.F), "L": _m(d.kalman.L), "Sigma_ry": _m(d.kalman.Sigma_ry),
                  "P": _m(d.kalman.P)},
        "detectors": {
            "fault": {"threshold": d.fault_detector.threshold, "dof": d.fault_detector.dof,
                      "far": d.fault_detector.far},
            "schedule": {"phases": [[n, t] for n, t in d.schedule.phases],
                         "period": d.schedule.period, "start": d.schedule.start},
        },
        "stealthy": None if d.source.design.stealthy is None else {
            "Psi": ss_to_dict(d.source.design.stealthy.Psi),
            "window": d.source.design.stealthy.window,
        },
        "modes": modes,
        "traditional": {
            "Q": ss_to_dict(d.traditional.Q),
            "gamma": d.traditional.gamma,
            "gamma_zero": d.traditional.gamma_zero,
            "certificate": d.traditional.certificate.to_dict(),
        },
        "checks": dict(d.checks),
    }


def _mode_detectors(m) -> dict[str, Any]:
    a, so = m.attack, m.switch_off
    b, t = so.bounds, so.threshold
    out: dict[str, Any] = {
        "attack": {"R": ss_to_dict(a.R), "post_filter": ss_to_dict(a.post_filter),
                   "Sigma_r1": _m(a.innovation.Sigma), "threshold": a.threshold, "dof": a.dof,
                   "far": a.far},
        "switch_off": {"s": b.s, "horizon": b.horizon, "L0": b.L0, "tau": b.tau,
                       "sigma_min": b.sigma_min, "sigma_max": b.sigma_max, "L_l": b.L_l,
                       "L_u": b.L_u, "dof": t.dof, "far": t.far, "convention": t.convention,
                       "r2_threshold": t.r2_threshold, "J_th": list(t.J_th)},
    }
    if m.stealthy_additive is not None:
        sa, sm = m.stealthy_additive, m.stealthy_multiplicative
        c = sm.calibration
        out["stealthy_additive"] = {"Q_Psi": ss_to_dict(sa.pdd.Q_Psi),
                                    "post_filter": ss_to_dict(sa.post_filter),
                                    "threshold": sa.threshold, "dof": sa.dof, "far": sa.test.far}
        out["stealthy_multiplicative"] = {
            "window": sm.window, "threshold": sm.threshold, "far": c.far,
            "calibration": {"method": "Monte Carlo of the GLR statistic on N(0, I) windows",
                            "n_samples": c.n_samples, "seed": c.seed,
                            "standard_error": c.standard_error, "ci95": list(c.ci95),
                            "wilks_threshold": c.wilks_threshold,
                            "bartlett_threshold": c.bartlett_threshold}}
    return out


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_bundle(doc: dict[str, Any], out: str | Path, *, force: bool = False) -> Path:
    """Write ``doc`` as a bundle directory at ``out``, atomically.

    Parameters
    ----------
    doc : dict
        The bundle document (:func:`bundle_dict`).
    out : path
        Target directory.
    force : bool
        Replace an existing bundle at ``out``.

    Raises
    ------
    OutputExistsError
        If ``out`` exists and ``force`` is false.
    """
    out = Path(out)
    if out.exists() and not force:
        raise OutputExistsError(f"{out} exists; pass --force to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        text = json.dumps(doc, indent=1, allow_nan=False)
        (tmp / BUNDLE_FILE).write_text(text + "\n", encoding="utf-8")
        manifest = {"files": {BUNDLE_FILE: _sha256(tmp / BUNDLE_FILE)}}
        (tmp / MANIFEST_FILE).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


# ---------------------------------------------------------------------------------------
# Reading


Num = Annotated[float, Strict(), AllowInfNan(False)]
Matrix = list[list[Num]]


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow", frozen=True)


class SSDict(_Open):
    A: list[list[Num]] | list[Any]
    B: list[list[Num]] | list[Any]
    C: list[list[Num]] | list[Any]
    D: Matrix
    dt: Annotated[Num, Field(gt=0)]


class PlantDict(_Open):
    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix
    dt: Annotated[Num, Field(gt=0)]
    Sigma_w: Matrix
    Sigma_nu: Matrix


class GainsDict(_Open):
    F: Matrix
    L: Matrix
    Sigma_ry: Matrix
    P: Matrix


class FaultDict(_Open):
    threshold: Num
    dof: int
    far: Num


class DetectorsDict(_Open):
    fault: FaultDict


class ModeDict(_Open):
    Q_r1: SSDict
    Q_r2: SSDict
    Q_uMC: SSDict
    gamma_theta_a: Num
    gamma_r_y: Num


class TraditionalDict(_Open):
    Q: SSDict
    gamma: Num


class BundleDoc(_Open):
    format: str
    plant: PlantDict
    gains: GainsDict
    detectors: DetectorsDict
    modes: dict[str, ModeDict]
    traditional: TraditionalDict


def read_bundle(path: str | Path) -> dict[str, Any]:
    """Load and validate a bundle directory (or its ``bundle.json``).

    Returns the parsed document (plain JSON types).

    Raises
    ------
    BundleError
        Missing or unreadable file, invalid JSON, a wrong ``format`` tag, or a document that
        does not follow SPEC §4.2 (each problem with its path).
    """
    path = Path(path)
    file = path / BUNDLE_FILE if path.is_dir() else path
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BundleError(f"{file}: no such file (is {path} a bundle written by 'cpsdesign synth'?)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BundleError(f"{file}: cannot read ({exc})") from None
    try:
        doc = json.loads(text, parse_constant=lambda c: math.nan)
    except json.JSONDecodeError as exc:
        raise BundleError(f"{file}: invalid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise BundleError(f"{file}: format: expected '{FORMAT}'; found {found!r}")
    try:
        BundleDoc.model_validate(doc)
    except ValidationError as exc:
        lines = "; ".join(str(p) for p in problems_from_validation(exc))
        raise BundleError(f"{file}: {lines}") from None
    return doc


def manifest_mismatches(path: str | Path) -> list[str]:
    """Files of the bundle whose sha256 differs from ``manifest.json`` (missing ones included)."""
    path = Path(path)
    try:
        manifest = json.loads((path / MANIFEST_FILE).read_text(encoding="utf-8"))
        files = manifest["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return [MANIFEST_FILE]
    bad = []
    for name, digest in files.items():
        f = path / name
        if not f.is_file() or _sha256(f) != digest:
            bad.append(name)
    return bad
