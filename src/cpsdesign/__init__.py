"""cpsdesign: resilient and fault-tolerant design of cyber-physical control loops.

Implements Li, Ding, Zhou, Zhong and Peng, "The system dynamics analysis, resilient
and fault-tolerant control for cyber-physical systems". Equations are cited by
their ``\\label`` in the paper's LaTeX source; where the paper is wrong, see
``docs/paper-errors.md``.

The public API::

    pf = load_plant("plant.yaml")          # validated plant file (InputError with YAML paths)
    d = design(pf)                         # Design: gains, modes (Q_r1, Q_r2, Q_uMC), detectors
    write_bundle(d, "bundle/")             # and read_bundle("bundle/") == d
    report = verify(d, scenarios="none")   # Report of recomputed claims
    res = simulate(d, Scenario(...))       # SimResult with named signals

The package is laid out as the pipeline's stages, each importing only from the ones before it:
:mod:`.errors`, :mod:`.lti`, :mod:`.plantfile`, :mod:`.detectors`, :mod:`.synthesis`,
:mod:`.bundle`, :mod:`.simulation`, :mod:`.verification`, :mod:`.report`, :mod:`.sweep` and
:mod:`.cli`. Names resolve on first use, so ``import cpsdesign`` loads none of numpy, scipy,
python-control or cvxpy.
"""

import sys

# Not typing.TYPE_CHECKING: importing typing would cost more than this whole module.
TYPE_CHECKING = False

__version__ = "0.1.0"

#: Public name -> (module, attribute).
_EXPORTS = {
    "load_plant": ("plantfile.read", "load_plant"),
    "PlantFile": ("plantfile.types", "PlantFile"),
    "plant_from_statespace": ("plantfile.from_statespace", "plant_from_statespace"),
    "design": ("synthesis.pipeline", "design"),
    "Design": ("synthesis.pipeline", "Design"),
    "read_bundle": ("bundle.io", "read"),
    "write_bundle": ("bundle.io", "write"),
    "diff_designs": ("bundle.diff", "diff_designs"),
    "verify": ("verification.pipeline", "verify"),
    "verify_bundle": ("verification.pipeline", "verify_bundle"),
    "Report": ("verification.claims", "Report"),
    "evaluate_on_member": ("verification.robust", "evaluate_on_member"),
    "simulate": ("simulation.api", "simulate"),
    "ModifiedConfig": ("simulation", "ModifiedConfig"),
    "TraditionalConfig": ("simulation", "TraditionalConfig"),
    "Scenario": ("simulation", "Scenario"),
    "DetectionSwitch": ("simulation", "DetectionSwitch"),
    "SimResult": ("simulation", "SimResult"),
    "BiasFault": ("simulation.attacks", "BiasFault"),
    "AdditiveAttack": ("simulation.attacks", "AdditiveAttack"),
    "PeriodicAttack": ("simulation.attacks", "PeriodicAttack"),
    "StealthyAdditiveAttack": ("simulation.attacks", "StealthyAdditiveAttack"),
    "MultiplicativeAttack": ("simulation.attacks", "MultiplicativeAttack"),
    "KalmanStealthyAttack": ("simulation.attacks", "KalmanStealthyAttack"),
    "Eavesdrop": ("simulation.attacks", "Eavesdrop"),
    "Constant": ("simulation.attacks", "Constant"),
    "Sinusoid": ("simulation.attacks", "Sinusoid"),
    "Gaussian": ("simulation.attacks", "Gaussian"),
    "Problem": ("errors", "Problem"),
    "CpsDesignError": ("errors", "CpsDesignError"),
    "InputError": ("errors", "InputError"),
    "BundleError": ("errors", "BundleError"),
    "DesignError": ("errors", "DesignError"),
    "SolverError": ("errors", "SolverError"),
    "InfeasibleError": ("errors", "InfeasibleError"),
    "SimulationError": ("errors", "SimulationError"),
    "OutputExistsError": ("errors", "OutputExistsError"),
    "OutputError": ("errors", "OutputError"),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> object:
    if name in _EXPORTS:
        module, attr = _EXPORTS[name]
        __import__(f"{__name__}.{module}")
        value = getattr(sys.modules[f"{__name__}.{module}"], attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from .bundle.diff import diff_designs
    from .bundle.io import read as read_bundle
    from .bundle.io import write as write_bundle
    from .errors import (
        BundleError, CpsDesignError, DesignError, InfeasibleError, InputError, OutputError, OutputExistsError, Problem,
        SimulationError, SolverError,
    )
    from .plantfile.from_statespace import plant_from_statespace
    from .plantfile.read import load_plant
    from .plantfile.types import PlantFile
    from .simulation import DetectionSwitch, ModifiedConfig, Scenario, SimResult, TraditionalConfig
    from .simulation.api import simulate
    from .simulation.attacks import (
        AdditiveAttack, BiasFault, Constant, Eavesdrop, Gaussian, KalmanStealthyAttack, MultiplicativeAttack,
        PeriodicAttack, Sinusoid, StealthyAdditiveAttack,
    )
    from .synthesis.pipeline import Design, design
    from .verification.claims import Report
    from .verification.pipeline import verify, verify_bundle
    from .verification.robust import evaluate_on_member
