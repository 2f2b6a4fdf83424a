"""LMI engine (cpsdesign.synthesis.lmi): BRL analysis, model matching (full information), the closed-loop LFT.

Every expected number comes from an independent method: the level-set norm
(cpsdesign.lti.norms), slycot's AB13DD, a closed form, or slycot SB10DD with gamma bisection whose
controllers are validated (closed-loop stability and recomputed norm).
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from cpsdesign.errors import DesignError, SolverError
from cpsdesign.lti.norms import hinf_norm
from cpsdesign.lti.systems import is_schur, ss, ss_data, static_gain, transpose
from cpsdesign.synthesis.lmi import (
    SolverSettings, hinf_norm_lmi, joint_realization, model_matching, riccati_hinf_bisection,
)
from cpsdesign.synthesis.resilient import parrott_lower_bound


def _stable(rng, n, m, p, rho=0.9, d=True):
    A = rng.standard_normal((n, n))
    A *= rho / max(abs(np.linalg.eigvals(A)))
    D = rng.standard_normal((p, m)) if d else np.zeros((p, m))
    return ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), D, 0.1)


def _mm_plant(T1, T2):
    """Generalized plant of ||T1 + T2 Q||: y = w (C2 = 0, D21 = I, D22 = 0)."""
    J = joint_realization(T1, T2)
    A, B, C, D = ss_data(J)
    p, m = ss_data(T1)[3].shape
    q = ss_data(T2)[3].shape[1]
    n = A.shape[0]
    return ss(A, B, np.vstack([C, np.zeros((m, n))]),
              np.block([[D], [np.eye(m), np.zeros((m, q))]]), T1.dt), q, m


@pytest.mark.parametrize("seed", range(3))
def test_brl_norm_matches_level_set(seed):
    rng = np.random.default_rng(seed)
    G = _stable(rng, 4 + seed, 2, 2, rho=0.95)
    res = hinf_norm_lmi(G)
    ref = hinf_norm(G).gamma
    # The BRL with margin eps = 1e-7 (normalized) is accurate to about 1e-6 relative.
    assert res.gamma == pytest.approx(ref, rel=1e-5)
    assert res.certificate.status == "optimal"
    assert res.certificate.gamma_verified == ref


def test_model_matching_closed_form():
    # T1 = [t1; t2], T2 = [1; 0]: Q = -t1 removes the first row, so the optimum is
    # ||t2||_inf = 1 / (1 - 0.6) = 2.5 (closed form, first-order t2 = 1/(z - 0.6)).
    t = ss(np.diag([0.3, 0.6]), [[1.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]], 1.0)
    T2 = static_gain([[1.0], [0.0]], 1.0)
    res = model_matching(t, T2)
    assert res.gamma == pytest.approx(2.5, rel=1e-6)
    assert res.gamma >= 2.5 * (1 - 1e-12)           # nothing beats the optimum
    assert is_schur(res.Q.A)
    assert res.certificate.gamma_verified == res.gamma


@pytest.mark.parametrize("seed", range(4))
def test_model_matching_against_validated_riccati(seed):
    # T2 with full-column-rank feedthrough (a regular problem, where SB10DD applies).
    rng = np.random.default_rng(100 + seed)
    p, m, q = 3, int(rng.integers(1, 3)), int(rng.integers(1, 3))
    T1 = _stable(rng, int(rng.integers(2, 6)), m, p)
    T2 = _stable(rng, int(rng.integers(1, 5)), q, p)
    res = model_matching(T1, T2)
    P, n_u, n_y = _mm_plant(T1, T2)
    ref = riccati_hinf_bisection(P, n_u, n_y)
    assert ref.gamma is not None
    assert res.gamma == pytest.approx(ref.gamma, rel=1e-3)
    assert res.gamma <= hinf_norm(T1).gamma * (1 + 1e-12)
    assert res.gamma >= parrott_lower_bound(T1, T2, 1000) * (1 - 1e-9)
    assert is_schur(res.Q.A)


def test_left_model_matching_is_transposed_right():
    rng = np.random.default_rng(7)
    T1 = _stable(rng, 3, 3, 2)            # 2 x 3
    T2 = _stable(rng, 2, 3, 1)            # 1 x 3; Q is 2 x 1
    left = model_matching(T1, T2, side="left")
    right = model_matching(transpose(T1), transpose(T2))
    assert left.Q.ninputs == 1 and left.Q.noutputs == 2
    assert left.gamma == pytest.approx(right.gamma, rel=1e-6)
    cl = hinf_norm(T1 + left.Q * T2).gamma
    assert cl == pytest.approx(left.gamma, rel=1e-10)


def test_unstable_data_and_solver_failure_are_reported():
    rng = np.random.default_rng(3)
    T1 = _stable(rng, 3, 1, 2)
    with pytest.raises(DesignError, match="T2 is not stable"):
        model_matching(T1, ss([[1.5]], [[1.0]], [[1.0], [0.0]], [[0.0], [0.0]], 0.1))
    with pytest.raises(SolverError, match="CLARABEL") as exc:
        model_matching(T1, static_gain([[1.0], [0.0]], 0.1), settings=SolverSettings(max_iter=2))
    assert exc.value.status != "optimal" and exc.value.hint


@pytest.mark.parametrize("d22", [False, True])
def test_statespace_lft_matches_the_transfer_matrix_formula(d22):
    # The Riccati reference closes its loops with python-control's StateSpace.lft (lower LFT, the
    # algebraic loop through D22 solved exactly). Independent check: at points z of the plane its response equals
    # P11 + P12 K (I - P22 K)^{-1} P21, evaluated from the blocks' transfer matrices.
    rng = np.random.default_rng(5)
    n, nk, m1, p1, n_u, n_y = 4, 3, 2, 2, 1, 2
    A, B = 0.5 * rng.standard_normal((n, n)), rng.standard_normal((n, m1 + n_u))
    C, D = rng.standard_normal((p1 + n_y, n)), 0.3 * rng.standard_normal((p1 + n_y, m1 + n_u))
    if not d22:
        D[p1:, m1:] = 0.0
    P = ss(A, B, C, D, 1.0)
    K = ss(0.4 * rng.standard_normal((nk, nk)), rng.standard_normal((nk, n_y)),
           rng.standard_normal((n_u, nk)), 0.2 * rng.standard_normal((n_u, n_y)), 1.0)
    cl = P.lft(K, nu=n_u, ny=n_y)
    assert cl.nstates == n + nk
    for z in (1.3, 0.7j + 0.9, -1.1 + 0.2j):
        Pz, Kz, CLz = (s.C @ np.linalg.solve(z * np.eye(s.nstates) - s.A, s.B) + s.D
                       for s in (P, K, cl))
        P11, P12, P21, P22 = Pz[:p1, :m1], Pz[:p1, m1:], Pz[p1:, :m1], Pz[p1:, m1:]
        ref = P11 + P12 @ Kz @ np.linalg.solve(np.eye(n_y) - P22 @ Kz, P21)
        assert np.allclose(CLz, ref, rtol=1e-10, atol=1e-12)


def test_backoff_ladder_for_gain_conditioning(monkeypatch):
    # With the gain threshold forced below every design's gain, the back-off runs through the
    # whole ladder 1e-6, 1e-5, 1e-4, 5e-4 (SolverSettings defaults), the least-gain verified
    # design is returned, and its level stays within backoff_max of the closed-form optimum
    # 2.5 (same problem as test_model_matching_closed_form).
    # the package re-exports the function model_matching under the submodule's name
    mm = importlib.import_module("cpsdesign.synthesis.lmi.matching")
    monkeypatch.setattr(mm, "GAIN_OK", 1e-12)
    t = ss(np.diag([0.3, 0.6]), [[1.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]], 1.0)
    res = model_matching(t, static_gain([[1.0], [0.0]], 1.0))
    cert = res.certificate
    assert sum("backing off further" in n for n in cert.notes) == 4
    assert cert.backoff in (1e-6, 1e-5, 1e-4, 5e-4)
    assert 2.5 * (1 - 1e-9) <= res.gamma <= 2.5 * (1 + 5e-4) * (1 + 1e-6)
    assert cert.gamma_verified <= cert.gamma_backoff * (1 + 1e-6)


# ----------------------------------------------------------------------------- level-first route

def _level_first_problem(seed, n1=10, n2=6):
    """A right model-matching problem with a joint realization of n1 + n2 >= 14 states."""
    rng = np.random.default_rng(100 + seed)
    return _stable(rng, n1, 2, 4), _stable(rng, n2, 2, 4)


def _sdp_route(monkeypatch):
    mm = importlib.import_module("cpsdesign.synthesis.lmi.matching")
    monkeypatch.setattr(mm, "LEVEL_FIRST_MIN_STATES", 10 ** 9)


@pytest.mark.parametrize("route", ["riccati", "lmi"])
@pytest.mark.parametrize("seed", range(3))
def test_level_first_route_agrees_with_sdp_route_and_riccati(seed, route, monkeypatch):
    # the level-first route (Riccati level, then the central DARE controller or one centered LMI
    # solve) certifies the same level as the SDP route's minimization (both are within the
    # back-off 1e-6 of the infimum), and neither is above the validated SB10DD design by more
    mm = importlib.import_module("cpsdesign.synthesis.lmi.matching")
    T1, T2 = _level_first_problem(seed)
    fast = model_matching(T1, T2, settings=SolverSettings(large_route=route))
    cert = fast.certificate
    if route == "riccati":
        assert (cert.formulation, cert.solves, cert.status) == (mm.RICCATI_FORMULATION, 0, "stabilizing")
    else:
        assert (cert.formulation, cert.solves, cert.status) == (mm.LEVEL_FIRST_FORMULATION, 1, "optimal")
    assert cert.gamma_verified <= cert.gamma_backoff * (1 + 1e-6)
    assert hinf_norm(ss(*ss_data(T1 + T2 * fast.Q), 0.1)).gamma == pytest.approx(fast.gamma,
                                                                                   rel=1e-9)
    _sdp_route(monkeypatch)
    slow = model_matching(T1, T2)
    assert slow.certificate.formulation == mm.MM_FORMULATION
    assert fast.gamma == pytest.approx(slow.gamma, rel=1e-6)
    P, n_u, n_y = _mm_plant(T1, T2)
    ref = riccati_hinf_bisection(P, n_u, n_y)
    assert ref.gamma is not None and fast.gamma <= ref.gamma * (1 + 1e-6)


def test_central_gain_is_the_lmi_gain_at_the_dare_point():
    # closed form: the central controller minimizes |x+|_X^2 + |z|^2, fi_gain minimizes
    # |x+|_P^2 + |z|^2 / g with P = R^-1 = X / g, the same quadratic scaled by 1/g; 10 % above
    # the level X is well conditioned, so inverting it for fi_gain is accurate
    from cpsdesign.synthesis.lmi.full_information import fi_gain
    from cpsdesign.synthesis.lmi.level import central_gain, fi_riccati, riccati_level
    from cpsdesign.synthesis.lmi.normalized import normalize

    T1, T2 = _level_first_problem(0)
    nz = normalize(T1, T2, None, hinf_norm(T1).gamma)
    data = nz.fi_data(np.eye(nz.n), np.eye(nz.n))
    g = 1.1 * riccati_level(data, 1.0 + 1e-6)
    X = fi_riccati(data, g)
    Kx, Kw = central_gain(data, X)
    Kx2, Kw2 = fi_gain(data, g * np.linalg.inv(X), g)
    np.testing.assert_allclose(np.hstack([Kx, Kw]), np.hstack([Kx2, Kw2]), rtol=1e-8, atol=1e-10)


def test_central_design_falls_back_to_one_lmi_solve(monkeypatch):
    # gains that fail the check (Q = 0 has level ||T1|| > gamma_b) at every back-off: the one
    # centered LMI solve designs instead, and the certificate says why
    mm = importlib.import_module("cpsdesign.synthesis.lmi.matching")
    T1, T2 = _level_first_problem(2)
    monkeypatch.setattr(mm, "central_gain", lambda data, X: (np.zeros((data.B2.shape[1], data.A.shape[0])),
                                                             np.zeros((data.B2.shape[1], data.B1.shape[1]))))
    res = model_matching(T1, T2)
    assert res.certificate.formulation == mm.LEVEL_FIRST_FORMULATION
    assert res.certificate.notes[0].startswith("central Riccati design not taken (backoff 1e-06: "
                                               "verified gamma")


def test_solver_settings_reject_an_unknown_route():
    with pytest.raises(ValueError, match="large_route must be one of"):
        SolverSettings(large_route="fast")


def test_level_first_falls_back_when_riccati_cannot_decide(monkeypatch):
    # no stabilizing DARE solution (forced): the SDP route solves it and the certificate says why
    mm = importlib.import_module("cpsdesign.synthesis.lmi.matching")
    T1, T2 = _level_first_problem(0)
    monkeypatch.setattr(mm, "riccati_level", lambda data, hi: None)
    res = model_matching(T1, T2)
    assert res.certificate.formulation == mm.MM_FORMULATION
    assert "level-first route not applicable" in res.certificate.notes[0]
    _sdp_route(monkeypatch)
    assert res.gamma == pytest.approx(model_matching(T1, T2).gamma, rel=1e-9)


def test_level_first_falls_back_when_the_lmi_does_not_certify_the_level(monkeypatch):
    # a Riccati level 1% below the infimum (forced): the DARE at the backed-off level (for the
    # coordinates) or else the LMI there rejects it; the SDP route's design is returned
    mm = importlib.import_module("cpsdesign.synthesis.lmi.matching")
    level = importlib.import_module("cpsdesign.synthesis.lmi.level")
    T1, T2 = _level_first_problem(1)
    monkeypatch.setattr(mm, "riccati_level",
                        lambda data, hi: 0.99 * level.riccati_level(data, hi))
    res = model_matching(T1, T2)
    assert res.certificate.formulation == mm.MM_FORMULATION
    assert "level-first route not" in res.certificate.notes[0]
    _sdp_route(monkeypatch)
    assert res.gamma == pytest.approx(model_matching(T1, T2).gamma, rel=1e-9)


def test_fi_riccati_decides_the_closed_form_level():
    # z = [T1 w; u] with T1 = 1/(z - 0.5): u cannot reach the first output, so the infimum is
    # ||T1||_inf = 2 (at z = 1, u = 0); the DARE test accepts 2 (1 + 1e-6), rejects 2 (1 - 1e-6)
    from cpsdesign.synthesis.lmi.full_information import FIData
    from cpsdesign.synthesis.lmi.level import fi_riccati, riccati_level

    data = FIData(np.array([[0.5]]), np.array([[1.0]]), np.zeros((1, 1)), np.array([[1.0], [0.0]]),
                  np.zeros((2, 1)), np.array([[0.0], [1.0]]))
    assert fi_riccati(data, 2.0 * (1 + 1e-6)) is not None
    assert fi_riccati(data, 2.0 * (1 - 1e-6)) is None
    assert riccati_level(data, 4.0) == pytest.approx(2.0, rel=1e-9)


@pytest.mark.parametrize("status, passes", [("optimal", True), ("stabilizing", True),
                                            ("optimal_inaccurate", False)])
def test_certificate_claim_accepts_an_sdp_optimum_or_a_stabilizing_dare(robotino_design, status,
                                                                        passes):
    # verify's certificate claim: the recomputed level must match and the status certify it;
    # the central Riccati design's certificates say 'stabilizing' (no SDP was solved)
    from dataclasses import replace
    from types import MappingProxyType

    from cpsdesign.verification.specification import specification_claims

    d = robotino_design
    mode = d.modes["reconfigured"]                # its Q_r1 is synthesized
    certs = {k: replace(c, status=status) for k, c in mode.certificates.items()}
    bad = replace(d, modes=MappingProxyType({**d.modes, "reconfigured": replace(
        mode, certificates=MappingProxyType(certs))}))
    claims = [c for c in specification_claims(bad) if c.id == "spec.certificate.reconfigured.r_y"]
    assert claims and all(c.passed is passes for c in claims)
