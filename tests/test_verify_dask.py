"""verify's Monte Carlo on Dask (--scheduler/--workers) and the rare-event false-alarm layout (--far-samples)."""

from __future__ import annotations

import pytest
import yaml
from conftest import ROBOTINO_YAML
from distributed import Client, LocalCluster
from typer.testing import CliRunner

from cpsdesign.cli.app import EXIT_INVALID, app
from cpsdesign.errors import SimulationError
from cpsdesign.plantfile.read import parse_plant
from cpsdesign.synthesis.pipeline import design
from cpsdesign.verification.montecarlo import monte_carlo_claims
from cpsdesign.verification.montecarlo.far import FAR_MIN_SAMPLES, FAR_RUN_SAMPLES, far_layout
from cpsdesign.verification.pipeline import verify


@pytest.fixture(scope="module")
def nominal():
    """The robotino design with its nominal mode only and no stealthy detectors."""
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    del doc["design"]["modes"]["reconfigured"]
    for key in ("scenarios", "report"):
        del doc[key]
    del doc["design"]["stealthy"]
    return design(parse_plant(doc))


def test_far_layout():
    # The default: FAR_MIN_SAMPLES over the arm's runs (what verify always did).
    assert far_layout(100, None) == (100, FAR_MIN_SAMPLES // 100)
    assert far_layout(7, None) == (7, -(-FAR_MIN_SAMPLES // 7))
    # More samples: runs are added so that none is longer than FAR_RUN_SAMPLES.
    assert far_layout(100, 10 ** 7) == (10 ** 7 // FAR_RUN_SAMPLES, FAR_RUN_SAMPLES)
    runs, per_run = far_layout(1, 25_000)
    assert runs * per_run >= 25_000 and per_run <= FAR_RUN_SAMPLES and runs == 3


def _counts(claims):
    return [(c.id, c.k, c.n, c.p_value) for c in claims if c.statistical]


def test_batches_on_a_cluster_give_the_serial_claims(nominal):
    # 1.2e6 samples per detector: 120 runs of 10 000 samples, two batches (100 + 20 runs), two tasks.
    samples = 1_200_000
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster, set_as_default=False) as client:
        parallel = monte_carlo_claims(nominal, scenarios="far", far_samples=samples, seed=5,
                                      executor=client.get_executor(pure=False))
    serial = monte_carlo_claims(nominal, scenarios="far", far_samples=samples, seed=5)
    assert _counts(parallel) == _counts(serial)
    far = {c.id: c for c in serial}["far.attack.nominal"]
    assert far_layout(100, samples) == (120, 10_000) and far.n == samples
    # The measured rate is near the design's alpha = 0.01: 99.9 % binomial interval of 1.2e6 trials.
    assert far.p_value > 1e-3


def test_far_samples_must_be_positive(nominal):
    with pytest.raises(SimulationError, match="far_samples must be >= 1; found 0"):
        verify(nominal, scenarios="far", far_samples=0)


def test_cli_verify_options(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["verify", str(tmp_path), "--far-samples", "0"])
    assert res.exit_code == EXIT_INVALID and "--far-samples" in res.output
    res = runner.invoke(app, ["verify", str(tmp_path), "--scheduler", "tcp://x:1", "--workers", "2"])
    assert res.exit_code == EXIT_INVALID and "--workers" in res.output
