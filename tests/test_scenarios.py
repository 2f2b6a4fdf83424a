"""The scenario suites of verify (cpsdesign.verification.montecarlo): defaults, predicted laws, claims.

Expected numbers come from closed forms (the geometric law of a first alarm, the noncentral
chi-square tail), from the design's own transfer functions evaluated independently of the suites
(DC gains by cpsdesign.lti.systems.freqresp), or from the paper (the case study's intervals).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats as st
from conftest import ROOT, edited

from cpsdesign.errors import CpsDesignError
from cpsdesign.lti.systems import freqresp, ss, static_gain
from cpsdesign.plantfile.read import load_plant
from cpsdesign.plantfile.scenarios import Injection, SignalSpec
from cpsdesign.synthesis.pipeline import design
from cpsdesign.verification import stats
from cpsdesign.verification.claims import family_adjusted
from cpsdesign.verification.montecarlo import SUITES, monte_carlo_claims, parse_suites, resolve
from cpsdesign.verification.montecarlo.detection import alarm_probabilities, delay_law, random_covariance
from cpsdesign.verification.montecarlo.signals import deterministic, gate
from cpsdesign.verification.pipeline import FAMILY_LEVEL

PLANTS = ("robotino", "quadruple_tank", "cart_pendulum")


@pytest.fixture(scope="module", params=PLANTS)
def any_design(request):
    return design(load_plant(ROOT / "designs" / f"{request.param}.yaml"))


@pytest.fixture(scope="module")
def robotino():
    return design(load_plant(ROOT / "designs" / "robotino.yaml"))


def by_id(claims):
    return {c.id: c for c in family_adjusted(claims, FAMILY_LEVEL)}


# --------------------------------------------------------------------------- cases


def test_robotino_cases_are_the_plant_file_s(robotino):
    # The case study's intervals (section "An experimental study"), now in designs/robotino.yaml.
    c = resolve(robotino)
    assert c.fault.detection == (50.0, 125.0) and c.fault.reconfiguration.start == 125.0
    assert c.attack.reconfiguration.start == 100.0 and c.attack.reconfiguration.end == 150.0
    assert c.switch.pattern == (20.0, 170.0, 25.0, 25.0)
    assert c.stealthy.eavesdrop == (5.0, 15.0) and c.stealthy.multiplicative == (25.0, 50.0)
    assert np.allclose(c.reference, [0.1, 0.05, 0.02]) and c.runs == 100
    assert c.given == {"fault", "attack", "switch", "traditional", "stealthy"}


def test_default_cases_are_ordered_and_sized(any_design):
    """Defaults: intervals in order after the burn-in; a default constant fault gives the stated steady-state
    detection probability of J_rel (closed form: Pr(chi2(n_y, lambda) > J_th) with lambda from the DC gain)."""
    d = any_design
    spec_given = d.plant_file.scenarios.given
    c = resolve(d)
    assert c.burn_in >= 50
    if "fault" not in spec_given:
        f = c.fault
        assert f.fault.start <= f.detection[0] < f.detection[1] <= f.reconfiguration.start < f.duration
        p = d.plant
        L = d.kalman.L
        dc = f.input.F_f + p.C @ np.linalg.solve(np.eye(p.n_x) - (p.A - L @ p.C), f.input.E_f - L @ f.input.F_f)
        w, V = np.linalg.eigh(d.kalman.Sigma_ry)
        sig = (V / np.sqrt(w)) @ V.T @ dc @ f.fault.signal.offset
        lam = float(sig @ sig)
        assert st.ncx2.sf(d.fault_detector.threshold, p.n_y, lam) == pytest.approx(0.5, abs=1e-9)
    a = c.attack
    assert a.detection[0] < a.detection[1] <= a.reconfiguration.start < a.reconfiguration.end <= a.duration
    assert c.switch.pattern[0] < c.switch.pattern[1]


def _static_design(Q_r2_gain):
    """The robotino plant with one mode of static parameters and no scenarios (everything derived)."""
    import copy

    from cpsdesign.plantfile import yamlio
    from cpsdesign.plantfile.read import parse_plant_text

    doc = copy.deepcopy(yamlio.load((ROOT / "designs" / "robotino.yaml").read_text()))
    eye = np.eye(3).tolist()
    doc["design"]["modes"] = {"nominal": {"Q_r1": {"gain": eye}, "Q_r2": {"gain": (Q_r2_gain * np.eye(3)).tolist()},
                                          "Q_uMC": {"gain": eye}}}
    for key in ("scenarios", "report"):
        doc.pop(key)
    doc["design"].pop("stealthy")
    return design(parse_plant_text(yamlio.dump(doc), "static.yaml"))


@pytest.mark.parametrize("gain", [-0.2, 0.0])
def test_derived_attack_never_cancels_into_a_stealthy_one(gain):
    """With Q_r2 = -0.2 I the DC signatures R Q_r2 1 and R 1 of a_uMC and a_ryu point against each other:
    equal-sign constants cancelled (a_ryu = -Q_r2 a_uMC is the stealthy attack), so the derived attack
    was scaled by ~1e11 and the simulation lost every digit (measured rate 0.758 vs predicted 0.164).
    The derived attack must reach the stated steady-state detection probability, by the closed form
    Pr(chi2(n_y, lambda) > J_th) = 0.5 with lambda = |R(1) (Q_r2(1) a_uMC + a_ryu)|^2. With Q_r2 = 0
    a_uMC is invisible and the stealthy suite's a_uMC gets a unit size instead of a resolve failure."""
    d = _static_design(gain)
    c = resolve(d)
    m = d.modes["nominal"]
    R = np.real(freqresp(m.attack.R, 1.0)[0])
    amp = {a.channel: a.signal.offset for a in c.attack.attacks}
    res = R @ (m.Q_r2.D @ amp.get("a_uMC", np.zeros(3)) + amp.get("a_ryu", np.zeros(3)))
    assert st.ncx2.sf(m.attack.threshold, 3, float(res @ res)) == pytest.approx(0.5, abs=1e-9)
    assert max(np.abs(v).max() for v in amp.values()) < 1.0  # robotino's J_th: amplitudes of order 0.01
    if gain == 0.0:
        assert np.all(c.stealthy.additive.signal.offset == 1.0)


def test_unknown_reconfiguration_mode_is_a_clear_failure(robotino):
    one = edited(robotino, lambda d: d["modes"].pop("reconfigured"))
    with pytest.raises(CpsDesignError, match="reconfigure to mode 'reconfigured'"):
        resolve(one)
    claims = monte_carlo_claims(one, runs=5, scenarios="fault")
    assert [c.id for c in claims if not c.passed] == ["scenarios.resolve"]


# --------------------------------------------------------------------------- signals and laws


def test_signal_forms_on_the_grid():
    z = np.zeros(2)
    ramp = SignalSpec("ramp", np.array([1.0, 0.0]), np.array([2.0, -1.0]), z, z)
    sine = SignalSpec("sinusoid", z, z, np.array([1.0, 0.5]), z, omega=0.2 * np.pi)
    dt, n = 0.1, 40
    r = deterministic(Injection("a_uMC", ramp, 1.0, 2.0), dt, n)
    k = np.arange(10, 20)
    assert np.allclose(r[10:20], np.c_[1 + 2 * (k - 10) * dt, -(k - 10) * dt]) and not r[:10].any() and not r[20:].any()
    s = deterministic(Injection("a_ryu", sine, 0.0, np.inf), dt, n)
    assert np.allclose(s[:, 1], 0.5 * np.sin(0.2 * np.pi * np.arange(n)))
    g = gate((1.0, 3.0, 0.5, 0.5), dt, n)
    assert g[10:15].all() and not g[15:20].any() and g[20:25].all() and not g[30:].any()


def test_alarm_probabilities_and_delay_law_closed_forms():
    mean = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [3.0, 0.0, 0.0]])
    p = alarm_probabilities(11.3449, mean)
    assert np.allclose(p, [st.chi2.sf(11.3449, 3), st.ncx2.sf(11.3449, 3, 5.0), st.ncx2.sf(11.3449, 3, 9.0)],
                       rtol=1e-9)
    # First alarm of independent trials with constant p: Pr(T <= d) = 1 - (1 - p)^(d + 1).
    q = np.full(20, 0.3)
    assert np.allclose(delay_law(q, 0, 20), 1 - 0.7 ** np.arange(1, 21))


def test_random_covariance_reaches_the_lyapunov_solution():
    from cpsdesign.lti.systems import stationary_autocovariances

    G = ss([[0.5]], [[1.0]], [[2.0]], [[1.0]], 1.0)
    cov = random_covariance(G, np.full((200, 1), 0.3))
    assert cov[0, 0, 0] == pytest.approx(0.3)  # D V D^T at the first sample (zero state)
    assert cov[-1] == pytest.approx(stationary_autocovariances(G, [[0.3]], 0)[0], rel=1e-12)
    assert random_covariance(static_gain([[2.0]], 1.0), np.ones((3, 1)))[1, 0, 0] == pytest.approx(4.0)


def test_parse_suites():
    assert parse_suites(None) == (SUITES, False)
    assert parse_suites(["stealthy,far", "fault"]) == (("far", "fault", "stealthy"), True)
    assert parse_suites("none") == ((), True)
    with pytest.raises(CpsDesignError, match="unknown scenario"):
        parse_suites("bogus")


# --------------------------------------------------------------------------- claims


@pytest.fixture(scope="module")
def fast(robotino):
    return by_id(monte_carlo_claims(robotino, runs=20, seed=0))


def test_every_suite_runs_and_passes_on_the_case_study(fast):
    failed = {i: c.description for i, c in fast.items() if not c.passed}
    assert not failed
    for prefix in ("far.", "fault.", "attack.", "switch.", "traditional.", "stealthy."):
        assert any(i.startswith(prefix) for i in fast), prefix


def test_delay_claims_carry_measured_and_predicted_median_delays(fast):
    # the numbers the descriptions state, as numbers: the predicted median (delay law) and the
    # measured median of 20 runs are finite and within the scenario's window; the 'value' (share
    # of runs within the predicted median) is the statistical comparison, details do not enter it
    ids = ("fault.detection.delay", "attack.detection.delay", "switch.on.delay", "switch.off.delay")
    for i in ids:
        det = fast[i].details
        assert set(det) == {"measured_median_delay_s", "predicted_median_delay_s"}, i
        assert 0.0 <= det["predicted_median_delay_s"] < 100.0, i
        if not i.startswith("switch."):               # one onset: the description's number
            assert f"{det['predicted_median_delay_s']:.4g} s" in fast[i].description, i
        assert 0.0 <= det["measured_median_delay_s"] < 100.0, i
        assert fast[i].as_dict()["details"] == det


def test_measured_values_agree_with_predictions(fast):
    # Deterministic deviations agree with eq16-20 / th3 to the stated tolerance, and the measured rates lie in
    # their exact acceptance regions at the Holm level.
    for i, c in fast.items():
        if ".deviation." in i:
            assert c.value <= 1e-4
        if c.statistical:
            assert c.p_value > c.level and c.k is not None and c.n


def test_the_multiplicative_attack_is_seen_by_the_regular_detector(fast, robotino):
    # A paper claim that does not reproduce: with Pi_a = -I and Q_r2 Q_uMC = -1.5 I the whitened residual is
    # scaled by (1 + 1.5) / (1 - 1.5) = -5 (eq-sa-fd), so J exceeds J_th with probability Pr(chi2(3) > J_th / 25).
    m = robotino.modes["nominal"]
    z = np.exp(1j * np.linspace(0.05, 3.1, 7))
    assert np.allclose(np.einsum("zij,zjk->zik", freqresp(m.Q_r2, z), freqresp(m.Q_uMC, z)), -1.5 * np.eye(3))
    c = fast["stealthy.multiplicative.regular"]
    assert c.bound == pytest.approx(st.chi2.sf(m.attack.threshold / 25.0, 3), rel=2e-2)
    assert c.passed and c.value > 0.5


def test_a_wrong_post_filter_breaks_the_predicted_laws(robotino):
    """The stored R_bar scaled by 1.05: the detector no longer sees N(0, I) plus the predicted signature."""
    def scale(doc):
        pf = doc["modes"]["nominal"]["detectors"]["attack"]["post_filter"]
        pf["C"], pf["D"] = (1.05 * np.array(pf["C"])).tolist(), (1.05 * np.array(pf["D"])).tolist()
    claims = by_id(monte_carlo_claims(edited(robotino, scale), runs=20, seed=1, scenarios="far,attack"))
    assert not claims["far.attack.nominal"].passed and not claims["attack.detection.rate"].passed


def test_seeded_and_reproducible(robotino):
    a = monte_carlo_claims(robotino, runs=5, seed=3, scenarios="attack")
    b = monte_carlo_claims(robotino, runs=5, seed=3, scenarios="attack")
    c = monte_carlo_claims(robotino, runs=5, seed=4, scenarios="attack")
    assert [x.value for x in a] == [x.value for x in b]
    assert [x.value for x in a if x.statistical] != [x.value for x in c if x.statistical]


def test_far_claims_have_the_sample_sizes_they_need(fast):
    # >= 1e5 samples per chi-square detector: at alpha = 0.01 a threshold x 0.9 (rate 0.0169 for dof 3) is
    # rejected at the smallest Holm level with power > 0.999 (exact binomial power).
    c = fast["far.attack.nominal"]
    assert c.n >= 100_000
    lowered = st.chi2.sf(0.9 * st.chi2.isf(c.bound, 3), 3)
    assert lowered == pytest.approx(0.0169, abs=1e-4)
    assert stats.binomial_power(c.n, c.bound, lowered, FAMILY_LEVEL / 60) > 0.999


def test_reconfiguration_at_detection(robotino):
    """'at_detection': the deviation arms switch one sample after the median first alarm; the claims still hold."""
    import yaml

    from cpsdesign.plantfile.read import parse_plant

    doc = yaml.safe_load((ROOT / "designs" / "robotino.yaml").read_text())
    doc["scenarios"]["attack"]["reconfiguration"] = {"mode": "reconfigured", "start": 50.0, "end": 150.0,
                                                     "at_detection": True}
    d = design(parse_plant(doc))
    assert resolve(d).attack.reconfiguration.at_detection
    claims = by_id(monte_carlo_claims(d, runs=20, scenarios="attack"))
    assert all(c.passed for c in claims.values()), {i: c.description for i, c in claims.items() if not c.passed}
    # The median first alarm of the attack detector is ~0.2 s after the onset at 50 s: the window starts near 52.8 s.
    assert "samples [528, 1500)" in claims["attack.ratio"].description
