"""Claims: the unit of ``cpsdesign verify``.

A claim is one check of a design with an id (``gamma_r_y.nominal``), a kind
(``integrity``, ``specification``, ``structural``, ``optimality``, ``statistical``,
``scenario``), a description, the measured value and how it is compared:

* ``"<="`` / ``">="``: ``value <= bound`` / ``value >= bound``;
* ``"in"``: ``lower <= value <= upper``;
* ``"~"``: a statistical claim; ``value`` (an observed rate or count) is consistent with the
  prediction ``bound`` when its p-value exceeds the claim's test ``level``. The levels of all
  statistical claims of one verification are set together by Holm's step-down procedure
  (:func:`family_adjusted`), so that a correct design fails verify with probability at most
  the family level. ``lower``/``upper`` show the acceptance region of ``value`` at ``level``.

Rates carry ``k`` (events) and ``n`` (trials). ``details`` holds numbers a claim measures or
predicts beside its comparison, by name (a delay claim's ``measured_median_delay_s`` and
``predicted_median_delay_s``; the comparison itself is on ``value``); they do not take part in
comparisons either. ``seconds`` is the wall time spent computing the
claim (set by :func:`cpsdesign.verification.pipeline.verify`; claims computed together, such as the Monte Carlo
claims of one suite, share their step's time equally); it does not take part in comparisons.
"""

from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Iterable, Mapping, Sequence

RELATIONS = ("<=", ">=", "in", "~")


@dataclass(frozen=True)
class Claim:
    """One verified claim (see the module docstring for the fields' meaning)."""

    id: str
    kind: str
    description: str
    value: float
    relation: str
    bound: float
    passed: bool
    lower: float | None = None
    upper: float | None = None
    unit: str = ""
    k: int | None = None
    n: int | None = None
    p_value: float | None = None
    level: float | None = None
    seconds: float | None = field(default=None, compare=False)
    details: Mapping[str, float] = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if self.relation not in RELATIONS:
            raise ValueError(f"claim {self.id}: relation must be one of {RELATIONS}; got {self.relation!r}")

    @property
    def statistical(self) -> bool:
        return self.relation == "~"

    def as_dict(self) -> dict[str, Any]:
        def num(x):
            return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x

        return {"id": self.id, "kind": self.kind, "description": self.description,
                "value": num(self.value), "relation": self.relation, "bound": num(self.bound),
                "lower": num(self.lower), "upper": num(self.upper), "unit": self.unit,
                "k": self.k, "n": self.n, "p_value": num(self.p_value), "level": num(self.level),
                "passed": self.passed, "seconds": num(self.seconds),
                "details": {key: num(float(v)) for key, v in self.details.items()}}

    def comparison(self) -> str:
        """``value relation bound`` as text (``0.0102 ~ 0.01``, ``1.19 <= 1.19``)."""
        if self.relation == "in":
            return f"{_g(self.lower)} <= {_g(self.value)} <= {_g(self.upper)}"
        return f"{_g(self.value)} {self.relation} {_g(self.bound)}"


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.6g}"


def claim_le(id_: str, kind: str, description: str, value: float, bound: float, *,
             unit: str = "") -> Claim:
    """A claim that passes when ``value <= bound`` (NaN never passes)."""
    return Claim(id_, kind, description, float(value), "<=", float(bound), bool(value <= bound), unit=unit)


def claim_ge(id_: str, kind: str, description: str, value: float, bound: float, *,
             unit: str = "") -> Claim:
    """A claim that passes when ``value >= bound`` (NaN never passes)."""
    return Claim(id_, kind, description, float(value), ">=", float(bound), bool(value >= bound), unit=unit)


def claim_in(id_: str, kind: str, description: str, value: float, lower: float, upper: float, *,
             unit: str = "") -> Claim:
    """A claim that passes when ``lower <= value <= upper``."""
    return Claim(id_, kind, description, float(value), "in", math.nan, bool(lower <= value <= upper),
                 lower=float(lower), upper=float(upper), unit=unit)


def claim_failed(id_: str, kind: str, description: str) -> Claim:
    """A claim that could not be evaluated (it fails)."""
    return Claim(id_, kind, description, math.nan, "<=", math.nan, False)


def statistical_claim(id_: str, kind: str, description: str, value: float, prediction: float,
                      p_value: float, *, k: int | None = None, n: int | None = None,
                      unit: str = "", details: Mapping[str, float] | None = None) -> Claim:
    """A statistical claim before family-wise adjustment (``passed`` is set by :func:`family_adjusted`)."""
    return Claim(id_, kind, description, float(value), "~", float(prediction), False, unit=unit,
                 k=k, n=n, p_value=float(p_value), details=dict(details or {}))


def timed(make: Callable[[], Iterable[Claim]]) -> list[Claim]:
    """The claims of one verification step, each with the wall time it took (``Claim.seconds``).

    A generator's claims are timed one by one (the time from the previous claim to this one);
    the claims of a step that returns them all at once share the step's time equally. Claims
    that already carry a time keep it.
    """
    start = last = time.perf_counter()
    produced = make()
    each: Iterable[Claim] = produced  # isgenerator() would narrow produced to a generator of objects
    if inspect.isgenerator(produced):
        out = []
        for c in each:
            now = time.perf_counter()
            out.append(c if c.seconds is not None else replace(c, seconds=now - last))
            last = now
        return out
    claims = list(produced)
    share = (time.perf_counter() - start) / max(len(claims), 1)
    return [c if c.seconds is not None else replace(c, seconds=share) for c in claims]


def family_adjusted(claims: Sequence[Claim], family_level: float, acceptance=None) -> tuple[Claim, ...]:
    """Set the test level and the verdict of every statistical claim by Holm's procedure.

    With ``m`` statistical claims and p-values sorted ``p_(1) <= ... <= p_(m)``, Holm (1979)
    rejects ``p_(1), ..., p_(j)`` where ``j`` is the last index with ``p_(i) <= a / (m - i + 1)``
    for all ``i <= j``; the family-wise error rate is at most ``a = family_level`` whatever the
    dependence between the claims. A rejected claim fails. Each claim's ``level`` is the
    threshold its p-value was compared with (``a / (m - i + 1)``; claims after the first
    acceptance keep the level at which the procedure stopped). ``acceptance(claim, level)`` may
    return ``(lower, upper)`` to show the acceptance region of the claim's value.
    """
    stat = sorted((c.p_value if c.p_value is not None and math.isfinite(c.p_value) else -1.0, i)
                  for i, c in enumerate(claims) if c.statistical)
    m = len(stat)
    verdict: dict[int, tuple[bool, float]] = {}
    stopped = False
    for rank, (p, i) in enumerate(stat):
        level = family_level / (m - rank)
        if not stopped and p <= level:
            verdict[i] = (False, level)
        else:
            stopped = True
            verdict[i] = (True, level)
    out = []
    for i, c in enumerate(claims):
        if i in verdict:
            ok, level = verdict[i]
            region = acceptance(c, level) if acceptance is not None else (None, None)
            c = replace(c, passed=ok, level=level, lower=region[0], upper=region[1])
        out.append(c)
    return tuple(out)


@dataclass(frozen=True)
class Report:
    """All claims of one verification, with what it was run with.

    Attributes
    ----------
    bundle : str
        The bundle path (or the design's name when verified in memory).
    claims : tuple of Claim
    seed, runs : int
        Root seed and Monte Carlo runs per scenario arm.
    family_level : float
        Bound on the probability that a correct design fails a statistical claim.
    version : str
        The cpsdesign version that verified.
    bundle_sha256 : str
        sha256 of the verified ``bundle.json`` (empty when verified in memory).
    environment : tuple of str
        What differs between the environment the design was synthesized in and the verifying one
        (:func:`cpsdesign.bundle.environment.environment_differences`): information, not a claim.
    """

    bundle: str
    claims: tuple[Claim, ...]
    seed: int = 0
    runs: int = 0
    family_level: float = 0.0
    version: str = ""
    bundle_sha256: str = ""
    environment: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.claims)

    @property
    def failed(self) -> tuple[Claim, ...]:
        return tuple(c for c in self.claims if not c.passed)

    def as_dict(self) -> dict[str, Any]:
        return {"version": self.version, "bundle": self.bundle, "bundle_sha256": self.bundle_sha256,
                "seed": self.seed, "runs": self.runs, "family_level": self.family_level,
                "passed": self.passed, "environment": list(self.environment),
                "claims": [c.as_dict() for c in self.claims]}

    def as_junit(self) -> str:
        """JUnit XML for CI dashboards: one test case per claim, with its time, its numbers as
        properties and, for a failed claim, the comparison that failed."""
        from xml.etree import ElementTree as ET

        total = sum(c.seconds or 0.0 for c in self.claims)
        suite = ET.Element("testsuite", name=f"cpsdesign verify {self.bundle}",
                           tests=str(len(self.claims)), failures=str(len(self.failed)), errors="0",
                           skipped="0", time=f"{total:.6f}")
        props = ET.SubElement(suite, "properties")
        for key, val in (("version", self.version), ("bundle_sha256", self.bundle_sha256),
                         ("seed", self.seed), ("runs", self.runs), ("family_level", self.family_level)):
            ET.SubElement(props, "property", name=key, value=str(val))
        for c in self.claims:
            _junit_case(suite, c)
        return ET.tostring(suite, encoding="unicode", xml_declaration=True)


def _junit_case(suite, c: Claim) -> None:
    """Append the ``testcase`` of claim ``c`` to the JUnit ``suite`` element."""
    from xml.etree import ElementTree as ET

    case = ET.SubElement(suite, "testcase", classname=f"cpsdesign.{c.kind}", name=c.id,
                         time=f"{c.seconds or 0.0:.6f}")
    cprops = ET.SubElement(case, "properties")
    doc = c.as_dict()
    flat = {**{k: v for k, v in doc.items() if k != "details"},
            **{f"details.{k}": v for k, v in doc["details"].items()}}
    for key, val in flat.items():
        if key not in ("id", "kind", "description", "seconds") and val is not None:
            ET.SubElement(cprops, "property", name=key, value=str(val))
    if not c.passed:
        unit = f" {c.unit}" if c.unit else ""
        failure = ET.SubElement(case, "failure", type=c.kind,
                                message=f"{c.id}: {c.comparison()}{unit} does not hold; {c.description}")
        details = [f"{key} = {val}" for key, val in flat.items()
                   if key not in ("id", "kind", "description", "passed") and val not in (None, "")]
        failure.text = f"{c.description}\nclaim: {c.comparison()}{unit}\n" + "\n".join(details)
