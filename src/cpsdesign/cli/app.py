"""The ``cpsdesign`` command line (typer + rich): one function a command.

The commands live in :mod:`.synth`, :mod:`.checks` (verify, diff), :mod:`.documents` (report,
export, schema) and :mod:`.campaigns` (sweep), registered on :data:`app` (:mod:`.base`) in that
order; with :mod:`.output` (the exit-code table, error translation, lazy rich consoles) they are the
only modules that print or exit. A command imports the library modules it runs inside its function:
``synth -q`` loads no rich, and no command but ``synth`` loads cvxpy. Every command takes
``--quiet`` (only errors and failures) and ``--verbose`` (each step as it runs).
"""

from __future__ import annotations


from ..threads import single_blas_thread
# isort: off -- importing a module registers its commands, in this order in the help
from . import synth, checks, documents, campaigns  # noqa: F401
# isort: on
from .base import app, default_bundle_path  # noqa: F401 -- part of this module's interface
from .output import (  # noqa: F401 -- the exit codes are part of this module's interface
    EXIT_CLAIM_FAILED,
    EXIT_CODES,
    EXIT_DESIGN,
    EXIT_INFEASIBLE,
    EXIT_INTERNAL,
    EXIT_INVALID,
    EXIT_IO,
    EXIT_MEANINGS,
    EXIT_OK,
    EXIT_SOLVER,
    point_exit_code,
)


def main() -> None:
    """Console-script entry point (one BLAS thread unless the environment sets one: :mod:`cpsdesign.threads`)."""
    single_blas_thread()
    app(prog_name="cpsdesign")


if __name__ == "__main__":
    main()
