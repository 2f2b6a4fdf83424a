"""The paper's problems (55) and (56) and the traditional configuration (cpsdesign.synthesis.resilient).

Expected numbers: the paper (section "An experimental study"), closed forms, and slycot SB10DD
with gamma bisection whose controllers are validated (closed-loop stability and recomputed
norm); the frequency-wise Parrott bound as a provable lower bound.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from cpsdesign.errors import DesignError, InfeasibleError
from cpsdesign.lti.factorization import coprime_factors
from cpsdesign.lti.norms import hinf_norm
from cpsdesign.lti.systems import block_diag, freqresp, is_schur, ss, ss_data, static_gain
from cpsdesign.synthesis.kalman import kalman_predictor, lq_gain
from cpsdesign.synthesis.lmi import joint_realization, riccati_hinf_bisection
from cpsdesign.synthesis.resilient import (
    Q_uMC_loop, gamma_r_y, gamma_theta_a, parrott_lower_bound, synthesize_Q_r1, synthesize_Q_uMC, traditional_Q,
)

Z = np.exp(1j * np.linspace(0.0, np.pi, 300))


def _riccati_mm(T1, T2):
    """Validated SB10DD optimum of min ||T1 + T2 Q|| (generalized plant with y = w)."""
    A, B, C, D = ss_data(joint_realization(T1, T2))
    p, m = ss_data(T1)[3].shape
    q = ss_data(T2)[3].shape[1]
    n = A.shape[0]
    P = ss(A, B, np.vstack([C, np.zeros((m, n))]),
           np.block([[D], [np.eye(m), np.zeros((m, q))]]), T1.dt)
    return riccati_hinf_bisection(P, q, m)


# ---------------------------------------------------------------- case study (robotino)

def test_robotino_gamma_theta_a(robotino):
    # Paper: 0.4000 and 1.1099e-3; exactly 1/(1 + 1.5) and 1/(1 + 900) because
    # Q_uMC Q_r2 = -1.5 I resp. -900 I (closed form from the published Q's).
    nom, rec = robotino.modes["nominal"], robotino.modes["reconfigured"]
    assert gamma_theta_a(nom["Q_r2"], nom["Q_uMC"]).gamma == pytest.approx(0.4, rel=1e-12)
    g = gamma_theta_a(rec["Q_r2"], rec["Q_uMC"]).gamma
    assert g == pytest.approx(1.0 / 901.0, rel=1e-12)
    assert round(g, 7) == 1.1099e-3


def test_robotino_nominal_gamma_r_y(robotino):
    # Paper: gamma_ry = 6.2406 (4 digits) with the published nominal Q_r1 = 1/(z - 0.1) I.
    nom = robotino.modes["nominal"]
    g = gamma_r_y(robotino.factors, nom["Q_r1"], nom["Q_r2"], nom["Q_uMC"]).gamma
    assert round(g, 4) == 6.2406


def test_robotino_reconfigured_synthesis(robotino):
    # Issue 3: gamma_ry <= 1.18814; the optimum 1.188022 is checked here against the
    # validated SB10DD bisection on the same T1, T2.
    f, rec = robotino.factors, robotino.modes["reconfigured"]
    d = synthesize_Q_r1(f, rec["Q_r2"], rec["Q_uMC"])
    assert is_schur(d.Q_r1.A)
    assert d.gamma_r_y <= 1.18814
    # the stored claim is what an independent re-evaluation gives
    again = gamma_r_y(f, d.Q_r1, rec["Q_r2"], rec["Q_uMC"]).gamma
    assert again == pytest.approx(d.gamma_r_y, rel=1e-12)
    T2 = f.MN * Q_uMC_loop(rec["Q_r2"], rec["Q_uMC"])
    ref = _riccati_mm(f.T1, T2)
    assert ref.gamma is not None
    assert d.gamma_r_y == pytest.approx(ref.gamma, rel=1e-5)
    assert d.gamma_r_y >= parrott_lower_bound(f.T1, T2, 2000) * (1 - 1e-9)
    cert = d.certificate
    assert cert.solver == "CLARABEL" and cert.status == "optimal"
    assert cert.gamma_verified <= cert.gamma_backoff * (1 + 1e-6)
    json.dumps(cert.to_dict(), allow_nan=False)          # what the bundle writer requires


def test_robotino_traditional_Q(robotino):
    # min_Q ||T1 + [M; N] Q||: the reconfigured T2 = [M; N] Q_uMC / 901 differs from [M; N]
    # by a unit of RH_inf, so both problems have the same optimum (independent: SB10DD).
    f = robotino.factors
    d = traditional_Q(f)
    ref = _riccati_mm(f.T1, f.MN)
    assert d.gamma == pytest.approx(ref.gamma, rel=1e-5)
    assert d.gamma < d.gamma_zero
    assert is_schur(d.Q.A)


def test_robotino_Q_uMC_target(robotino):
    # Q_r2 (nominal) is a unit of RH_inf; target 0.4 is met exactly, and the design is the
    # paper's: Q_uMC Q_r2 = -1.5 I (closed form (1 - 1/0.4) I).
    Q_r2 = robotino.modes["nominal"]["Q_r2"]
    d = synthesize_Q_uMC(Q_r2, 0.4)
    assert d.gamma_theta_a == pytest.approx(0.4, rel=1e-12)
    assert is_schur(d.Q_uMC.A)
    prod = freqresp(d.Q_uMC * Q_r2, Z)
    assert np.abs(prod + 1.5 * np.eye(3)).max() < 1e-10
    with pytest.raises(DesignError, match="target_gamma"):
        synthesize_Q_uMC(Q_r2)


def test_Q_uMC_target_with_left_inverse():
    # Non-square Q_r2 (n_y = 3 > n_u = 1) with a stable left inverse (the cart-pendulum plant's
    # static encoder): Q_uMC = (1 - 1/gamma) Q_r2^{-L} gives (I - Q_uMC Q_r2)^{-1} = gamma exactly.
    dt = 0.02
    Q_r2 = ss(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((3, 1)), [[-1.0], [0.0], [0.0]], dt)
    d = synthesize_Q_uMC(Q_r2, 0.2)
    assert d.method == "inverse"
    assert d.gamma_theta_a == pytest.approx(0.2, rel=1e-12)
    assert gamma_theta_a(Q_r2, d.Q_uMC).gamma == pytest.approx(0.2, rel=1e-12)
    assert np.abs(freqresp(d.Q_uMC * Q_r2, Z) - (1 - 1 / 0.2)).max() < 1e-12


def test_Q_r1_rank_completed_when_n_u_below_n_y():
    """n_u = 1 < n_y = 3 (designs/cart_pendulum.yaml): (56) fixes Q_r1 only through H Q_r1, so
    the solver's Q_r1 is rank-deficient; the completion keeps gamma_r_y (the certificate's
    independently verified level of the raw solution) and makes Sigma_r1 of th6 definite."""
    from conftest import ROOT

    from cpsdesign.detectors import attack_detector
    from cpsdesign.plantfile.read import load_plant
    from cpsdesign.synthesis.kalman import kalman_predictor, lq_gain
    from cpsdesign.synthesis.resilient import RANK_RTOL

    pf = load_plant(ROOT / "designs" / "cart_pendulum.yaml")
    p, d = pf.plant, pf.design
    F = lq_gain(p.A, p.B, d.lqr_Q, d.lqr_R)
    kp = kalman_predictor(p.A, p.C, p.Sigma_w, p.Sigma_nu)
    f = coprime_factors(p.A, p.B, p.C, p.D, F, kp.L, p.dt)
    m = d.modes["nominal"]
    res = synthesize_Q_r1(f, m.Q_r2, m.Q_uMC)
    assert res.gamma_r_y == pytest.approx(res.certificate.gamma_verified, rel=1e-9)
    # smallest over largest singular value of Q_r1 on a unit-circle grid, by numpy's SVD of
    # python-control's frequency response (not the library's rank test)
    sv = np.linalg.svd(np.moveaxis(res.Q_r1(np.exp(1j * np.linspace(0.0, np.pi, 401))), -1, 0),
                       compute_uv=False)
    assert sv[:, -1].min() / sv[:, 0].max() > RANK_RTOL
    det = attack_detector(res.Q_r1, m.Q_r2, m.Q_uMC, kp.Sigma_ry, 0.01)
    assert np.linalg.eigvalsh(det.innovation.Sigma).min() > 0


# ---------------------------------------------------------------- problem (55), LMI route

def test_Q_uMC_by_lmi_and_infeasible_target():
    # Q_r2 strictly proper (a delay cannot be inverted): at z = infinity I + Q Q_r2 = I, so
    # gamma_theta_a >= 1 (lower bound by the maximum modulus principle, |z| >= 1 region).
    dt = 0.1
    Q_r2 = block_diag([ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt),
                       ss([[-0.3]], [[1.0]], [[2.0]], [[0.0]], dt)])
    d = synthesize_Q_uMC(Q_r2)
    assert d.method == "lmi"
    assert d.gamma_theta_a >= 1.0 - 1e-9
    assert is_schur(d.Q_uMC.A)
    assert gamma_theta_a(Q_r2, d.Q_uMC).gamma == pytest.approx(d.gamma_theta_a, rel=1e-12)
    with pytest.raises(InfeasibleError) as exc:
        synthesize_Q_uMC(Q_r2, target_gamma=0.5)
    assert exc.value.best >= 1.0 - 1e-9 and exc.value.requested == 0.5
    assert "best achievable" in str(exc.value)


def test_gamma_theta_a_unstable_inverse():
    # (1 - k/(z - 0.5))^{-1} = (z - 0.5)/(z - 1.5) for k = 1: unstable (closed form).
    G = ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 1.0)
    with pytest.raises(DesignError, match="not stable"):
        gamma_theta_a(G, static_gain([[1.0]], 1.0))


# ---------------------------------------------------------------- seeded random plants

def _first_order(rng, dt, strictly_proper):
    p = rng.uniform(-0.8, 0.8)
    b = rng.uniform(0.5, 2.0) * rng.choice([-1, 1])
    d = 0.0 if strictly_proper else rng.uniform(0.2, 1.5) * rng.choice([-1, 1])
    return ss([[p]], [[1.0]], [[b]], [[d]], dt)


def _rect_diag(rng, rows, cols, dt, strictly_proper):
    """rows x cols, first-order SISO entries on the diagonal, zeros elsewhere."""
    k = min(rows, cols)
    D = block_diag([_first_order(rng, dt, strictly_proper) for _ in range(k)])
    A, B, C, Dd = ss_data(D)
    Bf = np.zeros((A.shape[0], cols)); Bf[:, :k] = B
    Cf = np.zeros((rows, A.shape[0])); Cf[:k] = C
    Df = np.zeros((rows, cols)); Df[:k, :k] = Dd
    return ss(A, Bf, Cf, Df, dt)


def _random_case(seed):
    rng = np.random.default_rng(seed)
    dt = 0.1
    k_x, k_u, k_y = int(rng.integers(2, 11)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
    A = rng.standard_normal((k_x, k_x))
    A *= rng.uniform(1.02, 1.3) / max(abs(np.linalg.eigvals(A)))        # open-loop unstable
    B, C = rng.standard_normal((k_x, k_u)), rng.standard_normal((k_y, k_x))
    D = 0.3 * rng.standard_normal((k_y, k_u))
    F = lq_gain(A, B, np.eye(k_x), np.eye(k_u))
    L = kalman_predictor(A, C, np.eye(k_x), 0.5 * np.eye(k_y)).L
    factors = coprime_factors(A, B, C, D, F, L, dt)
    Q_r2 = _rect_diag(rng, k_y, k_u, dt, strictly_proper=bool(seed % 3 == 0))
    Q_uMC = _rect_diag(rng, k_u, k_y, dt, strictly_proper=bool(seed % 3 == 1))
    for _ in range(60):
        try:
            gamma_theta_a(Q_r2, Q_uMC)
            Q_uMC_loop(Q_r2, Q_uMC)
            return factors, Q_r2, Q_uMC
        except DesignError:
            # shrink the loop gain until (I - Q_uMC Q_r2)^{-1} is stable (small gain)
            A_, B_, C_, D_ = ss_data(Q_uMC)
            Q_uMC = ss(A_, B_, 0.7 * C_, 0.7 * D_, dt)
    raise RuntimeError("no admissible random Q_r2, Q_uMC")


def _check_random(seed):
    factors, Q_r2, Q_uMC = _random_case(seed)
    d = synthesize_Q_r1(factors, Q_r2, Q_uMC)
    assert is_schur(d.Q_r1.A)
    again = gamma_r_y(factors, d.Q_r1, Q_r2, Q_uMC).gamma
    assert again == pytest.approx(d.gamma_r_y, rel=1e-6)
    assert d.gamma_r_y <= hinf_norm(factors.T1).gamma * (1 + 1e-12)          # Q_r1 = 0
    T2 = factors.MN * Q_uMC_loop(Q_r2, Q_uMC)
    assert d.gamma_r_y >= parrott_lower_bound(factors.T1, T2, 2000) * (1 - 1e-6)
    ref = _riccati_mm(factors.T1, T2)
    if ref.gamma is not None:
        # within 1e-3 (relative) of the best validated Riccati design; the LMI design may lie
        # below it (SB10DD bisection is not exact on near-singular problems), never far below
        assert d.gamma_r_y == pytest.approx(ref.gamma, rel=1e-3)
    return d, ref


# Seed 0 is nearly singular: the infimum is approached only as ||Kx|| -> infinity and the
# optimal-level SDP needs several re-coordination passes (R spread ~1e10 in balanced
# coordinates); its design must still be within 1e-3 of the validated SB10DD level.
@pytest.mark.parametrize("seed", range(6))
def test_random_plants_Q_r1(seed):
    _check_random(seed)


def test_singular_case_certificate_records_what_was_done():
    # seed 0 (above): the certificate names the formulation and lists the passes, and the
    # design's normalized gain is bounded (GAIN_OK) although the infimum needs unbounded gains
    from cpsdesign.synthesis.lmi import GAIN_OK

    factors, Q_r2, Q_uMC = _random_case(0)
    d = synthesize_Q_r1(factors, Q_r2, Q_uMC)
    cert = d.certificate
    assert "elimination" in cert.formulation
    assert any(n.startswith("pass ") for n in cert.notes)
    assert cert.cond["optimal_level_passes"] >= 2
    assert cert.cond["|K|_normalized"] <= GAIN_OK
    assert cert.backoff <= 5e-4
    assert cert.to_dict()["notes"] == list(cert.notes)
    json.dumps(cert.to_dict(), allow_nan=False)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6, 40))
def test_random_plants_Q_r1_many(seed):
    _check_random(seed)
