"""The software a design was synthesized with, recorded in its bundle (``bundle.json`` ``environment``).

``synth`` records the versions of Python, numpy, scipy, python-control, cvxpy, Clarabel and slycot (when
installed), the BLAS libraries numpy and scipy were built with, and the machine architecture. Nothing is
imported to find a version (package metadata only; numpy and scipy are loaded anyway). ``diff`` names what
differs between two bundles' environments, ``verify`` what differs between a bundle's and the running one:
information for reading a difference, never a verdict (a design is checked by what it is, not by what
produced it). Bundles written before the field existed have none, and nothing is reported for them.
"""

from __future__ import annotations

import platform
from collections.abc import Mapping
from importlib import metadata

__all__ = ["ENVIRONMENT_KEYS", "PACKAGES", "current_environment", "environment_changes",
           "environment_differences"]

#: Distribution names of the recorded packages, by the key they are recorded under.
PACKAGES = {"numpy": "numpy", "scipy": "scipy", "control": "control", "cvxpy": "cvxpy",
            "clarabel": "clarabel", "slycot": "slycot"}
#: Every key an ``environment`` record may hold (all optional: a package that is not installed is absent).
ENVIRONMENT_KEYS = ("python", "machine", *PACKAGES, "numpy_blas", "scipy_blas")


def _blas(module) -> str | None:
    """``"<name> <version>"`` of the BLAS a numpy or scipy build links (its build configuration)."""
    try:
        info = module.__config__.CONFIG["Build Dependencies"]["blas"]
    except (AttributeError, KeyError, TypeError):
        return None
    name, version = info.get("name"), info.get("version")
    return " ".join(str(x) for x in (name, version) if x) or None


def current_environment() -> dict[str, str]:
    """The running environment in the form ``bundle.json`` records it (:data:`ENVIRONMENT_KEYS`)."""
    import numpy
    import scipy

    env = {"python": platform.python_version(), "machine": platform.machine()}
    for key, dist in PACKAGES.items():
        try:
            env[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    for key, module in (("numpy_blas", numpy), ("scipy_blas", scipy)):
        blas = _blas(module)
        if blas:
            env[key] = blas
    return {k: env[k] for k in ENVIRONMENT_KEYS if k in env}


def environment_changes(a: Mapping[str, str] | None, b: Mapping[str, str] | None,
                        names: tuple[str, str] = ("a", "b")) -> list[str]:
    """What differs between two environment records: ``"numpy: 2.4.6 (a) vs 2.3.1 (b)"``, ``"slycot: 0.7.1 (a)
    vs not installed (b)"``. Empty when either record is missing (a bundle written before they were recorded)."""
    if a is None or b is None:
        return []
    out = []
    for key in (*ENVIRONMENT_KEYS, *sorted((set(a) | set(b)) - set(ENVIRONMENT_KEYS))):
        va, vb = a.get(key), b.get(key)
        if va != vb:
            out.append(f"{key}: {va or 'not installed'} ({names[0]}) vs {vb or 'not installed'} ({names[1]})")
    return out


def environment_differences(design) -> list[str]:
    """What differs between the environment ``design`` (read from a bundle) was synthesized in and the running
    one (:func:`environment_changes`, ``"bundle"`` vs ``"here"``); empty when the bundle records none."""
    return environment_changes(getattr(design, "environment", None), current_environment(), ("bundle", "here"))
