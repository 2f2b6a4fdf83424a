"""Shared fixtures: the paper's case study (``designs/robotino.yaml``) as plain objects."""

from __future__ import annotations

from cpsdesign.threads import single_blas_thread

single_blas_thread()  # as the console script runs; before numpy loads (docs/decisions.md)

from pathlib import Path  # noqa: E402
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from cpsdesign.lti.factorization import coprime_factors
from cpsdesign.lti.systems import block_diag, siso_tf_to_ss, static_gain
from cpsdesign.synthesis.kalman import kalman_predictor

ROOT = Path(__file__).resolve().parents[1]
ROBOTINO_YAML = ROOT / "designs" / "robotino.yaml"


def _lti(spec, dt):
    if "gain" in spec:
        return static_gain(spec["gain"], dt)
    return block_diag([siso_tf_to_ss(e["num"], e["den"], dt) for e in spec["diag"]])


def _robotino() -> SimpleNamespace:
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    p, d = doc["plant"], doc["design"]
    dt = float(p["dt"])
    A, B, C, D = (np.array(p[k], float) for k in "ABCD")
    Sigma_w = np.array(p["noise"]["process_cov"], float)
    Sigma_nu = np.array(p["noise"]["measurement_cov"], float)
    F = np.array(d["state_feedback"]["gain"], float)
    kp = kalman_predictor(A, C, Sigma_w, Sigma_nu)
    modes = {
        name: {q: _lti(spec, dt) for q, spec in mode.items() if spec != "synthesize"}
        for name, mode in d["modes"].items()
    }
    return SimpleNamespace(
        A=A, B=B, C=C, D=D, dt=dt, Sigma_w=Sigma_w, Sigma_nu=Sigma_nu, F=F,
        L=kp.L, Sigma_ry=kp.Sigma_ry, factors=coprime_factors(A, B, C, D, F, kp.L, dt),
        modes=modes, Psi=_lti(d["stealthy"]["Psi"], dt), far=float(d["far"]),
        switch_off=d["switch_off"],
        # The paper's published feedforward (section "An experimental study").
        T=np.array([[-4257.4943, 2463.2315, 662.2074],
                    [10.9463, -4940.2157, 664.6608],
                    [4284.4037, 2462.1782, 663.4313]]),
    )


def edited(design, edit):
    """``design`` with its bundle document changed by ``edit(doc)`` (a tampered bundle, in memory)."""
    import copy

    from cpsdesign.bundle import io as bundle
    from cpsdesign.bundle.schema import BundleDoc

    doc = copy.deepcopy(bundle.to_document(design))
    edit(doc)
    return bundle.from_document(BundleDoc.model_validate(doc))


@pytest.fixture(scope="session")
def robotino_design():
    """A fresh design of ``designs/robotino.yaml`` (:class:`cpsdesign.synthesis.pipeline.Design`)."""
    from cpsdesign.plantfile.read import load_plant
    from cpsdesign.synthesis.pipeline import design

    return design(load_plant(ROBOTINO_YAML))


@pytest.fixture(scope="session")
def robotino_bundle(robotino_design, tmp_path_factory) -> Path:
    """The bundle directory of :func:`robotino_design` (written once a session; do not modify it)."""
    from cpsdesign.bundle import io as bundle

    return bundle.write(robotino_design, tmp_path_factory.mktemp("robotino") / "bundle")


@pytest.fixture(scope="session")
def robotino() -> SimpleNamespace:
    """The robotino case study: matrices, F, Kalman L and Sigma_ry, coprime factors, given Q's.

    Attributes: ``A, B, C, D, dt, Sigma_w, Sigma_nu, F, L, Sigma_ry, factors`` (a
    :class:`cpsdesign.lti.factorization.CoprimeFactors`), ``modes`` (``{"nominal": {"Q_r1",
    "Q_r2", "Q_uMC"}, "reconfigured": {"Q_r2", "Q_uMC"}}`` as ``StateSpace``), ``Psi``,
    ``far``, ``switch_off`` (the YAML dict) and ``T`` (the paper's feedforward).
    """
    return _robotino()


@pytest.fixture(scope="module")
def clients():
    """In-process Dask clusters of 1 and 2 worker threads (the sweep tests' determinism checks)."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as c1, \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as c2, \
            Client(c1, set_as_default=False) as one, Client(c2, set_as_default=False) as two:
        yield one, two
