"""Claims that every synthesized parameter of a design is near-optimal, against an independent design.

The synthesis (:mod:`cpsdesign.synthesis.lmi`, bounded-real-lemma LMIs) of ``Q_r1`` (problem (56),
``eq16-21b``), of ``Q_uMC`` without a target (problem (55), ``eq16-21a``, through its Youla
parameter) and of the traditional configuration's ``Q`` solves model-matching problems.
:func:`cpsdesign.verification.optimality.independent_model_matching` designs each again by a route that shares
nothing with those LMIs and re-evaluates it exactly, which gives an achievable level
``gamma_indep`` (an upper bound of the optimum) and a rigorous lower bound. Neither depends on optional
packages (slycot's Riccati design is only a recorded cross-check); each claim names the references it ran. A stored level more
than :data:`OPTIMALITY_RTOL` above ``gamma_indep`` fails: the parameter is not what the
synthesis should have produced, even if every other stored quantity is consistent with it.
"""

from __future__ import annotations

import dataclasses
from typing import Iterator

from ..errors import CpsDesignError
from ..synthesis.pipeline import Design
from .claims import Claim, claim_failed, claim_le
from .optimality import independent_model_matching, problem_55, problem_56, problem_traditional

#: A synthesized level may exceed the independent design's achievable level by at most this (relative).
OPTIMALITY_RTOL = 1e-3


def _claim(id_: str, what: str, stored: float, problem) -> Claim:
    try:
        ind = independent_model_matching(problem.T1, problem.T2, side=problem.side)
    except CpsDesignError as exc:
        return claim_failed(id_, "optimality", f"{what}: the independent design failed: {exc}")
    excess = (stored - ind.gamma) / ind.gamma
    c = claim_le(id_, "optimality",
                 f"{what}: stored level {stored:.9g} vs an independent design's exact level {ind.gamma:.9g} "
                 f"({ind.route}); the optimum lies in [{ind.lower_bound:.9g}, {ind.gamma:.9g}] (value: relative "
                 f"excess of the stored level); references run: {'; '.join(ind.references)}", excess, OPTIMALITY_RTOL)
    details = {"gamma_grid": ind.gamma_grid, "lower_bound": ind.lower_bound, "parrott_bound": ind.parrott_bound,
               "pick_bound": ind.pick_bound}
    if ind.gamma_riccati is not None:
        details["gamma_riccati_crosscheck"] = ind.gamma_riccati
    return dataclasses.replace(c, details={**c.details, **details})


def _items(d: Design) -> Iterator[Claim]:
    for name, m in d.modes.items():
        if m.origin["Q_r1"] == "synthesized":
            yield _claim(f"optimality.{name}.Q_r1", f"Q_r1 of mode '{name}' (problem (56), eq16-21b)", m.gamma_r_y,
                         problem_56(d.factors, m.Q_r2, m.Q_uMC))
        spec = d.plant_file.design.modes.get(name)
        target = getattr(getattr(spec, "Q_uMC", None), "target_gamma", None) if spec is not None else None
        if m.origin["Q_uMC"] == "synthesized" and target is None:
            yield _claim(f"optimality.{name}.Q_uMC", f"Q_uMC of mode '{name}' (problem (55), eq16-21a)",
                         m.gamma_theta_a, problem_55(m.Q_r2))
    yield _claim("optimality.traditional.Q", "the traditional configuration's Q (min_Q ||[-Y_hat; X_hat] + [M; N] Q||)",
                 d.traditional.gamma, problem_traditional(d.factors))


def optimality_claims(d: Design) -> list[Claim]:
    """One claim per synthesized parameter of ``d`` (module docstring)."""
    return list(_items(d))
