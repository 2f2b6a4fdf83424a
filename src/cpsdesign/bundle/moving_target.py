"""The bundle's ``moving_target`` section: Theorem ``th1``'s modes and the switching rule (``docs/bundle-format.md``).

Each mode stores its gains ``F_i``, ``L_i``, the filters a deployment runs (``Q_i``, the prefilter
``X_i + Q_i N_hat_i`` on ``v``, ``V_0i`` on ``v_bar``) and its realization error. The switching seed is a
secret of the deployment and is not stored: ``switching.seed_source`` says where it is read
(``{env: NAME, derivation: ...}``). The coprime factors of a mode follow from ``F_i``, ``L_i`` and are
recomputed on reading.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..errors import BundleError
from ..lti.factorization import coprime_factors
from ..lti.systems import ss_to_dict
from ..plantfile.moving_target import MovingTargetSpec, SwitchingRule
from ..plantfile.read import Plant
from ..synthesis.moving_target import MovingTargetDesign, MovingTargetMode

__all__ = ["SEED_DERIVATION", "moving_from_document", "moving_to_document"]

#: How a deployment turns the seed source into the switching sequence (stored with the rule).
SEED_DERIVATION = ("seed = int(os.environ[env]) (decimal); modes = SwitchingRule.sequence(kappa, n, seed), "
                   "numpy.random.default_rng(seed)")


def moving_to_document(mt: MovingTargetDesign) -> dict[str, Any]:
    """The ``moving_target`` section of ``bundle.json``."""
    sw = mt.switching
    return {
        "modes": [{"F_i": np.asarray(m.F_i, float).tolist(), "L_i": np.asarray(m.L_i, float).tolist(),
                   "Q_i": ss_to_dict(m.Q_i), "prefilter": ss_to_dict(m.prefilter), "V_0i": ss_to_dict(m.V_0i),
                   "error": float(m.error)} for m in mt.modes],
        "switching": {"rule": sw.rule, "dwell": sw.dwell,
                      "seed_source": None if sw.seed_env is None else {"env": sw.seed_env,
                                                                       "derivation": SEED_DERIVATION}},
    }


def moving_from_document(doc, plant: Plant, F, L, asked: MovingTargetSpec | None,
                         read_system: Callable, read_array: Callable) -> MovingTargetDesign:
    """The :class:`MovingTargetDesign` of a validated ``moving_target`` section.

    ``read_system(doc, shape, dt, what)`` and ``read_array(rows, shape, what)`` are the bundle's checked readers.

    Raises
    ------
    BundleError
        If the plant file embedded in the bundle has no ``design.moving_target`` or a stored array or system
        has the wrong shape.
    """
    if asked is None:
        raise BundleError("moving_target: the embedded plant file has no design.moving_target")
    p, dt = plant, plant.dt
    n_x, n_u, n_y = p.n_x, p.n_u, p.n_y
    modes = []
    for i, m in enumerate(doc.modes):
        at = f"moving_target.modes[{i}]"
        F_i = read_array(m.F_i, (n_u, n_x), f"{at}.F_i")
        L_i = read_array(m.L_i, (n_x, n_y), f"{at}.L_i")
        factors = coprime_factors(p.A, p.B, p.C, p.D, F_i, L_i, dt)
        modes.append(MovingTargetMode(F_i, L_i, factors, read_system(m.Q_i, (n_u, n_y), dt, f"{at}.Q_i"),
                                      read_system(m.prefilter, (n_u, n_u), dt, f"{at}.prefilter"),
                                      read_system(m.V_0i, (n_u, n_u), dt, f"{at}.V_0i"), float(m.error)))
    sw = doc.switching
    rule = SwitchingRule(sw.rule, sw.dwell, None if sw.seed_source is None else sw.seed_source.env)
    return MovingTargetDesign(tuple(modes), rule)
