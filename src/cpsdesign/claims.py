"""Claims: the unit of ``cpsdesign verify``.

A claim is one recomputed check of a bundle with an id (``gamma_r_y.nominal``), a kind
(``structural``, ``statistical``, ``scenario``, ``integrity``), a description, the measured
value, the bound and whether it passed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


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


def claim_le(id_: str, kind: str, description: str, value: float, bound: float) -> Claim:
    """A claim that passes when ``value <= bound``."""
    return Claim(id_, kind, description, float(value), float(bound), bool(value <= bound))


def claim_gt(id_: str, kind: str, description: str, value: float, bound: float) -> Claim:
    """A claim that passes when ``value > bound``."""
    return Claim(id_, kind, description, float(value), float(bound), bool(value > bound))
