"""The simulator's output records: the signals of a modified- and of a traditional-configuration run."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..lti.systems import Array
from .config import DetectionSwitch

__all__ = ["SimResult", "TraditionalResult"]


@dataclass(frozen=True, eq=False)
class SimResult:
    """Signals of a modified-configuration simulation, each ``(runs, T, dim)`` unless noted.

    ``t`` ``(T,)`` seconds; ``v`` ``(T, n_u)``; ``mode_index`` into ``mode_names``: ``(T,)``,
    or ``(runs, T)`` when the scenario has detection switches (``active_mode`` is always
    ``(runs, T)``); ``psi_active`` ``(T,)``; ``a_uMC``, ``a_ryu``, ``f``: the additive signals
    injected; ``J_rel = r_y^T Sigma_ry^{-1} r_y`` ``(runs, T)`` (``eq15-55a``); ``post[name]``
    the post-filter outputs and ``J[name] = post^T post`` ``(runs, T)`` (Algorithm 1).
    ``r_attack_in`` is the active mode's ``r_yu^a - Q_r2 v``. Unrecorded signals are ``None``.

    ``detect_index`` and ``switch_index`` ``(runs, n_switches)``, one column per entry of
    ``Scenario.switch_on_detection`` (``switches``): the sample ``k_d`` of the first alarm in
    the arming window and the sample ``k_s = k_d + delay`` from which the run is in the
    switch's mode; ``-1`` when the detector never fired (``switch_index`` also when
    ``k_s >= T``). Without detection switches both have zero columns.
    """

    t: Array
    dt: float
    v: Array
    mode_names: tuple[str, ...]
    mode_index: Array
    psi_active: Array
    f: Array
    a_uMC: Array
    a_ryu: Array
    x: Array | None
    y: Array | None
    u: Array | None
    r_y: Array | None
    r_u: Array | None
    r_yu: Array | None
    r_yu_a: Array | None
    u_MC: Array | None
    r_attack_in: Array | None
    J_rel: Array | None
    post: Mapping[str, Array]
    J: Mapping[str, Array]
    switches: tuple[DetectionSwitch, ...] = ()
    detect_index: Array | None = None
    switch_index: Array | None = None

    @property
    def runs(self) -> int:
        return self.a_uMC.shape[0]

    @property
    def n_steps(self) -> int:
        return self.t.size

    @property
    def active_mode(self) -> Array:
        """Index of the mode closing each run's loop, ``(runs, T)`` (``mode_index`` broadcast)."""
        return np.broadcast_to(self.mode_index, (self.runs, self.n_steps))

    @property
    def u_MC_a(self) -> Array | None:
        """``u_MC^a = u_MC + a_uMC`` (``eq15-38a``)."""
        return None if self.u_MC is None else self.u_MC + self.a_uMC

    @property
    def J_attack(self) -> Array:
        """The active mode's own attack statistic per sample, ``(runs, T)`` (NaN where it has none)."""
        out = np.full((self.runs, self.n_steps), np.nan)
        active = self.active_mode
        for i, name in enumerate(self.mode_names):
            if name in self.J:
                sel = active == i
                out[sel] = self.J[name][sel]
        return out


@dataclass(frozen=True, eq=False)
class TraditionalResult:
    """Signals of a traditional-configuration simulation, ``(runs, T, dim)`` unless noted.

    ``r_K``: the controller's observer residual; ``r_d``: the MC-side Kalman detector
    residual and ``J = r_d^T Sigma_ry^{-1} r_d`` ``(runs, T)``.
    """

    t: Array
    dt: float
    v: Array
    mode_names: tuple[str, ...]
    mode_index: Array
    f: Array
    a_uMC: Array
    a_y: Array
    x: Array | None
    y: Array | None
    y_a: Array | None
    u: Array | None
    u_MC: Array | None
    r_K: Array | None
    r_d: Array | None
    J: Array | None

    @property
    def runs(self) -> int:
        return self.a_uMC.shape[0]
