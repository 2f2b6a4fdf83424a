"""design.moving_target (issue 13, item 1): the plant file section, synth's modes and the bundle section.

Expected values are identities (every mode's plant side realizes the nominal one, read(write(d)) reproduces
the modes) or the plant file's own numbers (the LQ / Kalman gains recomputed independently here).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from conftest import ROBOTINO_YAML

from cpsdesign.bundle import io as bundle
from cpsdesign.errors import DesignError, InputError
from cpsdesign.lti.systems import circle_grid, freqresp
from cpsdesign.lti.tolerances import MOVING_TARGET_RTOL
from cpsdesign.plantfile.moving_target import SwitchingRule
from cpsdesign.plantfile.read import parse_plant_text
from cpsdesign.synthesis.kalman import kalman_predictor, lq_gain
from cpsdesign.synthesis.pipeline import design


def _doc():
    return yaml.safe_load(ROBOTINO_YAML.read_text())


def _text(doc):
    return yaml.safe_dump(doc, sort_keys=False)


@pytest.fixture(scope="module")
def robotino():
    return design(parse_plant_text(ROBOTINO_YAML.read_text(), str(ROBOTINO_YAML)))


def test_robotino_modes_are_the_plant_files_lq_and_kalman_designs(robotino):
    mt, p = robotino.moving_target, robotino.plant
    assert mt.kappa == 3 and mt.switching == SwitchingRule("random", 20, "CPSDESIGN_MTD_SEED")
    # designs/robotino.yaml: LQ weights Q = I, R = 1e-6, 1e-7, 1e-8 I (the gains of Q = 1e6, 1e7, 1e8 I, R = I:
    # equal to rounding, measured <= 5.7e-16); Kalman with 4, 0.25 Sigma_nu, 4 Sigma_w
    scales = [(1.0, 4.0), (1.0, 0.25), (4.0, 1.0)]
    for m, q, (ws, ms) in zip(mt.modes, (1e6, 1e7, 1e8), scales):
        np.testing.assert_allclose(m.F_i, lq_gain(p.A, p.B, np.eye(3), np.eye(3) / q), rtol=1e-12)
        np.testing.assert_allclose(m.F_i, lq_gain(p.A, p.B, q * np.eye(3), np.eye(3)), rtol=1e-12)
        np.testing.assert_allclose(m.L_i, kalman_predictor(p.A, p.C, ws * p.Sigma_w, ms * p.Sigma_nu).L, rtol=1e-12)
        assert m.error <= MOVING_TARGET_RTOL


def test_V_0i_is_th1s_prefilter_on_v_bar(robotino):
    # V_0i = [X_i Y_i][M; N] (proof of th1): X_i M + Y_i N from the mode's and the nominal factors
    f = robotino.factors
    _, z = circle_grid(80)
    for m in robotino.moving_target.modes:
        fi = m.factors
        ref = freqresp(fi.X * f.M + fi.Y * f.N, z)
        np.testing.assert_allclose(freqresp(m.V_0i, z), ref, atol=1e-10 * np.abs(ref).max())


def test_bundle_round_trip_keeps_the_modes_and_not_a_seed(robotino, tmp_path):
    out = bundle.write(robotino, tmp_path / "b")
    doc = json.loads((out / "bundle.json").read_text())["moving_target"]
    assert doc["switching"]["seed_source"]["env"] == "CPSDESIGN_MTD_SEED"
    assert "seed" not in doc["switching"]
    back = bundle.read(out).moving_target
    _, z = circle_grid(60)
    for a, b in zip(robotino.moving_target.modes, back.modes):
        np.testing.assert_array_equal(a.F_i, b.F_i)
        np.testing.assert_array_equal(a.L_i, b.L_i)
        for q in ("Q_i", "prefilter", "V_0i"):
            np.testing.assert_array_equal(freqresp(getattr(a, q), z), freqresp(getattr(b, q), z))
    assert back.switching == robotino.moving_target.switching


def test_unknown_key_and_bad_forms_are_named_by_yaml_path():
    doc = _doc()
    mt = doc["design"]["moving_target"]
    mt["switching"]["period"] = 3
    mt["modes"][1]["L"] = {"kalmann": {}}
    with pytest.raises(InputError) as info:
        parse_plant_text(_text(doc))
    found = {(p.path, p.found) for p in info.value.problems}
    assert ("design.moving_target.switching", "unknown key 'period'") in found
    assert ("design.moving_target.modes[1].L", "a mapping with keys kalmann") in found
    assert len(found) == 2


def test_random_rule_needs_a_seed_source_and_shapes_are_checked():
    doc = _doc()
    mt = doc["design"]["moving_target"]
    del mt["switching"]["seed_source"]
    mt["modes"][0]["F"] = {"gain": [[1.0, 2.0]]}
    with pytest.raises(InputError) as info:
        parse_plant_text(_text(doc))
    paths = {p.path for p in info.value.problems}
    assert paths >= {"design.moving_target.switching.seed_source", "design.moving_target.modes[0].F.gain"}


def test_modes_must_be_a_count_or_a_list():
    doc = _doc()
    doc["design"]["moving_target"]["modes"] = "three"
    with pytest.raises(InputError, match=r"design.moving_target.modes: expected a number of modes kappa or a list"):
        parse_plant_text(_text(doc))
    doc["design"]["moving_target"]["modes"] = 1
    with pytest.raises(InputError, match=r"design.moving_target.modes: expected a value >= 2"):
        parse_plant_text(_text(doc))


def test_kappa_generates_modes_and_a_pole_region_is_enforced():
    doc = _doc()
    doc["design"]["moving_target"] = {"modes": 3, "switching": {"rule": "periodic", "dwell": 5}}
    pf = parse_plant_text(_text(doc))
    assert len(pf.design.moving_target.modes) == 3 and pf.design.moving_target.generated
    doc["design"]["moving_target"]["modes"] = [
        {"F": {"gain": np.zeros((3, 3)).tolist()}, "L": {"kalman": {}}, "max_radius": 0.3},
        {"F": {"gain": np.zeros((3, 3)).tolist()}, "L": {"kalman": {}}}]
    pf = parse_plant_text(_text(doc))
    from cpsdesign.synthesis.moving_target import design_moving_target
    p = pf.plant
    F = np.asarray(doc["design"]["state_feedback"]["gain"])
    L = kalman_predictor(p.A, p.C, p.Sigma_w, p.Sigma_nu).L
    # A has a pole at radius ~0.45 (designs/robotino.yaml), outside 0.3
    with pytest.raises(DesignError, match=r"modes\[0\] \(mode 0\): A \+ B F_i has a pole of radius .* outside max_radius 0.3"):
        design_moving_target(p.A, p.B, p.C, p.D, p.Sigma_w, p.Sigma_nu, F, L, pf.design.moving_target, p.dt)


def test_switching_sequences():
    # periodic: 0,0,1,1,2,2,0 for dwell 2; random: never the same mode twice in a row, reproducible by seed
    np.testing.assert_array_equal(SwitchingRule("periodic", 2, None).sequence(3, 7), [0, 0, 1, 1, 2, 2, 0])
    r = SwitchingRule("random", 4, "X")
    s = r.sequence(3, 400, seed=5)
    blocks = s[::4]
    assert np.all(blocks[1:] != blocks[:-1]) and set(blocks) == {0, 1, 2}
    np.testing.assert_array_equal(s, r.sequence(3, 400, seed=5))
    assert not np.array_equal(s, r.sequence(3, 400, seed=6))
