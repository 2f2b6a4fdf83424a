"""Independent re-checking of a design bundle (``cpsdesign verify``).

Nothing stored in the bundle is trusted: every claim is recomputed from the stored plant,
gains and systems. Each check yields a :class:`Claim` with an id, a kind, a description,
the measured value, the bound and whether it passed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from .bundle import manifest_mismatches, read_bundle
from .design import BEZOUT_TOL, DARE_TOL, chi2_threshold
from .factorization import bezout_residual, coprime_factors
from .kalman import dare_filter_residual
from .lti import SCHUR_MARGIN, spectral_radius

#: Relative tolerance of recomputed thresholds and gain consistency.
RECOMPUTE_RTOL = 1e-9


@dataclass(frozen=True)
class Claim:
    """One verified claim."""

    id: str
    kind: str
    description: str
    value: float
    bound: float
    passed: bool

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "kind": self.kind, "description": self.description,
                "value": self.value, "bound": self.bound, "passed": self.passed}


@dataclass(frozen=True)
class Report:
    """All claims of one bundle."""

    bundle: str
    claims: tuple[Claim, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.claims)

    def as_dict(self) -> dict[str, Any]:
        return {"bundle": self.bundle, "passed": self.passed,
                "claims": [c.as_dict() for c in self.claims]}

    def as_junit(self) -> str:
        """JUnit XML (one test case per claim) for CI dashboards."""
        from xml.etree import ElementTree as ET

        failed = sum(not c.passed for c in self.claims)
        suite = ET.Element("testsuite", name=f"cpsdesign verify {self.bundle}",
                           tests=str(len(self.claims)), failures=str(failed), errors="0")
        for c in self.claims:
            case = ET.SubElement(suite, "testcase", classname=f"cpsdesign.{c.kind}", name=c.id)
            if not c.passed:
                failure = ET.SubElement(case, "failure", message=f"value {c.value:.6g} vs bound {c.bound:.6g}")
                failure.text = c.description
        return ET.tostring(ET.ElementTree(suite).getroot(), encoding="unicode", xml_declaration=True)


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _le(id_: str, kind: str, description: str, value: float, bound: float) -> Claim:
    return Claim(id_, kind, description, float(value), float(bound), bool(value <= bound))


def _ge(id_: str, kind: str, description: str, value: float, bound: float) -> Claim:
    return Claim(id_, kind, description, float(value), float(bound), bool(value > bound))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(1.0, np.linalg.norm(b)))


def _structural(doc: dict[str, Any]) -> Iterator[Claim]:
    p, g = doc["plant"], doc["gains"]
    A, B, C, D = (_arr(p[k]) for k in "ABCD")
    F, L, S, P = (_arr(g[k]) for k in ("F", "L", "Sigma_ry", "P"))
    Sw, Sv = _arr(p["Sigma_w"]), _arr(p["Sigma_nu"])
    stab = 1.0 - SCHUR_MARGIN
    yield _le("stability.A_plus_BF", "structural", "spectral radius of A + B F",
              spectral_radius(A + B @ F), stab)
    yield _le("stability.A_minus_LC", "structural", "spectral radius of A - L C",
              spectral_radius(A - L @ C), stab)
    for name, mode in doc["modes"].items():
        for q in ("Q_r1", "Q_r2", "Q_uMC"):
            yield _le(f"stability.{name}.{q}", "structural", f"spectral radius of {q} ({name})",
                      spectral_radius(_arr(mode[q]["A"]) if mode[q]["A"] else np.zeros((0, 0))), stab)
    yield _le("kalman.dare_residual", "structural",
              "relative residual of the filtering DARE at the stored P (eq-observer-ka)",
              dare_filter_residual(A, C, Sw, Sv, P), DARE_TOL)
    S_re = C @ P @ C.T + Sv
    L_re = A @ P @ C.T @ np.linalg.inv(S_re)
    yield _le("kalman.Sigma_ry", "structural", "stored Sigma_ry vs C P C^T + Sigma_nu (relative)",
              _rel(S, S_re), RECOMPUTE_RTOL)
    yield _le("kalman.L", "structural", "stored L vs A P C^T Sigma_ry^-1 (relative)",
              _rel(L, L_re), RECOMPUTE_RTOL)
    yield _ge("kalman.Sigma_ry_definite", "structural",
              "smallest eigenvalue of Sigma_ry (must be > 0: it is inverted)",
              np.linalg.eigvalsh(0.5 * (S + S.T)).min(), 0.0)
    factors = coprime_factors(A, B, C, D, F, L, float(p["dt"]))
    yield _le("bezout", "structural",
              "max |[X Y; -N_hat M_hat][M -Y_hat; N X_hat] - I| on 200 frequencies (eq-3a)",
              bezout_residual(factors), BEZOUT_TOL)
    fd = doc["detectors"]["fault"]
    ref = chi2_threshold(int(fd["dof"]), float(fd["far"]))
    yield _le("threshold.fault", "structural",
              f"fault threshold vs chi2 quantile (1 - {fd['far']}, {fd['dof']}) (relative error)",
              abs(float(fd["threshold"]) - ref) / ref, RECOMPUTE_RTOL)
    yield _le("dof.fault", "structural", "fault-detector dof vs n_y (absolute difference)",
              abs(int(fd["dof"]) - C.shape[0]), 0)


def verify_bundle(path: str | Path, progress: Callable[[str], None] | None = None) -> Report:
    """Re-check every claim of a bundle.

    Raises
    ------
    BundleError
        If the bundle cannot be read or does not follow the bundle format.
    """
    say = progress or (lambda _m: None)
    doc = read_bundle(path)
    claims: list[Claim] = []
    path = Path(path)
    if path.is_dir():
        bad = manifest_mismatches(path)
        claims.append(Claim("integrity.manifest", "integrity",
                            "files whose sha256 differs from manifest.json: " + (", ".join(bad) or "none"),
                            float(len(bad)), 0.0, not bad))
    say("structural claims")
    try:
        claims.extend(_structural(doc))
    except (ValueError, np.linalg.LinAlgError, KeyError, TypeError) as exc:
        from .errors import BundleError

        raise BundleError(f"{path}: inconsistent bundle contents ({exc})") from exc
    return Report(str(path), tuple(claims))
