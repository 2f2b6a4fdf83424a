"""The exception hierarchy of cpsdesign.

Every error the library raises on purpose derives from :class:`CpsDesignError` and from the
built-in exception a Python user would catch for it: an invalid input is a ``ValueError``, an
output that cannot be written an ``OSError`` (one that exists a ``FileExistsError``), a failed
numerical step a ``RuntimeError``. The command line maps each class to one exit code (see
:mod:`cpsdesign.cli.output`); the library itself never prints and never exits. Bad arguments of
internal functions raise plain ``ValueError`` or ``TypeError``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BundleError", "CpsDesignError", "DesignError", "DesignWarning", "InfeasibleError", "InputError",
    "OutputError", "OutputExistsError", "Problem", "SimulationError", "SolverError",
]


@dataclass(frozen=True)
class Problem:
    """One problem found in an input document.

    Attributes
    ----------
    path : str
        Location in the document, in YAML-path spelling
        (``design.modes.nominal.Q_r2.diag[1].den``); ``""`` for the document itself.
    expected : str
        What the location should hold.
    found : str
        What it holds.
    """

    path: str
    expected: str
    found: str

    def __str__(self) -> str:
        where = self.path or "<document>"
        return f"{where}: expected {self.expected}; found {self.found}"


class CpsDesignError(Exception):
    """Base class of all errors raised by cpsdesign."""


class InputError(CpsDesignError, ValueError):
    """An input document (plant YAML) is invalid; carries every problem found."""

    def __init__(self, problems: list[Problem] | tuple[Problem, ...], source: str = ""):
        self.problems = tuple(problems)
        self.source = source
        head = f"{source}: " if source else ""
        super().__init__(head + "; ".join(str(p) for p in self.problems))


class BundleError(CpsDesignError, ValueError):
    """A design bundle is unreadable or does not follow the bundle format."""


class DesignError(CpsDesignError, RuntimeError):
    """A design step produced a result that fails its own numerical check."""


class DesignWarning(UserWarning):
    """A design step succeeded but its problem is ill-conditioned.

    Issued with :func:`warnings.warn`; the message names the YAML path of the choice that causes it and the
    condition estimate. ``cpsdesign synth`` prints it on stderr as ``warning: ...``.
    """


class SolverError(CpsDesignError, RuntimeError):
    """A convex solver did not return an optimal solution.

    Attributes
    ----------
    solver, status : str
        Solver name and the status it returned.
    hint : str
        What the user can try.
    """

    def __init__(self, problem: str, solver: str, status: str, hint: str):
        self.problem, self.solver, self.status, self.hint = problem, solver, status, hint
        super().__init__(f"{problem}: solver {solver} returned status '{status}'. {hint}")


class InfeasibleError(CpsDesignError, ValueError):
    """A requested performance level cannot be met.

    Attributes
    ----------
    requested, best : float
        The requested level and the best achievable one.
    """

    def __init__(self, problem: str, requested: float, best: float):
        self.problem, self.requested, self.best = problem, requested, best
        super().__init__(
            f"{problem}: target gamma {requested:.6g} is infeasible; "
            f"the best achievable gamma is {best:.6g}"
        )


class OutputExistsError(CpsDesignError, FileExistsError):
    """The output location exists and overwriting was not allowed (no ``force``, or ``force``
    asked to replace something cpsdesign did not write)."""


class OutputError(CpsDesignError, OSError):
    """The output could not be written: the operating system refused (permission denied, a
    read-only file system, a parent that is a file, a full disk). The message names the path."""


class SimulationError(CpsDesignError, ValueError):
    """A simulation was set up inconsistently (shapes, events, an ill-posed loop)."""
