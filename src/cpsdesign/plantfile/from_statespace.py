"""A plant file from a python-control system: :func:`plant_from_statespace`.

The system gives the plant section's ``dt, A, B, C, D`` (``continuous: true`` instead of ``dt``
for a continuous-time system); the noise covariances, fault inputs
and the design section are given as they are written in a plant file (``docs/plant-file.md``),
with numpy arrays wherever the file has matrices. The document is validated exactly as a plant
file is (:func:`cpsdesign.plantfile.read.parse_plant`), so problems are reported by their YAML path, and
the returned :class:`~cpsdesign.plantfile.read.PlantFile` carries the YAML text of the plant file.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

from ..errors import InputError, Problem

if TYPE_CHECKING:
    import control as ct

    from .types import PlantFile

__all__ = ["plant_from_statespace", "plant_section"]


def _plain(value: Any) -> Any:
    """``value`` with numpy arrays and scalars as lists and Python numbers (the types YAML writes)."""
    import numpy as np

    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _matrix(M) -> list[list[float]]:
    import numpy as np

    return np.atleast_2d(np.asarray(M, dtype=float)).tolist()


def plant_section(sys, noise: Mapping[str, Any], faults: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``plant:`` section of a plant file for the system ``sys``.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete time, ``x+ = A x + B u + w``, ``y = C x + D u + nu`` with a positive sample time
        ``sys.dt`` (s), or continuous time (``sys.dt == 0``), ``dx/dt = A x + B u + w_c``.
    noise : mapping
        ``{process_cov: Sigma_w, measurement_cov: Sigma_nu}``; for a continuous-time system
        ``{process_intensity: W, measurement_cov: Sigma_nu}`` (``docs/plant-file.md``).
    faults : mapping, optional
        ``{E_f: ..., F_f: ...}`` (either may be left out).

    Returns
    -------
    dict
        ``{dt, A, B, C, D, noise, faults?}``, or ``{continuous: true, A, B, C, D, noise, faults?}``,
        with plain lists (not yet checked: see :func:`plant_from_statespace`).

    Raises
    ------
    InputError
        ``plant.dt`` if ``sys`` has an unspecified or invalid sample time, ``plant`` if it is not a
        state-space system.
    """
    import control as ct

    if not isinstance(sys, ct.StateSpace):
        raise InputError([Problem("plant", "a control.StateSpace system (control.ss(A, B, C, D, dt))",
                                  f"a {type(sys).__name__}")])
    dt = sys.dt
    continuous = not isinstance(dt, bool) and isinstance(dt, (int, float)) and dt == 0
    if not continuous and (isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0):
        found = "a discrete-time system of unspecified sample time (dt = True)" if dt is True else f"dt = {dt!r}"
        raise InputError([Problem("plant.dt", "a continuous-time system (dt = 0) or a discrete-time system "
                                  "with a positive sample time sys.dt", found)])
    head: dict[str, Any] = {"continuous": True} if continuous else {"dt": float(dt)}
    section: dict[str, Any] = {**head, "A": _matrix(sys.A), "B": _matrix(sys.B), "C": _matrix(sys.C),
                               "D": _matrix(sys.D), "noise": _plain(dict(noise))}
    if faults is not None:
        section["faults"] = _plain(dict(faults))
    return section


def plant_from_statespace(sys: ct.StateSpace, noise: Mapping[str, Any], *, design: Mapping[str, Any],
                          faults: Mapping[str, Any] | None = None, name: str | None = None,
                          scenarios: Mapping[str, Any] | None = None,
                          report: Mapping[str, Any] | None = None) -> PlantFile:
    """A validated plant file for the python-control system ``sys``.

    Parameters
    ----------
    sys : control.StateSpace
        The plant ``(A, B, C, D)`` with its sample time ``sys.dt`` (s), as :func:`control.ss` or
        :func:`control.c2d` give it; or a continuous-time system (``dt = 0``), which synth samples
        with ``design["sample_time"]`` (:mod:`cpsdesign.plantfile.continuous`).
    noise : mapping
        ``{process_cov: Sigma_w, measurement_cov: Sigma_nu}`` (arrays or lists of rows); for a
        continuous-time ``sys`` ``{process_intensity: W, measurement_cov: Sigma_nu}``.
    design : mapping
        The plant file's ``design`` section (``state_feedback``, ``modes``, ...; arrays allowed;
        ``sample_time`` and optionally ``discretization`` for a continuous-time ``sys``).
    faults : mapping, optional
        ``{E_f, F_f}`` of the plant file.
    name : str, optional
        The plant's name (default: ``sys.name``).
    scenarios, report : mapping, optional
        The plant file's ``scenarios`` and ``report`` sections.

    Returns
    -------
    cpsdesign.plantfile.read.PlantFile
        As :func:`cpsdesign.load_plant` returns it: ``.plant`` is the :class:`~cpsdesign.plantfile.read.Plant`
        (``Sigma_w``, ``Sigma_nu``, ``E_f``, ``F_f`` beside the realization), ``.text`` the YAML of
        the plant file (write it to a file to design from the command line). Signal names of
        ``sys`` are not carried (the plant's are ``u[i]`` and ``y[i]``; ``report.outputs`` labels
        the outputs).

    Raises
    ------
    InputError
        Every problem by its YAML path, as for a plant file (``plant.noise.process_cov: expected 2
        row(s) (rows of plant.A); found 3 row(s)``), ``plant.dt`` for a system of unspecified
        sample time, and ``design`` for a continuous-time system without ``design.sample_time``.

    Examples
    --------
    >>> import control as ct, numpy as np, cpsdesign as cd
    >>> sys = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    >>> pf = cd.plant_from_statespace(sys, {"process_cov": [[1e-4]], "measurement_cov": [[1e-3]]},
    ...     name="first-order", design={"state_feedback": {"gain": [[-0.2]]}, "modes": {"nominal":
    ...     {"Q_r1": {"gain": [[1.0]]}, "Q_r2": {"gain": [[0.0]]}, "Q_uMC": {"gain": [[0.0]]}}}})
    >>> pf.plant.dt, pf.plant.n_x
    (0.1, 1)
    """
    from .read import parse_plant

    doc: dict[str, Any] = {"name": name if name is not None else str(sys.name),
                           "plant": plant_section(sys, noise, faults), "design": _plain(dict(design))}
    for key, section in (("scenarios", scenarios), ("report", report)):
        if section is not None:
            doc[key] = _plain(dict(section))
    return parse_plant(doc)
