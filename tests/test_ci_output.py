"""Output made for CI logs (issue 21, item 6): plain lines when stdout is not a terminal, --format
table|plain|json|junit|github for verify and diff, progress as lines on a stderr that is not a terminal.

CliRunner's standard output and error are not terminals, so every command here runs in plain mode
unless --format says otherwise.
"""

from __future__ import annotations

import json
import re
import shutil
from xml.etree import ElementTree as ET

import pytest
from typer.testing import CliRunner

from cpsdesign.cli import ci
from cpsdesign.cli.app import EXIT_CLAIM_FAILED, EXIT_INVALID, app

runner = CliRunner()

VERIFY_SUMMARY = re.compile(r"^(\d+) passed, (\d+) failed in \d+\.\d s$")
DIFF_SUMMARY = re.compile(r"^(\d+) items agree, (\d+) differ in \d+\.\d s$")
#: What a CI log must not show: rich's box drawing and redrawn lines.
TABLE_CHARS = set("│┃┏┓┗┛━─┌┐└┘╭╮╰╯\r")


def _plain(text: str) -> list[str]:
    assert not TABLE_CHARS & set(text), text
    return text.splitlines()


@pytest.fixture(scope="module")
def tampered(robotino_bundle, tmp_path_factory):
    """The fresh robotino bundle with its fault threshold changed (manifest left as written)."""
    copy = tmp_path_factory.mktemp("tampered") / "bundle"
    shutil.copytree(robotino_bundle, copy)
    doc = json.loads((copy / "bundle.json").read_text())
    doc["detectors"]["fault"]["threshold"] = 5.0
    (copy / "bundle.json").write_text(json.dumps(doc))
    return copy


# --------------------------------------------------------------------------- verify


def test_verify_of_a_passing_bundle_prints_at_most_15_plain_lines(robotino_bundle):
    res = runner.invoke(app, ["verify", str(robotino_bundle), "--scenarios", "none"])
    assert res.exit_code == 0, res.output
    lines = _plain(res.stdout)
    assert len(lines) <= 15, res.stdout
    passed, failed = map(int, VERIFY_SUMMARY.match(lines[-1]).groups())
    assert failed == 0 and passed > 50
    assert not any(line.startswith("FAILED") for line in lines)
    # Progress went to stderr, one plain line a stage.
    progress = _plain(res.stderr)
    assert progress and all(line.startswith("verifying: ") for line in progress)
    assert len(progress) == len(set(progress))


def test_verify_plain_prints_each_failed_claim_with_its_comparison(tampered):
    res = runner.invoke(app, ["verify", str(tampered), "--scenarios", "none", "--json", "-"])
    assert res.exit_code == EXIT_CLAIM_FAILED
    failed = {c["id"]: c for c in json.loads(res.stdout)["claims"] if not c["passed"]}
    assert {"integrity.manifest", "threshold.fault"} <= set(failed)

    res = runner.invoke(app, ["verify", str(tampered), "--scenarios", "none"])
    assert res.exit_code == EXIT_CLAIM_FAILED
    lines = _plain(res.stdout)
    shown = [line for line in lines if line.startswith("FAILED ")]
    assert [line.split()[1] for line in shown] == list(failed)
    line = next(x for x in shown if x.startswith("FAILED threshold.fault "))
    c = failed["threshold.fault"]
    assert line.endswith(f": {c['value']:.6g} {c['relation']} {c['bound']:.6g}"), line
    assert VERIFY_SUMMARY.match(lines[-1]).group(2) == str(len(failed))


def test_verify_quiet_plain_prints_only_failures(robotino_bundle, tampered):
    ok = runner.invoke(app, ["verify", str(robotino_bundle), "--scenarios", "none", "-q"])
    assert ok.exit_code == 0 and ok.output == ""
    bad = runner.invoke(app, ["verify", str(tampered), "--scenarios", "none", "-q"])
    assert bad.exit_code == EXIT_CLAIM_FAILED
    assert all(line.startswith("FAILED ") for line in _plain(bad.stdout))
    assert VERIFY_SUMMARY.match(bad.stderr.splitlines()[-1])


def test_verify_verbose_plain_prints_every_claim(robotino_bundle):
    res = runner.invoke(app, ["verify", str(robotino_bundle), "--scenarios", "none", "-v"])
    assert res.exit_code == 0
    lines = _plain(res.stdout)
    passed = int(VERIFY_SUMMARY.match(lines[-1]).group(1))
    assert sum(line.startswith("passed ") for line in lines) == passed


def test_verify_format_github(robotino_bundle, tampered):
    bad = runner.invoke(app, ["verify", str(tampered), "--scenarios", "none", "--format", "github"])
    assert bad.exit_code == EXIT_CLAIM_FAILED
    lines = _plain(bad.stdout)
    errors = [line for line in lines if line.startswith("::error title=cpsdesign verify%3A ")]
    assert len(errors) == len(lines) - 1 >= 2
    assert any(line.startswith("::error title=cpsdesign verify%3A threshold.fault::") for line in errors)
    assert lines[-1].startswith("::notice title=cpsdesign verify::")
    summary = lines[-1].split("::", 2)[2].rsplit(": ", 1)[1]
    assert VERIFY_SUMMARY.match(summary).group(2) == str(len(errors))
    ok = runner.invoke(app, ["verify", str(robotino_bundle), "--scenarios", "none", "--format", "github"])
    assert ok.exit_code == 0 and len(_plain(ok.stdout)) == 1 and ok.stdout.startswith("::notice ")


def test_verify_format_table_forces_the_table(robotino_bundle):
    res = runner.invoke(app, ["verify", str(robotino_bundle), "--scenarios", "none", "--format", "table"])
    assert res.exit_code == 0 and "│" in res.stdout and "claims passed" in res.stdout


@pytest.mark.parametrize("fmt", ["json", "junit"])
def test_verify_format_json_and_junit_write_the_report_to_stdout(robotino_bundle, tmp_path, fmt):
    junit_file = tmp_path / "claims.xml"
    res = runner.invoke(app, ["verify", str(robotino_bundle), "--scenarios", "none", "--format", fmt,
                              "--junit", str(junit_file)])
    assert res.exit_code == 0, res.output
    if fmt == "json":
        assert json.loads(res.stdout)["passed"] is True
    else:
        assert ET.fromstring(res.stdout).get("failures") == "0"
    assert ET.parse(junit_file).getroot().get("failures") == "0"  # --junit FILE still writes its file
    assert VERIFY_SUMMARY.match(res.stderr.splitlines()[-1])  # the people's line went to stderr


def test_verify_refuses_two_reports_on_stdout(robotino_bundle):
    res = runner.invoke(app, ["verify", str(robotino_bundle), "--format", "json", "--junit", "-"])
    assert res.exit_code == EXIT_INVALID and "standard output" in res.output


# --------------------------------------------------------------------------- diff


def test_diff_of_a_bundle_with_itself_prints_at_most_15_plain_lines(robotino_bundle):
    res = runner.invoke(app, ["diff", str(robotino_bundle), str(robotino_bundle)])
    assert res.exit_code == 0, res.output
    lines = _plain(res.stdout)
    assert len(lines) <= 15, res.stdout
    agree, differ = map(int, DIFF_SUMMARY.match(lines[-1]).groups())
    assert differ == 0 and agree > 100


def test_diff_plain_and_github_print_each_differing_item(robotino_bundle, tampered, tmp_path):
    res = runner.invoke(app, ["diff", str(robotino_bundle), str(tampered), "--json", str(tmp_path / "d.json")])
    assert res.exit_code == EXIT_CLAIM_FAILED
    lines = _plain(res.stdout)
    doc = json.loads((tmp_path / "d.json").read_text())
    moved = [d for d in doc["items"] if not d["within"]]
    assert doc["agree"] is False and len(moved) == 1 and moved[0]["path"].endswith(".threshold")
    d = moved[0]
    assert d["b"] == "5" and lines[1:-1] == [
        f"DIFFERS {d['path']} ({d['kind']}): a {d['a']}; b 5; change {d['change']:.3g} > tolerance "
        f"{d['tolerance']:.3g}" + (f" ({d['basis']})" if d.get("basis") else "")]
    assert DIFF_SUMMARY.match(lines[-1]).groups() == (str(len(doc["items"]) - 1), "1")

    gh = runner.invoke(app, ["diff", str(robotino_bundle), str(tampered), "--format", "github"])
    assert gh.exit_code == EXIT_CLAIM_FAILED
    lines = _plain(gh.stdout)
    assert lines[0].startswith(f"::error title=cpsdesign diff%3A {d['path']}::a {d['a']}; b 5; change ")
    assert lines[-1].startswith("::notice title=cpsdesign diff::") and len(lines) == 2


@pytest.mark.parametrize("fmt", ["json", "junit"])
def test_diff_format_json_and_junit(robotino_bundle, tampered, fmt):
    res = runner.invoke(app, ["diff", str(robotino_bundle), str(tampered), "--format", fmt])
    assert res.exit_code == EXIT_CLAIM_FAILED
    if fmt == "json":
        doc = json.loads(res.stdout)
        assert doc["a"] == str(robotino_bundle) and sum(not d["within"] for d in doc["items"]) == 1
    else:
        suite = ET.fromstring(res.stdout)
        assert suite.get("failures") == "1"
        failed = [c.get("name") for c in suite.iter("testcase") if c.find("failure") is not None]
        assert len(failed) == 1 and failed[0].endswith(".threshold")


def test_diff_format_table_and_conflicting_stdout(robotino_bundle):
    res = runner.invoke(app, ["diff", str(robotino_bundle), str(robotino_bundle), "--format", "table", "--all"])
    assert res.exit_code == 0 and "│" in res.stdout and "bundles agree" in res.stdout
    res = runner.invoke(app, ["diff", str(robotino_bundle), str(robotino_bundle), "--format", "json", "--json", "-"])
    assert res.exit_code == EXIT_INVALID and "standard output" in res.output


# --------------------------------------------------------------------------- synth and helpers


def test_synth_prints_plain_lines_and_progress_lines(tmp_path):
    from conftest import ROBOTINO_YAML

    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    lines = _plain(res.stdout)
    assert re.match(r"^robotino-follower: bundle written to .* in \d+\.\d s$", lines[-1]), lines[-1]
    assert all(": " in line for line in lines)
    progress = _plain(res.stderr)
    assert progress and all(line.startswith("designing: ") for line in progress)


def test_workflow_commands_escape_data_and_properties():
    assert ci.workflow_command("error", "50% of\nit", title="a: b, c") == "::error title=a%3A b%2C c::50%25 of%0Ait"
    assert ci.workflow_command("notice", "ok") == "::notice::ok"


def test_progress_lines_say_each_stage_once_and_each_tenth():
    said: list[str] = []
    p = ci.ProgressLines("verifying", said.append)
    for message, fraction in [("a", None), ("a", None), ("mc", 0.0), ("mc", 0.05), ("mc", 0.12), ("b", 0.13),
                              ("mc", 0.14), ("mc", 0.21)]:
        p(message, fraction)
    assert said == ["verifying: a", "verifying: mc (0%)", "verifying: mc (12%)", "verifying: b (13%)",
                    "verifying: mc (21%)"]
