"""The attacker's Kalman design (eq-sa-de1) in the stealthy suite: plant-file option, LTI limit, claim.

Expected numbers come from closed forms: the scalar filter Riccati equation solved by hand (a quadratic),
``P = 0`` as the stabilizing solution without process noise (so ``Xi_inf = Sigma_hat^1/2 U Sigma_hat^-1/2``),
the frequency response ``Xi [I - C (zI - A + K C)^-1 K]`` evaluated with numpy, and the case study's
``Q_r2 Q_uMC = -1.5 I``, which scales the whitened residual by -5 under ``Pi_a = -I`` (eq-sa-fd).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scipy.stats as st
import yaml
from conftest import ROBOTINO_YAML
from typer.testing import CliRunner

from cpsdesign.cli.app import app
from cpsdesign.errors import InputError, SimulationError
from cpsdesign.plantfile.read import parse_plant
from cpsdesign.simulation.attacks import KalmanStealthyAttack
from cpsdesign.synthesis.pipeline import design
from cpsdesign.verification.claims import family_adjusted
from cpsdesign.verification.montecarlo import arms, monte_carlo_claims
from cpsdesign.verification.montecarlo.channel_law import GAIN_TOL, kalman_limit
from cpsdesign.verification.pipeline import FAMILY_LEVEL

ID = "stealthy.multiplicative.regular"


def _doc(kalman) -> dict:
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    doc["scenarios"]["stealthy"]["multiplicative"]["kalman"] = kalman
    return doc


def _problems(doc) -> list[str]:
    with pytest.raises(InputError) as info:
        parse_plant(doc, "plant.yaml")
    return [str(p) for p in info.value.problems]


def _sym_pow(S, p):
    w, V = np.linalg.eigh(S)
    return (V * w ** p) @ V.T


# --------------------------------------------------------------------------- plant file


def test_kalman_option_parses_and_resolves_to_minus_identity():
    spec = parse_plant(_doc({})).scenarios.stealthy
    assert spec.Pi is None and spec.kalman.U is None and spec.kalman.W_Pi is None
    U = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    spec = parse_plant(_doc({"U": U, "W_Pi": np.diag([1e-6, 0.0, 2e-6]).tolist()})).scenarios.stealthy
    assert np.array_equal(spec.kalman.U, U) and spec.kalman.W_Pi[2, 2] == 2e-6


AT = r"^scenarios\.stealthy\.multiplicative\.kalman"


@pytest.mark.parametrize("kalman, match", [
    ({"V": 1.0}, AT + r": expected only the keys U, W_Pi; found unknown key 'V'"),
    ({"U": [[1.0, 0.0], [0.0, 1.0]]}, AT + r"\.U: expected 3 row"),
    ({"U": np.diag([1.0, 1.0, 1.1]).tolist()},
     AT + r"\.U: expected an orthogonal matrix .* found max \|U U\^T - I\| = 0\.21"),  # 1.1^2 - 1
    ({"W_Pi": [[1.0, 0.0], [0.0, 1.0]]}, AT + r"\.W_Pi: expected 3 row\(s\) \(n_y"),
    ({"W_Pi": np.diag([1.0, -1.0, 1.0]).tolist()},
     AT + r"\.W_Pi: expected a positive semidefinite matrix; found smallest eigenvalue -1"),
    ({"W_Pi": [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, AT + r"\.W_Pi: expected a symmetric matrix"),
    ({"U": "minus"}, AT + r"\.U"),
])
def test_kalman_option_errors_name_their_yaml_path(kalman, match):
    lines = _problems(_doc(kalman))
    assert any(__import__("re").search(match, line) for line in lines), lines


def test_kalman_and_static_pi_are_exclusive():
    doc = _doc({})
    doc["scenarios"]["stealthy"]["multiplicative"]["Pi"] = (-np.eye(3)).tolist()
    lines = _problems(doc)
    want = "scenarios.stealthy.multiplicative: expected at most one of Pi"
    assert any(line.startswith(want) for line in lines), lines


# --------------------------------------------------------------------------- the LTI limit


def test_without_process_noise_the_limit_is_static():
    # W_Pi = 0, A Schur: P = 0 solves the DARE and A - K C = A is Schur, so K_inf = 0 and
    # Xi_inf = Sigma_hat^1/2 U Sigma_hat^-1/2 (-I for U = -I).
    rng = np.random.default_rng(3)
    A = 0.3 * rng.standard_normal((3, 3))
    S = np.cov(rng.standard_normal((3, 20)))
    U = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    lim = kalman_limit(KalmanStealthyAttack(0.0, 1.0, np.zeros(3), S, A, np.eye(3), S, U=U), 1, 200)
    assert np.abs(lim.P).max() < 1e-14 and np.abs(lim.K).max() < 1e-14
    assert np.allclose(lim.Xi[0], _sym_pow(S, 0.5) @ U @ _sym_pow(S, -0.5), atol=1e-12)
    lim = kalman_limit(KalmanStealthyAttack(0.0, 1.0, np.zeros(3), S, A, np.eye(3), S), 1, 200)
    assert np.allclose(lim.Xi[0], -np.eye(3), atol=1e-12)
    # The recursion P(k+1) = A P A^T - K Sigma_Delta K^T is within GAIN_TOL from `converged` on, not before.
    K, Xi, _ = KalmanStealthyAttack(0.0, 1.0, np.zeros(3), S, A, np.eye(3), S).gains(1, 200)
    j = lim.converged
    assert 0 < j < 200
    assert np.linalg.norm(K[j, 0], 2) <= GAIN_TOL and np.linalg.norm(Xi[j, 0] + np.eye(3), 2) <= GAIN_TOL
    assert max(np.linalg.norm(K[j - 1, 0], 2), np.linalg.norm(Xi[j - 1, 0] + np.eye(3), 2)) > GAIN_TOL


@pytest.mark.parametrize("a, s, w", [(0.8, 2.0, 0.5), (1.2, 2.0, 0.0), (-0.5, 0.3, 1.0)])
def test_scalar_limit_is_the_riccati_root(a, s, w):
    # Scalar DARE p = a^2 p s / (p + s) + w: p^2 + (s (1 - a^2) - w) p - w s = 0, the nonnegative root
    # (for |a| > 1 and w = 0 it is s (a^2 - 1), and A - K C = 1 / a). K = a p / (p + s), Xi = -sqrt(s / (p + s)).
    b = s * (1 - a * a) - w
    p = (-b + np.sqrt(b * b + 4 * w * s)) / 2
    att = KalmanStealthyAttack(0.0, 1.0, [0.0], [[s]], [[a]], [[1.0]], [[s]], W_Pi=[[w]] if w else None)
    lim = kalman_limit(att, 1, 400)
    assert lim.P[0, 0, 0] == pytest.approx(p, rel=1e-10)
    assert lim.K[0, 0, 0] == pytest.approx(a * p / (p + s), rel=1e-10)
    assert lim.Xi[0, 0, 0] == pytest.approx(-np.sqrt(s / (p + s)), rel=1e-10)
    # The same recursion written out in scalars (eq-sa-de1 with W_Pi) gives the converged sample.
    q, first = s, None
    for j in range(400):
        k, xi = a * q / (q + s), -np.sqrt(s / (q + s))
        ok = abs(k - lim.K[0, 0, 0]) <= GAIN_TOL and abs(xi - lim.Xi[0, 0, 0]) <= GAIN_TOL * abs(lim.Xi[0, 0, 0])
        first = (j if first is None else first) if ok else None
        q = a * a * q - k * k * (q + s) + w
    assert lim.converged == first


def test_no_stabilizing_solution_is_an_error():
    # a = 1 and no process noise: P = 0 leaves the mode on the unit circle.
    with pytest.raises(SimulationError, match="no stabilizing solution"):
        kalman_limit(KalmanStealthyAttack(0.0, 1.0, [0.0], [[1.0]], [[1.0]], [[1.0]], [[1.0]]), 1, 10)


def test_channels_are_the_filter_transfer_functions():
    rng = np.random.default_rng(5)
    A, S = 0.4 * rng.standard_normal((2, 2)), np.array([[2.0, 0.3], [0.3, 1.0]])
    U = np.array([[0.0, 1.0], [1.0, 0.0]])
    lim = kalman_limit(KalmanStealthyAttack(0.0, 1.0, np.zeros(2), S, A, np.eye(2), S, U=U, W_Pi=0.5 * S), 1, 300)
    Pi, I_Pi = lim.channels(0.1)[0]
    K, Xi = lim.K[0], lim.Xi[0]
    for z in np.exp(1j * np.array([0.0, 0.7, 2.9])):
        want = Xi @ (np.eye(2) - np.linalg.solve(z * np.eye(2) - A + K, K))
        assert np.allclose(Pi(z), want, atol=1e-12) and np.allclose(I_Pi(z), np.eye(2) - want, atol=1e-12)


# --------------------------------------------------------------------------- the suite's claim


@pytest.fixture(scope="module")
def robotino_kalman():
    """designs/robotino.yaml with the Kalman design (U = -I, no W_Pi), synthesized once."""
    return design(parse_plant(_doc({})))


def _with(d, kalman):
    return dataclasses.replace(d, plant_file=parse_plant(_doc(kalman)))


def _claims(d, runs=40, seed=0):
    return {c.id: c for c in family_adjusted(monte_carlo_claims(d, runs=runs, seed=seed, scenarios="stealthy"),
                                             FAMILY_LEVEL)}


def test_verify_passes_the_kalman_claim(tmp_path):
    """End to end: a plant file with the kalman option, synth, verify (stealthy suite)."""
    plant = tmp_path / "robotino-kalman.yaml"
    plant.write_text(yaml.safe_dump(_doc({})))
    runner = CliRunner()
    res = runner.invoke(app, ["synth", str(plant), "-o", str(tmp_path / "b"), "-q"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["verify", str(tmp_path / "b"), "-q", "--scenarios", "stealthy", "--json",
                              str(tmp_path / "c.json")])
    assert res.exit_code == 0, res.output
    claims = {c["id"]: c for c in json.loads((tmp_path / "c.json").read_text())["claims"]}
    c = claims[ID]
    assert c["passed"] and "Kalman design (eq-sa-de1" in c["description"]
    # K_inf = 0 and Xi_inf = -I (no W_Pi), so the law is eq-sa-fd with Pi_a = -I: the whitened residual times -5,
    # J_th / 25 (per-run means from zeta_hat shift it slightly, hence the 2% tolerance).
    assert c["bound"] == pytest.approx(st.chi2.sf(st.chi2.isf(0.01, 3) / 25.0, 3), rel=2e-2)
    assert claims["stealthy.multiplicative.glr"]["passed"]


def test_limit_without_process_noise_predicts_as_the_static_attack(robotino_kalman):
    # Same seeds, same eavesdropped zeta_hat: the Kalman attack's LTI limit is Pi_a = -I exactly (K_inf = 0),
    # so its predicted rate equals the static Pi_a = -I prediction; only the claim's first sample moves (by the
    # samples the gains need to converge).
    kal = _claims(robotino_kalman)[ID]
    static = _claims(_with(robotino_kalman, None))[ID]
    assert kal.passed and static.passed
    assert kal.bound == pytest.approx(static.bound, rel=1e-10) and kal.n < static.n


def test_dynamic_limit_with_process_noise_and_rotation(robotino_kalman):
    # W_Pi > 0 makes K_inf != 0 (a dynamic Pi_a(z)); a U that does not commute with Sigma_hat. The prediction must
    # still hold, and differ from the static -I law.
    U = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    claims = _claims(_with(robotino_kalman, {"U": U, "W_Pi": (1e-6 * np.eye(3)).tolist()}))
    c = claims[ID]
    assert c.passed, c.description
    assert c.bound < 0.5 and "W_Pi given" in c.description
    assert claims["stealthy.multiplicative.glr"].passed


def test_a_wrong_limit_fails_the_claim(robotino_kalman, monkeypatch):
    # Deliberately wrong prediction: Xi_inf with the sign of U flipped, i.e. Pi_a = +I (K_inf = 0): the
    # attack-free loop, rate alpha = 0.01 -- what the paper's stealthiness argument predicts. The measured rate
    # is ~0.93 (eq-sa-fd with Pi_a = -I).
    real = arms.kalman_limit

    def flipped(attack, runs, n_steps):
        lim = real(attack, runs, n_steps)
        return dataclasses.replace(lim, Xi=-lim.Xi)

    monkeypatch.setattr(arms, "kalman_limit", flipped)
    c = _claims(robotino_kalman)[ID]
    assert not c.passed and c.bound == pytest.approx(0.01, rel=1e-6) and c.value > 0.5


def test_a_tampered_design_fails_the_claim(robotino_kalman):
    # The stored Sigma_ry scaled by 1.5: the simulated loop is driven by the plant's noise, the prediction by
    # the stored covariance, so the predicted rate rises and the measured one does not.
    from conftest import edited

    def scale(doc):
        doc["gains"]["Sigma_ry"] = (1.5 * np.array(doc["gains"]["Sigma_ry"])).tolist()

    c = _claims(edited(robotino_kalman, scale))[ID]
    assert not c.passed and c.bound > c.value


def test_gains_that_never_converge_fail_the_claim(robotino_kalman, monkeypatch):
    real = arms.kalman_limit
    monkeypatch.setattr(arms, "kalman_limit", lambda *a: dataclasses.replace(real(*a), converged=-1))
    c = _claims(robotino_kalman, runs=5)[ID]
    assert not c.passed and "do not come within" in c.description


def test_an_unpredictable_law_fails_only_its_claim(robotino_kalman, monkeypatch):
    def no_solution(*_):
        raise SimulationError("the attacker's Riccati equation (eq-sa-de1) has no stabilizing solution")

    monkeypatch.setattr(arms, "kalman_limit", no_solution)
    claims = _claims(robotino_kalman, runs=5)
    assert not claims[ID].passed and "no stabilizing solution" in claims[ID].description
    assert "stealthy.suite" not in claims and claims["stealthy.multiplicative.glr"].passed
