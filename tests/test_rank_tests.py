"""The rank tests of synthesis and verification decided by the gap rule (issue 21 item 2), and synth's
conditioning warnings for the inverses it takes.

Each decision: a rounding-level perturbation (a 1e-13 similarity transform or relative perturbation) leaves
it unchanged, and a constructed problem without a gap is refused with the YAML path of the choice.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cpsdesign.errors import DesignError, DesignWarning
from cpsdesign.lti.reduction import decide_rank, full_rank
from cpsdesign.lti.systems import ss, static_gain
from cpsdesign.lti.tolerances import INVERSE_COND_WARN
from cpsdesign.synthesis.lmi import model_matching
from cpsdesign.synthesis.lmi.normalized import normalize
from cpsdesign.synthesis.pipeline import warn_inverse
from cpsdesign.synthesis.resilient import _complete_rank, _worst_rank, parrott_lower_bound

DT = 0.1


def _with_sv(sv, seed=0):
    """A matrix with singular values ``sv`` (random orthogonal factors)."""
    rng = np.random.default_rng(seed)
    n = len(sv)
    U = np.linalg.qr(rng.standard_normal((n, n)))[0]
    V = np.linalg.qr(rng.standard_normal((n, n)))[0]
    return U @ np.diag(sv) @ V.T


def _similar(sys, eps=1e-13, seed=1):
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    T = np.eye(A.shape[0]) + eps * np.random.default_rng(seed).standard_normal(A.shape)
    Ti = np.linalg.inv(T)
    return ss(Ti @ A @ T, Ti @ B, C @ T, D, sys.dt)


def test_decide_rank_refuses_a_value_below_the_threshold_without_a_gap():
    # [1, 1e-8, 5e-11] at rtol 1e-10: 5e-11 is below the threshold, but 1e-8 / 5e-11 = 200 < RANK_GAP_MIN
    with pytest.raises(DesignError, match=r"design\.modes\.m\.Q_r2: rank undecided.*try this"):
        decide_rank([1.0, 1e-8, 5e-11], 1e-10, what="design.modes.m.Q_r2", fix="try this")
    d = decide_rank([1.0, 0.5, 1e-14], 1e-10, what="x", fix="y")     # gap 5e13: decided, rank 2
    assert d.rank == 2 and d.margin > 2


def test_full_rank_at_rounding_level():
    assert full_rank(_with_sv([1.0, 0.3, 1e-9]))
    assert not full_rank(_with_sv([1.0, 0.3, 1e-15]))                # at the noise level: not full
    M = _with_sv([1.0, 0.3, 0.1])
    assert full_rank(M * (1 + 1e-13 * np.random.default_rng(2).uniform(-1, 1, M.shape)))


def _rank1_input_problem(seed=0):
    """T1 (2 states, 3x3) and T2 whose [B2; D12] has rank 1 of 3 exactly (B2 = b v^T, D12 = d v^T)."""
    rng = np.random.default_rng(seed)
    A = np.diag([0.5, -0.3])
    v = np.array([[1.0, 2.0, -1.0]]) / np.sqrt(6.0)
    T1 = ss(A, rng.standard_normal((2, 3)), rng.standard_normal((3, 2)), rng.standard_normal((3, 3)), DT)
    T2 = ss(A, rng.standard_normal((2, 1)) @ v, np.asarray(T1.C), rng.standard_normal((3, 1)) @ v, DT)
    return T1, T2


def test_decision_input_rank_is_unchanged_by_a_similarity_transform():
    T1, T2 = _rank1_input_problem()
    base = normalize(T1, T2, None, 1.0)
    # Expected rank 1: [B2; D12] = [b; d] v^T by construction; its two other values are rounding (~1e-16).
    assert base.rank == 1 and base.rank_decision.margin > 2
    for seed in range(3):
        T1p, T2p = _similar(T1, seed=seed), _similar(T2, seed=seed + 10)
        assert normalize(T1p, T2p, None, 1.0).rank == 1


def test_decision_input_without_a_gap_names_the_yaml_choice():
    # Static problem: [B2; D12] = D12 with singular values 1, 1e-8, 5e-11 (no gap of 1e3 above 5e-11).
    T1 = static_gain(np.eye(3), DT)
    T2 = static_gain(_with_sv([1.0, 1e-8, 5e-11]), DT)
    with pytest.raises(DesignError, match=r"design\.modes\.m\.Q_r2.*rank undecided"):
        model_matching(T1, T2, source="design.modes.m.Q_r2")


def test_static_route_uses_the_decided_pseudo_inverse():
    # D2 of exact rank 2 (third value 1e-17 relative: dropped by the gap); Parrott: the optimum is
    # sigma_max((I - D2 D2^+) D1), attained by Q = -D2^+ D1 (closed form, computed here by the SVD of D2).
    D2 = _with_sv([2.0, 1.0, 2e-17], seed=3)
    D1 = np.random.default_rng(4).standard_normal((3, 3))
    U = np.linalg.svd(D2)[0][:, :2]
    expected = np.linalg.norm(D1 - U @ (U.T @ D1), 2)
    res = model_matching(static_gain(D1, DT), static_gain(D2, DT))
    assert res.gamma == pytest.approx(expected, rel=1e-9)
    assert any("rank 2 of 3" in n for n in res.certificate.notes)


def test_q_r1_rank_completion_decision():
    # H: 1x3 static, Q_r1 static of rank 1 (the cart pendulum's case: values [peak, x, 0, 0]): completed.
    H = static_gain(np.array([[1.0, 0.5, -0.2]]), DT)
    Q = static_gain(np.outer([1.0, 2.0, 0.5], [0.3, -1.0, 1.0]), DT)
    d = _worst_rank(Q)
    assert d.rank == 2 and d.margin > 2
    for seed in range(3):       # a relative perturbation of 1e-13 leaves the cut (rank 2 of 4) in place
        Qp = static_gain(np.asarray(Q.D) * (1 + 1e-13 * np.random.default_rng(seed).uniform(-1, 1, (3, 3))), DT)
        assert _worst_rank(Qp).rank == 2
    completed = _complete_rank(Q, H, "design.modes.m")
    assert np.linalg.matrix_rank(np.asarray(completed.D)) == 3


def test_q_r1_rank_without_a_gap_names_the_mode():
    # Q_r1 with singular values 1, 1e-4, 5e-7: 5e-7 <= RANK_RTOL 1e-6 but 1e-4 / 5e-7 = 200 < 1e3.
    H = static_gain(np.array([[1.0, 0.5, -0.2]]), DT)
    Q = static_gain(_with_sv([1.0, 1e-4, 5e-7], seed=5), DT)
    with pytest.raises(DesignError, match=r"design\.modes\.m\.Q_r2 or design\.modes\.m\.Q_uMC"):
        _complete_rank(Q, H, "design.modes.m")


def test_parrott_bound_of_a_rank_deficient_t2_is_unchanged_by_rounding():
    # Static T2 = u w^T (rank 1): the bound is ||(I - u u^T) T1|| (|u| = 1), closed form.
    u = np.array([1.0, 2.0, 2.0]) / 3.0
    T1 = np.random.default_rng(6).standard_normal((3, 2))
    T2 = np.outer(u, [1.0, -1.0])
    expected = np.linalg.norm(T1 - np.outer(u, u @ T1), 2)
    for eps in (0.0, 1e-13):
        T2p = T2 * (1 + eps * np.random.default_rng(7).uniform(-1, 1, T2.shape))
        got = parrott_lower_bound(static_gain(T1, DT), static_gain(T2p, DT), n_points=5)
        assert got == pytest.approx(expected, rel=1e-9)


def test_an_ill_conditioned_inverse_warns_with_the_yaml_path():
    with pytest.warns(DesignWarning, match=r"design\.modes\.m\.Q_r1: .*condition number 1e\+09"):
        warn_inverse("design.modes.m.Q_r1", "Sigma_r,1", np.diag([1.0, 1e-9]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DesignWarning)
        assert warn_inverse("x", "y", np.diag([1.0, 1.0 / INVERSE_COND_WARN])) == pytest.approx(INVERSE_COND_WARN)
