"""docs/ci.md runs as written: its GitHub Actions workflow's steps and its pre-commit hook script.

Each ``run:`` step and the hook are run by bash in a scratch directory that holds ``designs`` (a
link to the checkout's), with ``cpsdesign`` as a shell function calling this interpreter's
``python -m cpsdesign.cli.app`` (the console script need not be on PATH). The committed goldens may
differ from a fresh design while a design change is in progress, so the tests check the output
made for a CI log, not the verdict: plain lines or workflow commands only, a summary line, and an
exit code that says what the output says.
"""

from __future__ import annotations

import re
import subprocess
import sys
from xml.etree import ElementTree as ET

import pytest
import yaml
from conftest import ROOT

CI_MD = ROOT / "docs" / "ci.md"
SHIM = f'cpsdesign() {{ "{sys.executable}" -m cpsdesign.cli.app "$@"; }}\n'
PLANT = "robotino"

VERIFY_SUMMARY = re.compile(r"(\d+) passed, (\d+) failed in \d+\.\d s$")
DIFF_SUMMARY = re.compile(r"(\d+) items agree, (\d+) differ in \d+\.\d s")


def fenced(text: str, lang: str) -> list[str]:
    """The contents of the fenced blocks of ``lang`` in a Markdown text, in order."""
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.S | re.M)


def _workflow() -> dict:
    docs = [yaml.safe_load(block) for block in fenced(CI_MD.read_text(encoding="utf-8"), "yaml")]
    return next(d for d in docs if isinstance(d, dict) and "jobs" in d)


def _hook() -> str:
    return next(b for b in fenced(CI_MD.read_text(encoding="utf-8"), "sh") if "cpsdesign synth" in b)


def _bash(script: str, cwd, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-e", "-c", SHIM + script, "ci-step", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def _scratch(tmp_path):
    (tmp_path / "designs").symlink_to(ROOT / "designs")
    return tmp_path


def _check_plain(proc: subprocess.CompletedProcess, github: bool) -> None:
    """Output for a log: no tables; workflow commands (github) or lines with a summary; the exit code
    is 0 exactly when the output reports no failure."""
    out = proc.stdout
    assert not set("│┃━─╭╰\r") & set(out + proc.stderr), out
    lines = out.splitlines()
    if github:
        assert lines and all(line.startswith(("::error ", "::notice ")) for line in lines), out
        assert lines[-1].startswith("::notice ")
        failed = sum(line.startswith("::error ") for line in lines)
        assert (proc.returncode == 0) == (failed == 0), (proc.returncode, out)
    else:
        summary = next(m for m in map(lambda x: VERIFY_SUMMARY.search(x) or DIFF_SUMMARY.search(x), lines[::-1]) if m)
        assert (proc.returncode == 0) == (summary.group(2) == "0"), (proc.returncode, out)


def test_the_workflow_is_a_github_actions_workflow():
    wf = _workflow()
    job = next(iter(wf["jobs"].values()))
    assert PLANT in job["strategy"]["matrix"]["plant"]
    runs = [s["run"] for s in job["steps"] if "run" in s]
    assert any("pip install" in r for r in runs)
    assert [r.split()[1] for r in runs if r.startswith("cpsdesign ")] == ["synth", "diff", "verify"]
    assert all("--format github" in r for r in runs if r.startswith(("cpsdesign diff", "cpsdesign verify")))
    upload = next(s for s in job["steps"] if s.get("uses", "").startswith("actions/upload-artifact"))
    assert upload["if"] == "${{ always() }}" and "junit" in next(r for r in runs if "verify" in r)


def _run_workflow(tmp_path, *, quick: bool) -> None:
    job = next(iter(_workflow()["jobs"].values()))
    cwd = _scratch(tmp_path)
    steps = [s["run"].replace("${{ matrix.plant }}", PLANT) for s in job["steps"]
             if "run" in s and "pip install" not in s["run"]]
    for run in steps:
        if quick and run.startswith("cpsdesign verify"):
            run += " --scenarios none"
        proc = _bash(run, cwd)
        if run.startswith("cpsdesign synth"):
            assert proc.returncode == 0, proc.stderr
            assert proc.stdout.splitlines()[-1].startswith("robotino-follower: bundle written to out/robotino in ")
        else:
            _check_plain(proc, github=True)
    upload = next(s for s in job["steps"] if s.get("uses", "").startswith("actions/upload-artifact"))
    pattern = upload["with"]["path"].replace("${{ matrix.plant }}", PLANT)
    uploaded = sorted(p.name for p in cwd.glob(pattern))
    assert uploaded == [f"{PLANT}.diff.json", f"{PLANT}.junit.xml"]
    assert ET.parse(cwd / "out" / f"{PLANT}.junit.xml").getroot().tag == "testsuite"


def test_workflow_steps_run_structural_claims_only(tmp_path):
    _run_workflow(tmp_path, quick=True)


@pytest.mark.slow
def test_workflow_steps_run_as_written(tmp_path):
    _run_workflow(tmp_path, quick=False)


def test_pre_commit_hook_script_runs(tmp_path):
    cwd = _scratch(tmp_path)
    proc = _bash(_hook(), cwd, f"designs/{PLANT}.yaml")
    _check_plain(proc, github=False)
    lines = proc.stdout.splitlines()
    # The hook stops at the first failure: diff's summary, then (if it agreed) verify's.
    diff = next(i for i, line in enumerate(lines) if DIFF_SUMMARY.search(line))
    if proc.returncode == 0:
        assert VERIFY_SUMMARY.search(lines[-1]) and len(lines) <= 30, proc.stdout
    else:
        assert lines[-1] == lines[diff] or VERIFY_SUMMARY.search(lines[-1])


def test_pre_commit_config_runs_the_hook_script():
    docs = [yaml.safe_load(b) for b in fenced(CI_MD.read_text(encoding="utf-8"), "yaml")]
    config = next(d for d in docs if isinstance(d, dict) and "repos" in d)
    hook = config["repos"][0]["hooks"][0]
    assert config["repos"][0]["repo"] == "local" and hook["language"] == "system"
    assert hook["entry"] == "scripts/cpsdesign-check" and "scripts/cpsdesign-check" in CI_MD.read_text()
    assert re.search(hook["files"], f"designs/{PLANT}.yaml") and not re.search(hook["files"], "designs/golden/x/bundle.json")
