"""`cpsdesign schema`: the plant file's JSON Schema validates every plant file of designs/ and rejects
invalid ones where the plant-file reader does."""

from __future__ import annotations

import copy
import json

import pytest
from conftest import ROBOTINO_YAML, ROOT
from typer.testing import CliRunner

from cpsdesign.bundle.export import plant_json_schema
from cpsdesign.cli.app import EXIT_INVALID, app
from cpsdesign.errors import InputError
from cpsdesign.plantfile import yamlio
from cpsdesign.plantfile.read import parse_plant

jsonschema = pytest.importorskip("jsonschema")
runner = CliRunner()
PLANT_FILES = sorted((ROOT / "designs").glob("*.yaml"))


@pytest.fixture(scope="module", params=["Draft7Validator", "Draft202012Validator"])
def validator(request):
    """The declared draft-07 (what editors validate) and 2020-12 (pydantic's own dialect) agree."""
    schema = plant_json_schema()
    cls = getattr(jsonschema, request.param)
    cls.check_schema(schema)
    return cls(schema)


def test_declared_dialect_is_draft_07():
    assert jsonschema.validators.validator_for(plant_json_schema()) is jsonschema.Draft7Validator


@pytest.fixture()
def doc():
    return yamlio.load(ROBOTINO_YAML.read_text(encoding="utf-8"))


def _errors(validator, doc) -> list[str]:
    """Each violation as 'yaml.path: message'."""
    return [".".join(map(str, e.absolute_path)) + ": " + e.message for e in validator.iter_errors(doc)]


def test_designs_are_valid(validator):
    assert len(PLANT_FILES) >= 3
    for path in PLANT_FILES:
        assert _errors(validator, yamlio.load(path.read_text(encoding="utf-8"))) == [], path.name


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["plant"].__setitem__("Dt", 0.1), "plant"),                         # unknown key
    (lambda d: d["plant"].pop("dt"), "plant"),                                     # missing key
    (lambda d: d["plant"]["noise"]["measurement_cov"][0].__setitem__(0, "1e-4x"), "plant.noise.measurement_cov.0.0"),
    (lambda d: d["plant"].__setitem__("dt", -0.1), "plant.dt"),
    (lambda d: d["design"]["modes"]["nominal"].__setitem__("Q_r2", "synthesize"), "design.modes.nominal.Q_r2"),
    (lambda d: d["design"]["modes"]["nominal"].__setitem__("Q_r1", {"gain": [[1]], "diag": []}),
     "design.modes.nominal.Q_r1"),                                                # two forms at once
    (lambda d: d["design"]["switch_off"].__setitem__("convention", "mine"), "design.switch_off.convention"),
    (lambda d: d["design"]["switch_off"].__setitem__("s", 2.5), "design.switch_off.s"),
    (lambda d: d["design"]["modes"].__setitem__("bad name!", d["design"]["modes"]["nominal"]), "design.modes"),
])
def test_invalid_files_fail_the_schema_and_the_reader(validator, doc, edit, where):
    edit(doc)
    errors = _errors(validator, doc)
    assert errors and any(e.startswith(where + ":") for e in errors), errors
    with pytest.raises(InputError):
        parse_plant(copy.deepcopy(doc), "plant.yaml")


@pytest.mark.parametrize("form", ["synthesize", {"synthesize": {}}, {"synthesize": {"target_gamma": 0.5}}])
def test_both_spellings_of_synthesize(validator, doc, form):
    doc["design"]["modes"]["reconfigured"]["Q_uMC"] = form
    assert _errors(validator, doc) == []


def test_cli_prints_the_schema():
    res = runner.invoke(app, ["schema"])
    assert res.exit_code == 0, res.output
    schema = json.loads(res.stdout)
    assert schema == plant_json_schema() and schema["$schema"] == "http://json-schema.org/draft-07/schema#"
    assert set(schema["required"]) == {"name", "plant", "design"}
    assert runner.invoke(app, ["schema", "-o", "-"]).stdout == res.stdout


def test_cli_writes_the_schema_to_a_file(tmp_path):
    target = tmp_path / "plant.schema.json"
    target.write_text("old")
    refused = runner.invoke(app, ["schema", "-o", str(target)])
    assert refused.exit_code == EXIT_INVALID and "exists; pass --force" in refused.output
    assert target.read_text() == "old"
    res = runner.invoke(app, ["schema", "-o", str(target), "--force"])
    assert res.exit_code == 0 and "schema written to" in res.stdout
    assert json.loads(target.read_text()) == plant_json_schema()
    assert [p.name for p in tmp_path.iterdir()] == [target.name]  # no temporary file left
    quiet = runner.invoke(app, ["schema", "-o", str(target), "-q", "--force"])
    assert quiet.exit_code == 0 and quiet.output == ""
    assert runner.invoke(app, ["schema", "-o", str(tmp_path)]).exit_code == EXIT_INVALID  # a directory


def test_cli_schema_help_and_flags():
    text = " ".join(runner.invoke(app, ["schema", "--help"]).output.translate(
        {ord(c): " " for c in "│╭╮╰╯─"}).split())
    assert "[default: -]" in text and all(o in text for o in ("--quiet", "-q", "--verbose", "-v"))
    res = runner.invoke(app, ["schema", "-q", "-v"])
    assert res.exit_code == EXIT_INVALID and "exclude each other" in res.output
    verbose = runner.invoke(app, ["schema", "-v"])
    assert verbose.exit_code == 0 and "definitions" in verbose.stderr and json.loads(verbose.stdout)


@pytest.mark.parametrize("edit, where", [
    (lambda p: p.__setitem__("dt", 0.02), "plant"),                                  # dt with continuous
    (lambda p: p["noise"].__setitem__("process_cov", p["noise"].pop("process_intensity")), "plant.noise"),
    (lambda p: p["noise"]["process_intensity"][0].__setitem__(0, "5e-5x"), "plant.noise.process_intensity.0.0"),
    (lambda p: p.__setitem__("continuous", False), "plant.continuous"),
])
def test_continuous_plant_errors_are_inside_its_form(validator, edit, where):
    doc = yamlio.load((ROOT / "designs" / "cart_pendulum.yaml").read_text(encoding="utf-8"))
    assert doc["plant"]["continuous"] is True and _errors(validator, doc) == []
    edit(doc["plant"])
    errors = _errors(validator, doc)
    assert errors and any(e.startswith(where + ":") for e in errors), errors
    with pytest.raises(InputError):
        parse_plant(copy.deepcopy(doc), "plant.yaml")
