"""cpsdesign: resilient and fault-tolerant design of cyber-physical control loops.

Implements Li, Ding, Zhou, Zhong and Peng, "The system dynamics analysis, resilient
and fault-tolerant control for cyber-physical systems". Equations are cited by
their ``\\label`` in the paper's LaTeX source; where the paper is wrong, see
``docs/paper-errors.md``.

The public API::

    pf = load_plant("plant.yaml")          # validated plant file (InputError with YAML paths)
    d = design(pf)                         # Design: gains, modes (Q_r1, Q_r2, Q_uMC), detectors
    write_bundle(d, "bundle/")             # and read_bundle("bundle/") == d
    report = verify(d, scenarios="none")   # claims.Report of recomputed claims
    res = simulate(d, Scenario(...))       # SimResult with named signals

Attributes resolve on first use, so ``import cpsdesign`` loads none of numpy, scipy,
python-control or cvxpy. ``cpsdesign.design``, ``cpsdesign.verify`` and
``cpsdesign.simulate`` are modules whose names are also the API's functions: each of these
modules is callable as that function (``cpsdesign.design(pf)`` calls
:func:`cpsdesign.design.design`), and its other contents stay reachable
(``cpsdesign.design.Design``).
"""

import sys

# Not typing.TYPE_CHECKING, importlib.import_module or types.ModuleType: importing typing,
# importlib and types would cost more than this whole module.
TYPE_CHECKING = False
_ModuleType = type(sys)

__version__ = "0.1.0"

#: Public name -> (module, attribute).
_EXPORTS = {
    "load_plant": ("model", "load_plant"),
    "PlantFile": ("model", "PlantFile"),
    "plant_from_statespace": ("from_statespace", "plant_from_statespace"),
    "Design": ("design", "Design"),
    "read_bundle": ("bundle", "read"),
    "write_bundle": ("bundle", "write"),
    "verify_bundle": ("verify", "verify_bundle"),
    "Report": ("claims", "Report"),
    "diff_designs": ("diff", "diff_designs"),
    "evaluate_on_member": ("robust", "evaluate_on_member"),
    "ModifiedConfig": ("simulate", "ModifiedConfig"),
    "TraditionalConfig": ("simulate", "TraditionalConfig"),
    "Scenario": ("simulate", "Scenario"),
    "DetectionSwitch": ("simulate", "DetectionSwitch"),
    "SimResult": ("simulate", "SimResult"),
    "BiasFault": ("attacks", "BiasFault"),
    "AdditiveAttack": ("attacks", "AdditiveAttack"),
    "PeriodicAttack": ("attacks", "PeriodicAttack"),
    "StealthyAdditiveAttack": ("attacks", "StealthyAdditiveAttack"),
    "MultiplicativeAttack": ("attacks", "MultiplicativeAttack"),
    "KalmanStealthyAttack": ("attacks", "KalmanStealthyAttack"),
    "Eavesdrop": ("attacks", "Eavesdrop"),
    "Constant": ("attacks", "Constant"),
    "Sinusoid": ("attacks", "Sinusoid"),
    "Gaussian": ("attacks", "Gaussian"),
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

#: Submodules whose name is also an API function: module -> (module of the function, function).
_CALLABLE_MODULES = {
    "design": ("design", "design"),
    "verify": ("verify", "verify"),
    "simulate": ("api", "simulate"),
}

__all__ = sorted([*_EXPORTS, *_CALLABLE_MODULES])


def _load(module: str):
    __import__(module)
    return sys.modules[module]


class _CallableModule(_ModuleType):
    """A submodule that is also the API function of the same name (:data:`_CALLABLE_MODULES`)."""

    def _function(self):
        module, name = _CALLABLE_MODULES[self.__name__.rpartition(".")[2]]
        return getattr(_load(f"{__name__}.{module}"), name)

    def __call__(self, *args, **kwargs):
        return self._function()(*args, **kwargs)

    @property
    def __signature__(self):
        import inspect

        return inspect.signature(self._function())


class _Package(_ModuleType):
    """The package: the import system binds each loaded submodule here, which is where the
    modules of :data:`_CALLABLE_MODULES` become callable, however they are first imported."""

    def __setattr__(self, name: str, value: object) -> None:
        if name in _CALLABLE_MODULES and type(value) is _ModuleType \
                and value.__name__ == f"{__name__}.{name}":
            value.__class__ = _CallableModule
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> object:
    if name in _CALLABLE_MODULES:
        return _load(f"{__name__}.{name}")
    if name in _EXPORTS:
        module, attr = _EXPORTS[name]
        value = getattr(_load(f"{__name__}.{module}"), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from .attacks import (AdditiveAttack, BiasFault, Constant, Eavesdrop, Gaussian, KalmanStealthyAttack,
                          MultiplicativeAttack, PeriodicAttack, Sinusoid, StealthyAdditiveAttack)
    from .api import simulate
    from .bundle import read as read_bundle, write as write_bundle
    from .claims import Report
    from .design import Design, design
    from .diff import diff_designs
    from .errors import (BundleError, CpsDesignError, DesignError, InfeasibleError, InputError,
                         OutputError, OutputExistsError, Problem, SimulationError, SolverError)
    from .from_statespace import plant_from_statespace
    from .model import PlantFile, load_plant
    from .simulate import DetectionSwitch, ModifiedConfig, Scenario, SimResult, TraditionalConfig
    from .verify import verify, verify_bundle
