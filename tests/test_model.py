"""Plant YAML validation: every malformed input is reported with its YAML path."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import ROBOTINO_YAML

from cpsdesign.errors import InputError
from cpsdesign.plantfile.read import Synthesize, load_plant, parse_plant


@pytest.fixture()
def doc():
    return yaml.safe_load(ROBOTINO_YAML.read_text())


def _problems(doc) -> list[str]:
    with pytest.raises(InputError) as info:
        parse_plant(doc, "plant.yaml")
    return [str(p) for p in info.value.problems]


def _one(doc, match: str) -> str:
    lines = _problems(doc)
    assert any(__import__("re").search(match, line) for line in lines), lines
    return "\n".join(lines)


def test_robotino_loads():
    pf = load_plant(ROBOTINO_YAML)
    p = pf.plant
    assert (p.n_x, p.n_u, p.n_y, p.n_f) == (3, 3, 3, 1)
    assert isinstance(pf.design.modes["reconfigured"].Q_r1, Synthesize)
    # Q_r2 of the nominal mode: -0.15 (z + 0.4)/(z + 0.1) on channel 1 (paper, eq-qumc block).
    Q = pf.design.modes["nominal"].Q_r2
    z = 1.7
    G = Q.C @ np.linalg.solve(z * np.eye(Q.nstates) - Q.A, Q.B) + Q.D
    assert G[0, 0] == pytest.approx(-0.15 * (z + 0.4) / (z + 0.1), rel=1e-12)
    assert pf.design.switch_off.convention == "paper"


def test_dimensions_disagree_names_both(doc):
    doc["plant"]["B"] = [[1, 2], [3, 4]]
    _one(doc, r"^plant\.B: expected 3 row\(s\) \(rows of plant\.A\); found 2 row\(s\)")


def test_non_square_A(doc):
    doc["plant"]["A"] = [[1, 2, 3], [3, 4, 5]]
    _one(doc, r"^plant\.A: expected a square matrix; found a 2x3 matrix")


def test_ragged_matrix(doc):
    doc["plant"]["A"][1] = [0.1, 0.2]
    _one(doc, r"^plant\.A: expected rows of equal length")


@pytest.mark.parametrize("value, found", [("abc", "the string 'abc'"), (True, "the boolean True")])
def test_non_numeric_entry(doc, value, found):
    doc["plant"]["C"][1][2] = value
    _one(doc, rf"^plant\.C\[1\]\[2\]: expected a number; found {found}")


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_entry(doc, value):
    doc["plant"]["A"][0][0] = value
    _one(doc, r"^plant\.A\[0\]\[0\]: expected a finite number")


@pytest.mark.parametrize("dt", [0, -0.1, 1e-10])
def test_dt_not_positive_or_below_the_limit(doc, dt):
    doc["plant"]["dt"] = dt
    _one(doc, r"^plant\.dt: expected a value >= 1e-09")


def test_unknown_key_says_which_and_where(doc):
    doc["design"]["modes"]["nominal"]["Q_r2"]["diag"][1]["gain"] = 3
    _one(doc, r"^design\.modes\.nominal\.Q_r2\.diag\[1\]: expected only the keys num, den; found unknown key 'gain'")


def test_unknown_top_level_key(doc):
    doc["plants"] = {}
    _one(doc, r"^<document>: expected only the keys name, plant, design, scenarios, report; found unknown key 'plants'")


def test_missing_key(doc):
    del doc["plant"]["noise"]["measurement_cov"]
    _one(doc, r"^plant\.noise: expected key 'measurement_cov'; found it is missing")


def test_covariance_not_symmetric(doc):
    doc["plant"]["noise"]["process_cov"][0][1] = 1e-6
    _one(doc, r"^plant\.noise\.process_cov: expected a symmetric matrix")


def test_measurement_cov_not_definite(doc):
    doc["plant"]["noise"]["measurement_cov"][2][2] = 0.0
    _one(doc, r"^plant\.noise\.measurement_cov: expected a positive definite matrix; found smallest eigenvalue 0")


def test_process_cov_not_semidefinite(doc):
    doc["plant"]["noise"]["process_cov"][1][1] = -1e-3
    _one(doc, r"^plant\.noise\.process_cov: expected a positive semidefinite matrix; found smallest eigenvalue -0\.001")


def test_process_cov_semidefinite_is_allowed(doc):
    doc["plant"]["noise"]["process_cov"][1][1] = 0.0
    parse_plant(doc)


def test_improper_transfer_function(doc):
    doc["design"]["modes"]["nominal"]["Q_r1"]["diag"][2] = {"num": [1, 0, 0], "den": [1, -0.1]}
    _one(doc, r"^design\.modes\.nominal\.Q_r1\.diag\[2\]: expected a proper transfer function.*found degree 2 over degree 1")


def test_leading_zero_numerator_is_proper(doc):
    doc["design"]["modes"]["nominal"]["Q_r1"]["diag"][2] = {"num": [0, 0, 1], "den": [1, -0.1]}
    parse_plant(doc)


def test_zero_leading_denominator(doc):
    doc["design"]["modes"]["nominal"]["Q_r2"]["diag"][1]["den"] = [0, 1, 0.1]
    _one(doc, r"^design\.modes\.nominal\.Q_r2\.diag\[1\]\.den: expected a non-zero leading coefficient")


def test_unstable_Q(doc):
    doc["design"]["modes"]["nominal"]["Q_uMC"]["diag"][0]["den"] = [1, -1.0]
    _one(doc, r"^design\.modes\.nominal\.Q_uMC: expected a stable system in RH_inf .*found a pole of modulus 1$")


@pytest.mark.parametrize("q, shape", [("Q_r1", "3x3"), ("Q_r2", "3x3"), ("Q_uMC", "3x3")])
def test_Q_wrong_size(doc, q, shape):
    doc["design"]["modes"]["nominal"][q] = {"gain": [[1, 0], [0, 1]]}
    _one(doc, rf"^design\.modes\.nominal\.{q}: expected a {shape} system \({q} .*\); found a 2x2 system")


def test_ss_parameter_dimensions(doc):
    doc["design"]["modes"]["nominal"]["Q_r1"] = {
        "ss": {"A": [[0.5]], "B": [[1, 0, 0]], "C": [[1], [0]], "D": [[0, 0, 0]] * 3}}
    _one(doc, r"^design\.modes\.nominal\.Q_r1\.ss\.C: expected 3 row\(s\) \(rows of ss\.D\)")


def test_lti_form_must_be_one_of(doc):
    doc["design"]["modes"]["nominal"]["Q_r2"] = "synthesize"
    _one(doc, r"^design\.modes\.nominal\.Q_r2: expected exactly one of \{gain")


def test_not_detectable(doc):
    # Mode 1.2 of A is unstable and invisible from C.
    doc["plant"]["A"] = [[1.2, 0, 0], [0, 0.5, 0], [0, 0, 0.1]]
    doc["plant"]["C"] = [[0, 1, 0], [0, 0, 1], [0, 1, 1]]
    doc["design"]["state_feedback"] = {"lqr": {"Q": np.eye(3).tolist(), "R": np.eye(3).tolist()}}
    _one(doc, r"^plant: expected \(A, C\) detectable.*found undetectable modes 1\.2")


def test_not_stabilizable_with_lqr(doc):
    doc["plant"]["A"] = [[1.5, 0, 0], [0, 0.5, 0], [0, 0, 0.1]]
    doc["plant"]["B"] = [[0, 0, 0], [1, 0, 0], [0, 1, 1]]
    doc["design"]["state_feedback"] = {"lqr": {"Q": np.eye(3).tolist(), "R": np.eye(3).tolist()}}
    _one(doc, r"^plant: expected \(A, B\) stabilizable.*found uncontrollable modes 1\.5")


def test_given_F_not_stabilizing(doc):
    doc["design"]["state_feedback"] = {"gain": (1e5 * np.eye(3)).tolist()}
    _one(doc, r"^design\.state_feedback\.gain: expected F with A \+ B F Schur; found spectral radius")


@pytest.mark.parametrize("far", [0, 1, 1.5, -0.01])
def test_far_outside_unit_interval(doc, far):
    doc["design"]["far"] = far
    _one(doc, r"^design\.far: expected a value [<>] [01]")


def test_every_problem_is_reported(doc):
    doc["plant"]["dt"] = -1
    doc["design"]["far"] = 2
    doc["extra"] = 1
    lines = _problems(doc)
    assert len(lines) == 3, lines


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_plant(tmp_path / "nope.yaml")


def test_yaml_syntax_error_has_line_and_column(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: x\nplant:\n  dt: [0.1\n  A: 1\n")
    with pytest.raises(InputError, match=r"expected valid YAML; found .* at line \d+, column \d+"):
        load_plant(f)


def test_document_not_a_mapping(tmp_path):
    f = tmp_path / "list.yaml"
    f.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="expected a mapping with keys name, plant, design"):
        load_plant(f)


def test_nominal_mode_required(doc):
    doc["design"]["modes"] = {"other": doc["design"]["modes"]["nominal"]}
    _one(doc, r"^design\.modes: expected key 'nominal'")


def test_synthesize_options(doc):
    doc["design"]["modes"]["reconfigured"]["Q_uMC"] = {"synthesize": {"target_gamma": 0.01}}
    pf = parse_plant(doc)
    assert pf.design.modes["reconfigured"].Q_uMC == Synthesize(0.01)


def test_psi_size(doc):
    doc["design"]["stealthy"]["Psi"] = {"gain": np.eye(3).tolist()}
    _one(doc, r"^design\.stealthy\.Psi: expected a 3x6 system")


# --------------------------------------------------------------------------- numbers (YAML 1.2 core schema)

SIGMA_NU_LINE = "measurement_cov: [[1.0e-4, 0, 0], [0, 1.0e-4, 0], [0, 0, 1.0e-4]]"


@pytest.mark.parametrize("spelling, value", [
    ("1e-4", 1e-4), ("1E-4", 1e-4), ("-.5e3", -500.0), ("+2.", 2.0), ("6.02e+23", 6.02e23),
    ("+.5", 0.5), ("2.e3", 2000.0), ("1.5E+3", 1500.0), ("0.", 0.0), (".5", 0.5),
    ("010", 10), ("0o17", 15), ("0x1F", 31), ("-7", -7),
])
def test_every_yaml12_number_spelling_is_a_number(spelling, value):
    from cpsdesign.plantfile import yamlio

    got = yamlio.load(f"x: {spelling}")["x"]
    assert type(got) is type(value) and got == value


@pytest.mark.parametrize("spelling", ["1_000.5", "1:30", "1,5", "1e", "e3", "."])
def test_non_yaml12_numbers_stay_strings(spelling):
    from cpsdesign.plantfile import yamlio

    assert yamlio.load(f"x: {spelling}")["x"] == spelling


def test_the_global_safe_loader_is_not_changed():
    from cpsdesign.plantfile import yamlio  # noqa: F401 -- importing it must not touch yaml.SafeLoader

    assert yaml.safe_load("x: 1e-4")["x"] == "1e-4"


@pytest.mark.parametrize("spelling", ["1e-4", "1E-4", "+1.e-4", "0.1e-3", "100e-6"])
def test_plant_file_reads_exponent_spellings(spelling):
    from cpsdesign.plantfile.read import parse_plant_text

    text = ROBOTINO_YAML.read_text()
    assert SIGMA_NU_LINE in text
    text = text.replace(SIGMA_NU_LINE, f"measurement_cov: [[{spelling}, 0, 0], [0, {spelling}, 0], "
                                      f"[0, 0, {spelling}]]")
    pf = parse_plant_text(text, "plant.yaml")
    np.testing.assert_allclose(pf.plant.Sigma_nu, 1e-4 * np.eye(3), rtol=1e-15)


@pytest.mark.parametrize("spelling, match", [
    ("abc", r"plant\.noise\.measurement_cov\[0\]\[0\]: expected a number; found the string 'abc'"),
    ("1_000.5", r"plant\.noise\.measurement_cov\[0\]\[0\]: expected a number; found the string '1_000.5'"),
    (".inf", r"plant\.noise\.measurement_cov\[0\]\[0\]: expected a finite number; found inf"),
    ("-.Inf", r"plant\.noise\.measurement_cov\[0\]\[0\]: expected a finite number; found -inf"),
    (".nan", r"plant\.noise\.measurement_cov\[0\]\[0\]: expected a finite number; found nan"),
])
def test_plant_file_rejects_non_numbers_by_path(spelling, match):
    from cpsdesign.plantfile.read import parse_plant_text

    text = ROBOTINO_YAML.read_text().replace(SIGMA_NU_LINE, f"measurement_cov: [[{spelling}, 0, 0], "
                                             "[0, 1.0e-4, 0], [0, 0, 1.0e-4]]")
    with pytest.raises(InputError, match=match):
        parse_plant_text(text, "plant.yaml")


def test_dumped_plant_text_reads_back_number_like_strings(doc):
    """A plant given as data is stored as YAML text; a string that YAML 1.2 reads as a number is quoted."""
    from cpsdesign.plantfile.read import parse_plant_text

    doc["name"] = "1e-4"
    pf = parse_plant(doc)
    assert parse_plant_text(pf.text).plant.name == "1e-4"


def test_plant_G_has_every_input_and_output_named():
    # Expected: G(z) = C (zI - A)^-1 B + D evaluated directly with numpy at z = 0.5 + 0.5j.
    from conftest import ROOT

    from cpsdesign.plantfile.read import load_plant

    p = load_plant(ROOT / "designs" / "robotino.yaml").plant
    G = p.G
    assert G.input_labels == [f"u[{i}]" for i in range(p.n_u)]
    assert G.output_labels == [f"y[{i}]" for i in range(p.n_y)]
    z = 0.5 + 0.5j
    direct = p.C @ np.linalg.solve(z * np.eye(p.n_x) - p.A, p.B) + p.D
    np.testing.assert_allclose(G(z), direct, rtol=1e-12)
