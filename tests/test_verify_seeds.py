"""A correct design passes verify under many seeds (the family-wise error is controlled).

Holm's procedure at family level 1e-3 makes the chance that a correct design fails at most 1e-3
per seed, so 50 consecutive seeds all pass with probability at least 1 - 50e-3 = 0.95 (union bound).
benchmarks/bench_false_failures.py estimates the rate at several levels.
"""

from __future__ import annotations

import pytest
from conftest import ROOT

from cpsdesign.plantfile.read import load_plant
from cpsdesign.synthesis.pipeline import design
from cpsdesign.verification.claims import family_adjusted
from cpsdesign.verification.montecarlo import monte_carlo_claims
from cpsdesign.verification.pipeline import FAMILY_LEVEL, verify


@pytest.mark.slow
def test_robotino_passes_50_consecutive_seeds():
    d = design(load_plant(ROOT / "designs" / "robotino.yaml"))
    assert verify(d, scenarios="none").passed  # the deterministic claims do not depend on the seed
    failures = {}
    for seed in range(50):
        bad = [c.id for c in family_adjusted(monte_carlo_claims(d, seed=seed), FAMILY_LEVEL) if not c.passed]
        if bad:
            failures[seed] = bad
    assert not failures
