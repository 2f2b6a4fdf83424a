"""The design bundle: a :class:`~cpsdesign.synthesis.pipeline.Design` written to, and read from, a directory.

A bundle directory holds ``bundle.json`` (format ``cpsdesign-bundle/2``, schema
:mod:`cpsdesign.bundle.schema`) and ``manifest.json`` (sha256 of every file). :func:`write`
is atomic and exclusive (:mod:`cpsdesign.bundle.outpath`): everything goes to a temporary sibling
directory that is renamed into place only when complete, so a failed or interrupted run leaves
no bundle and no temporary directory behind, and ``force`` replaces only a bundle. :func:`read` validates the document
against the strict schema and rebuilds the same typed :class:`Design` that ``synth``
produced: the round trip is lossless (systems equal by their realization, hence by frequency
response). Quantities that follow from stored ones (the coprime factors, the objective
systems, residuals) are recomputed on reading and never stored.

The bundle carries the text of the plant file it was designed from, so that ``verify`` can
check the design against what was asked for.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
from pathlib import Path
from types import MappingProxyType
from typing import Any

import control as ct
import numpy as np
from pydantic import ValidationError

from .. import __version__
from .. import detectors as det
from ..errors import BundleError, CpsDesignError, DesignError, InputError
from ..lti.factorization import coprime_factors
from ..lti.systems import ss, ss_data, ss_to_dict
from ..plantfile import limits
from ..plantfile.continuous import ContinuousPlant
from ..plantfile.limits import MAX_BUNDLE_BYTES
from ..plantfile.read import Plant, StealthySpec, parse_plant_text
from ..plantfile.schema import problems_from_validation
from ..synthesis.kalman import KalmanPredictor, dare_filter_residual
from ..synthesis.lmi import Certificate
from ..synthesis.pipeline import Design, ModeDesign, mode_design, traditional_design
from . import outpath
from .environment import current_environment
from .moving_target import moving_from_document, moving_to_document
from .schema import FORMAT, RETIRED_FORMATS, BundleDoc, CertificateDoc, ModeDoc, SSDoc

BUNDLE_FILE = "bundle.json"
MANIFEST_FILE = "manifest.json"
#: The files a bundle holds besides its manifest (the manifest lists exactly these).
BUNDLE_FILES = (BUNDLE_FILE,)

__all__ = ["BUNDLE_FILE", "BUNDLE_FILES", "FORMAT", "MANIFEST_FILE", "check_target", "from_document",
           "manifest_mismatches", "non_finite_paths", "not_a_bundle", "read", "read_checked", "to_document", "write"]


# ---------------------------------------------------------------------------------------
# Design -> document


def _m(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _certificate(c: Certificate) -> dict[str, Any]:
    return c.to_dict()


def _chi2(test) -> dict[str, Any]:
    return {"threshold": float(test.threshold), "dof": int(test.dof), "far": float(test.far)}


def _mode_detectors(m: ModeDesign) -> dict[str, Any]:
    a, so = m.attack, m.switch_off
    b, t = so.bounds, so.threshold
    out: dict[str, Any] = {
        "attack": {**_chi2(a.test), "R": ss_to_dict(a.R), "P": _m(a.innovation.P),
                   "Sigma_r1": _m(a.innovation.Sigma), "post_filter": ss_to_dict(a.post_filter)},
        "switch_off": {"s": b.s, "horizon": b.horizon, "L0": b.L0, "tau": b.tau,
                       "sigma_min": b.sigma_min, "sigma_max": b.sigma_max, "L_l": t.L_l,
                       "L_u": t.L_u, "dof": t.dof, "far": t.far, "convention": t.convention,
                       "r2_threshold": t.r2_threshold, "J_th": list(t.J_th)},
    }
    if m.stealthy_additive is not None:
        sa = m.stealthy_additive
        inn = sa.pdd.innovation
        out["stealthy_additive"] = {**_chi2(sa.test), "Q_Psi": ss_to_dict(sa.pdd.Q_Psi), "Gamma": ss_to_dict(sa.pdd.Gamma),
                                    "post_filter": ss_to_dict(inn.R), "P": _m(inn.P), "Sigma": _m(inn.Sigma)}
        if sa.pdd.rank_margin is not None:
            out["stealthy_additive"]["Gamma_rank_margin"] = sa.pdd.rank_margin
    if m.stealthy_multiplicative is not None:
        c = m.stealthy_multiplicative.calibration
        out["stealthy_multiplicative"] = {
            "k": c.k, "window": c.window, "far": c.far, "threshold": c.threshold,
            "standard_error": c.standard_error, "ci95": list(c.ci95), "n_samples": c.n_samples,
            "seed": c.seed, "wilks_threshold": c.wilks_threshold, "bartlett_threshold": c.bartlett_threshold}
    return out


def _plant_doc(p: Plant) -> dict[str, Any]:
    """The plant record; its continuous-time source only when it has one (discrete plants' bundles
    are unchanged)."""
    out = {"name": p.name, "dt": p.dt, "A": _m(p.A), "B": _m(p.B), "C": _m(p.C), "D": _m(p.D),
           "Sigma_w": _m(p.Sigma_w), "Sigma_nu": _m(p.Sigma_nu), "E_f": _m(p.E_f), "F_f": _m(p.F_f)}
    cp = p.continuous
    if cp is not None:
        out["continuous"] = {"method": cp.method, "A": _m(cp.A), "B": _m(cp.B), "C": _m(cp.C), "D": _m(cp.D),
                             "process_intensity": _m(cp.W), "E_f": _m(cp.E_f), "F_f": _m(cp.F_f)}
    return out


def to_document(d: Design) -> dict[str, Any]:
    """The ``bundle.json`` document of a design (plain JSON types)."""
    p = d.plant
    modes = {}
    for name, m in d.modes.items():
        modes[name] = {
            "Q_r1": ss_to_dict(m.Q_r1), "Q_r2": ss_to_dict(m.Q_r2), "Q_uMC": ss_to_dict(m.Q_uMC),
            "gamma_theta_a": m.gamma_theta_a, "omega_theta_a": m.omega_theta_a,
            "gamma_r_y": m.gamma_r_y, "omega_r_y": m.omega_r_y,
            "origin": dict(m.origin),
            "certificates": {q: _certificate(c) for q, c in m.certificates.items()},
            "detectors": _mode_detectors(m),
        }
    t = d.traditional
    moving = {} if d.moving_target is None else {"moving_target": moving_to_document(d.moving_target)}
    return {
        "format": FORMAT,
        "generator": f"cpsdesign {__version__}",
        "plant_file": {"source": d.plant_file.source, "text": d.plant_file.text},
        "plant": _plant_doc(p),
        "gains": {"F": _m(d.F), "L": _m(d.kalman.L), "P": _m(d.kalman.P),
                  "Sigma_ry": _m(d.kalman.Sigma_ry)},
        "detectors": {
            "fault": _chi2(d.fault_detector.test),
            "schedule": {"phases": [[n, s] for n, s in d.schedule.phases], "start": d.schedule.start},
        },
        "stealthy": None if d.stealthy is None else {"Psi": ss_to_dict(d.stealthy.Psi),
                                                     "window": d.stealthy.window},
        "modes": modes,
        "traditional": {"Q": ss_to_dict(t.Q), "gamma": t.gamma, "omega": t.omega,
                        "gamma_zero": t.gamma_zero, "certificate": _certificate(t.certificate)},
        **moving,
        "environment": dict(d.environment) if d.environment is not None else current_environment(),
    }


# ---------------------------------------------------------------------------------------
# document -> Design


def _arr(rows, shape: tuple[int, int], what: str) -> np.ndarray:
    a = np.asarray(rows, dtype=float)
    if a.size == 0:
        a = a.reshape(shape if 0 in shape else (0, 0))
    if a.shape != shape:
        raise BundleError(f"{what}: expected a {shape[0]}x{shape[1]} matrix; found shape {a.shape}")
    return a


def _sys(doc: SSDoc, shape: tuple[int, int], dt: float, what: str) -> ct.StateSpace:
    """A stored system, checked to be ``shape = (outputs, inputs)`` with the plant's sample time."""
    D = _arr(doc.D, shape, f"{what}.D")
    n = len(doc.A)
    if n > limits.MAX_STORED_STATES:
        raise BundleError(f"{what}.A: expected at most {limits.MAX_STORED_STATES} states; found {n}")
    A = _arr(doc.A, (n, n), f"{what}.A")
    B = _arr(doc.B, (n, shape[1]), f"{what}.B")
    C = _arr(doc.C, (shape[0], n), f"{what}.C")
    if not np.isclose(doc.dt, dt, rtol=1e-12, atol=0.0):
        raise BundleError(f"{what}.dt: expected the plant's sample time {dt:g}; found {doc.dt:g}")
    return ss(A, B, C, D, dt)


def _certificate_from(doc: CertificateDoc) -> Certificate:
    fields = doc.model_dump()
    fields["cond"] = dict(fields["cond"])
    fields["notes"] = tuple(fields["notes"])
    return Certificate(**fields)


def _innovation(R: ct.StateSpace, G: ct.StateSpace, Sigma_in, P, Sigma) -> det.InnovationFilter:
    """The stored innovation filter ``R = (A - L C, -L, W C, W)`` with ``L``, ``W`` read off ``R``."""
    _, B_R, _, D_R = ss_data(R)
    L = -B_R
    return det.InnovationFilter(R=R, L=L, P=P, Sigma=Sigma, W=D_R,
                                dare_residual=det.innovation_dare_residual(G, Sigma_in, P, L))


def _mode(name: str, m: ModeDoc, plant: Plant, factors, Sigma_ry, stealthy) -> ModeDesign:
    n_u, n_y, dt = plant.n_u, plant.n_y, plant.dt
    at = f"modes.{name}"
    Q_r1 = _sys(m.Q_r1, (n_y, n_y), dt, f"{at}.Q_r1")
    Q_r2 = _sys(m.Q_r2, (n_y, n_u), dt, f"{at}.Q_r2")
    Q_uMC = _sys(m.Q_uMC, (n_u, n_y), dt, f"{at}.Q_uMC")
    d = m.detectors
    a = d.attack
    R = _sys(a.R, (n_y, n_y), dt, f"{at}.detectors.attack.R")
    n_R = ss_data(R)[0].shape[0]
    innovation = _innovation(R, Q_r1, Sigma_ry, _arr(a.P, (n_R, n_R), f"{at}.detectors.attack.P"),
                             _arr(a.Sigma_r1, (n_y, n_y), f"{at}.detectors.attack.Sigma_r1"))
    attack = det.AttackDetector(
        innovation=innovation,
        post_filter=_sys(a.post_filter, (n_y, n_y), dt, f"{at}.detectors.attack.post_filter"),
        test=det.ChiSquareTest(a.dof, a.far, a.threshold))
    so = d.switch_off
    if limits.switch_off_bytes(so.s, so.horizon, n_y) > limits.MAX_SWITCH_OFF_BYTES:
        raise BundleError(f"{at}.detectors.switch_off: s = {so.s} and horizon = {so.horizon} need more than "
                          f"{limits.MAX_SWITCH_OFF_BYTES / 2 ** 30:g} GiB for the switch-off stacking H")
    switch_off = det.SwitchOffDetector(
        bounds=det.SwitchOffBounds(so.s, so.horizon, so.L0, so.tau, so.sigma_min, so.sigma_max),
        threshold=det.SwitchOffThreshold(so.L_l, so.L_u, so.dof, so.far, so.convention,
                                         so.r2_threshold, (so.J_th[0], so.J_th[1], so.J_th[2])))
    additive = multiplicative = None
    if d.stealthy_additive is not None:
        if stealthy is None:
            raise BundleError(f"{at}.detectors.stealthy_additive: the bundle has no 'stealthy' section")
        sa = d.stealthy_additive
        Gamma = _sys(sa.Gamma, (n_y, n_y), dt, f"{at}.detectors.stealthy_additive.Gamma")
        post = _sys(sa.post_filter, (n_y, n_y), dt, f"{at}.detectors.stealthy_additive.post_filter")
        n_p = ss_data(post)[0].shape[0]
        pdd = det.PDDFilter(
            Q_Psi=_sys(sa.Q_Psi, (n_y, n_u), dt, f"{at}.detectors.stealthy_additive.Q_Psi"), Gamma=Gamma,
            innovation=_innovation(post, Gamma, Sigma_ry,
                                   _arr(sa.P, (n_p, n_p), f"{at}.detectors.stealthy_additive.P"),
                                   _arr(sa.Sigma, (n_y, n_y), f"{at}.detectors.stealthy_additive.Sigma")),
            rank_margin=sa.Gamma_rank_margin)
        additive = det.StealthyAdditiveDetector(pdd=pdd, test=det.ChiSquareTest(sa.dof, sa.far, sa.threshold))
        if d.stealthy_multiplicative is not None:
            g = d.stealthy_multiplicative
            multiplicative = det.StealthyMultiplicativeDetector(pdd=pdd, calibration=det.GLRCalibration(
                k=g.k, window=g.window, far=g.far, threshold=g.threshold, standard_error=g.standard_error,
                ci95=(g.ci95[0], g.ci95[1]), n_samples=g.n_samples, seed=g.seed, wilks_threshold=g.wilks_threshold,
                bartlett_threshold=g.bartlett_threshold))
    elif d.stealthy_multiplicative is not None:
        raise BundleError(f"{at}.detectors.stealthy_multiplicative: stored without stealthy_additive "
                          "(both use the same r_PDD post-filter)")
    levels = {"gamma_theta_a": m.gamma_theta_a, "omega_theta_a": m.omega_theta_a,
              "gamma_r_y": m.gamma_r_y, "omega_r_y": m.omega_r_y}
    origin = {q: m.origin.get(q, "") for q in ("Q_r1", "Q_r2", "Q_uMC")}
    missing = [q for q, o in origin.items() if not o]
    if missing:
        raise BundleError(f"{at}.origin: expected the keys Q_r1, Q_r2, Q_uMC; missing {', '.join(missing)}")
    return mode_design(name, Q_r1, Q_r2, Q_uMC, factors=factors, levels=levels, origin=origin,
                       certificates={q: _certificate_from(c) for q, c in m.certificates.items()},
                       attack=attack, switch_off=switch_off, stealthy_additive=additive,
                       stealthy_multiplicative=multiplicative)


def _same_modes(stored: tuple[str, ...], asked: tuple[str, ...]) -> None:
    """The bundle holds no mode its plant file does not ask for (a missing one fails verify's
    specification claim)."""
    extra = [m for m in stored if m not in asked]
    if extra:
        shown = ", ".join(extra[:5]) + (f", ... ({len(extra)} modes)" if len(extra) > 5 else "")
        raise BundleError(f"modes: expected only the modes of the embedded plant file ({', '.join(asked)}); "
                          f"found {shown}")


def from_document(doc: BundleDoc) -> Design:
    """Rebuild the :class:`Design` of a validated bundle document.

    Raises
    ------
    BundleError
        If the embedded plant file is invalid, or a stored array or system has the wrong
        shape for the stored plant.
    """
    try:
        plant_file = parse_plant_text(doc.plant_file.text, doc.plant_file.source)
    except InputError as exc:
        raise BundleError(f"plant_file: the embedded plant file is invalid: {exc}") from None
    _same_modes(tuple(doc.modes), tuple(plant_file.design.modes))
    pd = doc.plant
    # n_x from A, n_y from C and n_u from D: every other shape is checked against them.
    n_x, n_y = len(pd.A), len(pd.C)
    n_u = len(pd.D[0]) if pd.D else 0
    n_f = len(pd.F_f[0]) if pd.F_f and pd.F_f[0] else 0
    for what, n, most in (("plant.A: states", n_x, limits.MAX_STATES), ("plant.D: inputs", n_u, limits.MAX_CHANNELS),
                          ("plant.C: outputs", n_y, limits.MAX_CHANNELS), ("plant.F_f: faults", n_f, limits.MAX_CHANNELS)):
        if n > most:
            raise BundleError(f"{what}: expected at most {most}; found {n}")
    cd = pd.continuous
    source = None if cd is None else ContinuousPlant(
        _arr(cd.A, (n_x, n_x), "plant.continuous.A"), _arr(cd.B, (n_x, n_u), "plant.continuous.B"),
        _arr(cd.C, (n_y, n_x), "plant.continuous.C"), _arr(cd.D, (n_y, n_u), "plant.continuous.D"),
        _arr(cd.E_f, (n_x, n_f), "plant.continuous.E_f"), _arr(cd.F_f, (n_y, n_f), "plant.continuous.F_f"),
        _arr(cd.process_intensity, (n_x, n_x), "plant.continuous.process_intensity"), cd.method)
    plant = Plant(pd.name, pd.dt, _arr(pd.A, (n_x, n_x), "plant.A"), _arr(pd.B, (n_x, n_u), "plant.B"),
                  _arr(pd.C, (n_y, n_x), "plant.C"), _arr(pd.D, (n_y, n_u), "plant.D"),
                  _arr(pd.Sigma_w, (n_x, n_x), "plant.Sigma_w"), _arr(pd.Sigma_nu, (n_y, n_y), "plant.Sigma_nu"),
                  _arr(pd.E_f, (n_x, n_f), "plant.E_f"), _arr(pd.F_f, (n_y, n_f), "plant.F_f"), source)
    g = doc.gains
    F = _arr(g.F, (n_u, n_x), "gains.F")
    L = _arr(g.L, (n_x, n_y), "gains.L")
    P = _arr(g.P, (n_x, n_x), "gains.P")
    Sigma_ry = _arr(g.Sigma_ry, (n_y, n_y), "gains.Sigma_ry")
    kalman = KalmanPredictor(L=L, P=P, Sigma_ry=Sigma_ry,
                             dare_residual=dare_filter_residual(plant.A, plant.C, plant.Sigma_w,
                                                                plant.Sigma_nu, P))
    factors = coprime_factors(plant.A, plant.B, plant.C, plant.D, F, L, plant.dt)
    stealthy = None
    if doc.stealthy is not None:
        asked = plant_file.design.stealthy
        stealthy = StealthySpec(_sys(doc.stealthy.Psi, (n_y, n_u + n_y), plant.dt, "stealthy.Psi"),
                                doc.stealthy.window, asked.schedule if asked is not None else None)
    modes = {name: _mode(name, m, plant, factors, Sigma_ry, stealthy) for name, m in doc.modes.items()}
    fd = doc.detectors.fault
    t = doc.traditional
    traditional = traditional_design(factors, _sys(t.Q, (n_u, n_y), plant.dt, "traditional.Q"),
                                     gamma=t.gamma, omega=t.omega, gamma_zero=t.gamma_zero,
                                     certificate=_certificate_from(t.certificate))
    sched = doc.detectors.schedule
    moving = None
    if doc.moving_target is not None:
        moving = moving_from_document(doc.moving_target, plant, F, L, plant_file.design.moving_target, _sys, _arr)
    return Design(plant_file=plant_file, plant=plant, F=F, kalman=kalman, factors=factors,
                  fault_detector=det.FaultDetector(Sigma_ry=Sigma_ry, test=det.ChiSquareTest(
                      fd.dof, fd.far, fd.threshold)),
                  modes=MappingProxyType(modes), traditional=traditional,
                  schedule=det.DetectorSchedule(tuple((n, s) for n, s in sched.phases), sched.start),
                  stealthy=stealthy, moving_target=moving,
                  environment=None if doc.environment is None else MappingProxyType(
                      doc.environment.model_dump(exclude_none=True)))


# ---------------------------------------------------------------------------------------
# Files


def non_finite_paths(doc: Any, path: str = "") -> list[str]:
    """The document paths (``modes.nominal.Q_r1.A[0][1]``) of the NaN and infinite numbers in ``doc``."""
    if isinstance(doc, float):
        return [] if math.isfinite(doc) else [path or "<document>"]
    if isinstance(doc, dict):
        return [p for k, v in doc.items() for p in non_finite_paths(v, f"{path}.{k}" if path else str(k))]
    if isinstance(doc, (list, tuple)):
        return [p for i, v in enumerate(doc) for p in non_finite_paths(v, f"{path}[{i}]")]
    return []


def write(design: Design, out: str | Path, *, force: bool = False) -> Path:
    """Write ``design`` as a bundle directory at ``out``, atomically and exclusively
    (:func:`cpsdesign.bundle.outpath.install_directory`).

    Parameters
    ----------
    design : Design
    out : path
        Target directory.
    force : bool
        Replace an existing bundle at ``out`` (a directory holding a manifest that lists
        ``bundle.json``, and nothing but the bundle's files) or an empty directory; anything else
        is never replaced.

    Raises
    ------
    OutputExistsError
        If ``out`` exists and ``force`` is false, if ``out`` is not a bundle, or if another
        process wrote ``out`` meanwhile.
    OutputError
        If the operating system refused a step (permission, read-only, not a directory, disk full).

    Examples
    --------
    >>> import pathlib, tempfile, cpsdesign as cd
    >>> d = cd.read_bundle("designs/golden/robotino")
    >>> out = cd.write_bundle(d, pathlib.Path(tempfile.mkdtemp()) / "bundle")
    >>> sorted(p.name for p in out.iterdir())
    ['bundle.json', 'manifest.json']
    >>> cd.read_bundle(out).modes["nominal"].gamma_r_y == d.modes["nominal"].gamma_r_y
    True
    """
    doc = to_document(design)
    bad = non_finite_paths(doc)
    if bad:
        raise DesignError("the design holds non-finite numbers (an overflow in a design step), at "
                          + ", ".join(bad[:5]) + (f" and {len(bad) - 5} more" if len(bad) > 5 else "")
                          + "; nothing was written")
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"

    def fill(tmp: Path) -> None:
        data = text.encode("utf-8")
        outpath.write_file(tmp / BUNDLE_FILE, data)
        manifest = {"files": {BUNDLE_FILE: hashlib.sha256(data).hexdigest()}}
        outpath.write_file(tmp / MANIFEST_FILE, (json.dumps(manifest, indent=1) + "\n").encode("utf-8"))

    return outpath.install_directory(out, fill, force=force, owned=not_a_bundle, what=WHAT)


#: What ``synth --force`` replaces, for messages.
WHAT = "a cpsdesign bundle (a directory holding manifest.json and bundle.json)"


def check_target(out: str | Path, force: bool = False) -> None:
    """Raise what :func:`write` would raise for ``out`` before anything is designed (see
    :func:`cpsdesign.bundle.outpath.check_directory_target`)."""
    outpath.check_directory_target(Path(out), force, not_a_bundle, WHAT)


def not_a_bundle(path: Path) -> str | None:
    """``None`` when the directory ``path`` is a bundle that ``--force`` may replace: it holds
    only the manifest and the bundle's files, and its manifest is ``{"files": {...}}`` naming
    ``bundle.json`` (the digests need not match: a tampered bundle is still replaced). Else the
    reason it is not."""
    others = sorted(p.name for p in path.iterdir() if p.name not in (MANIFEST_FILE, *BUNDLE_FILES))
    if others:
        shown = ", ".join(repr(n)[:60] for n in others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
        return f"it holds {shown}, which {'is' if len(others) == 1 else 'are'} not a bundle file"
    try:
        manifest = json.loads(_read_text(path / MANIFEST_FILE, path))
    except (BundleError, ValueError, RecursionError):
        return f"it holds no readable {MANIFEST_FILE}"
    listed = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(listed, dict) or BUNDLE_FILE not in listed:
        return f"its {MANIFEST_FILE} does not list {BUNDLE_FILE}"
    return None


def _read_bytes(file: Path, path: Path) -> bytes:
    """The bytes of ``file``, a regular file of at most :data:`MAX_BUNDLE_BYTES` that is not a symbolic
    link (so nothing outside the bundle is read). Opened without following a link and without
    blocking, checked on the open descriptor (no FIFO, device or race between check and read)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(file, flags)
    except FileNotFoundError:
        raise BundleError(f"{file}: no such file (is {path} a bundle written by 'cpsdesign synth'?)") from None
    except OSError as exc:
        if file.is_symlink():
            raise BundleError(f"{file}: expected a regular file; found a symbolic link (a bundle's files are read "
                              "only from inside it)") from None
        raise BundleError(f"{file}: cannot read ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a directory" if stat.S_ISDIR(info.st_mode) else "a special file (FIFO, socket or device)"
            raise BundleError(f"{file}: expected a regular file; found {kind}")
        if info.st_size > MAX_BUNDLE_BYTES:
            raise BundleError(f"{file}: expected at most {MAX_BUNDLE_BYTES} bytes; found {info.st_size}")
        with os.fdopen(fd, "rb") as f:
            fd = -1
            data = f.read(MAX_BUNDLE_BYTES + 1)
    except OSError as exc:
        raise BundleError(f"{file}: cannot read ({exc.strerror or exc})") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > MAX_BUNDLE_BYTES:
        raise BundleError(f"{file}: expected at most {MAX_BUNDLE_BYTES} bytes; found more")
    return data


def _read_text(file: Path, path: Path) -> str:
    """The UTF-8 text of ``file`` (:func:`_read_bytes`)."""
    try:
        return _read_bytes(file, path).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BundleError(f"{file}: cannot read (byte {exc.start} is not UTF-8)") from None


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a finite number")


def _bundle_file(path: Path) -> Path:
    return path / BUNDLE_FILE if path.is_dir() else path


def _parse(data: bytes, file: Path) -> Design:
    """The :class:`Design` of the bytes of a ``bundle.json`` (see :func:`read`)."""
    try:
        raw = json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except UnicodeDecodeError as exc:
        raise BundleError(f"{file}: cannot read (byte {exc.start} is not UTF-8)") from None
    except (ValueError, RecursionError) as exc:
        msg = f"{exc.msg} at line {exc.lineno}, column {exc.colno}" if isinstance(exc, json.JSONDecodeError) else str(exc)
        raise BundleError(f"{file}: invalid JSON: {msg}") from None
    fmt = raw.get("format") if isinstance(raw, dict) else None
    if isinstance(fmt, str) and fmt in RETIRED_FORMATS:
        raise BundleError(f"{file}: format {fmt!r} is no longer read: {RETIRED_FORMATS[fmt]}; "
                          "re-run 'cpsdesign synth PLANT.yaml' to write a bundle in format "
                          f"'{FORMAT}'")
    if fmt != FORMAT:
        found = (repr(fmt)[:80] if isinstance(raw, dict) else f"a JSON {type(raw).__name__}")
        raise BundleError(f"{file}: format: expected '{FORMAT}'; found {found}")
    try:
        doc = BundleDoc.model_validate(raw)
    except ValidationError as exc:
        lines = "; ".join(str(p) for p in problems_from_validation(exc))
        raise BundleError(f"{file}: {lines}") from None
    try:
        return from_document(doc)
    except BundleError as exc:
        raise BundleError(f"{file}: {exc}") from None
    except CpsDesignError as exc:
        raise BundleError(f"{file}: inconsistent contents: {exc}") from None
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        raise BundleError(f"{file}: inconsistent contents ({type(exc).__name__}: {exc})") from None


def read(path: str | Path) -> Design:
    """Read and validate a bundle directory (or its ``bundle.json``) into a :class:`Design`.

    Raises
    ------
    BundleError
        Missing or unreadable file (a symbolic link, a FIFO or device, more than
        :data:`MAX_BUNDLE_BYTES`), invalid JSON, an unknown or retired ``format``, a document
        that does not follow the schema (each problem with its path), or contents that are
        inconsistent (shapes, limits, modes other than the embedded plant file's).

    Examples
    --------
    >>> import cpsdesign as cd
    >>> d = cd.read_bundle("designs/golden/robotino")
    >>> d.plant.n_x, d.plant.dt, sorted(d.modes)
    (3, 0.1, ['nominal', 'reconfigured'])
    """
    path = Path(path)
    file = _bundle_file(path)
    return _parse(_read_bytes(file, path), file)


def read_checked(path: str | Path) -> tuple[Design, list[str], str]:
    """Read a bundle directory with its integrity: the design, :func:`manifest_mismatches` and the
    sha256 of ``bundle.json``, all from one read of the file.

    Raises
    ------
    BundleError
        As :func:`read`, and when ``path`` is not a directory (a ``bundle.json`` alone carries no
        manifest to check it against).
    """
    path = Path(path)
    if not path.exists():
        raise BundleError(f"{path}: no such file or directory (expected a bundle directory holding {BUNDLE_FILE} "
                          f"and {MANIFEST_FILE})")
    if not path.is_dir():
        hint = f"; pass its directory {path.parent}" if path.name == BUNDLE_FILE else ""
        raise BundleError(f"{path}: expected a bundle directory (holding {BUNDLE_FILE} and {MANIFEST_FILE}); "
                          f"found a file{hint}")
    file = path / BUNDLE_FILE
    data = _read_bytes(file, path)
    design = _parse(data, file)
    return design, _mismatches(path, {BUNDLE_FILE: data}), hashlib.sha256(data).hexdigest()


def manifest_mismatches(path: str | Path) -> list[str]:
    """What fails the integrity check of the bundle directory ``path`` against its ``manifest.json``.

    The manifest must be ``{"files": {name: sha256}}`` listing exactly the bundle's files
    (``bundle.json``); each entry of the result names a file whose digest differs or is missing,
    a name the manifest lists that is not a file of the bundle (it is not opened), or the manifest
    itself when it is unreadable or not of that form. Empty when the bundle is intact.
    """
    path = Path(path)
    files: dict[str, bytes | None] = {}
    for name in BUNDLE_FILES:
        try:
            files[name] = _read_bytes(path / name, path)
        except BundleError:
            files[name] = None
    return _mismatches(path, files)


def _mismatches(path: Path, files: dict[str, bytes | None]) -> list[str]:
    """:func:`manifest_mismatches` with the bundle files' bytes already read (``None``: unreadable)."""
    try:
        manifest = json.loads(_read_text(path / MANIFEST_FILE, path))
    except (BundleError, ValueError, RecursionError):
        return [f"{MANIFEST_FILE} (unreadable)"]
    listed = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(listed, dict) or set(manifest) != {"files"}:
        return [f"{MANIFEST_FILE} (expected {{\"files\": {{name: sha256}}}})"]
    bad = [f"{str(name)[:60]!r} (not a file of the bundle)" for name in listed if name not in BUNDLE_FILES]
    for name in BUNDLE_FILES:
        digest, data = listed.get(name), files.get(name)
        if digest is None:
            bad.append(f"{name} (not in {MANIFEST_FILE})")
        elif data is None:
            bad.append(f"{name} (unreadable)")
        elif not isinstance(digest, str) or hashlib.sha256(data).hexdigest() != digest:
            bad.append(name)
    return bad
