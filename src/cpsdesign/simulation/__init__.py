"""Closed-loop Monte Carlo simulator of the modified and the traditional CPS configuration.

Modified configuration (``eq15-38a``, ``eq15-38``, ``eq15-38c``, ``eq-ad-post-filter``, with
the stealthy-attack residual ``eq16-32`` / ``eq16-32a`` when enabled). Per sample ``k``::

    plant (eq2-b)   x+ = A x + B u + E_f f + w,        y = C x + D u + F_f f + nu
    plant side      x_hat+ = A x_hat + B u + L r_y,    r_y = y - C x_hat - D u   (eq-observer-ka)
                    u = F x_hat + v0 + u_MC^a - Q_uMC r_PD,   r_u = u - F x_hat - v0
                    r_yu = Q_r1 r_y + Q_r2 r_u + r_PD,  r_PD = s(k) Psi [u; y]      (eq16-32)
    network         u_MC^a = u_MC + a_uMC,   r_yu^a = G(k) r_yu + a_ryu
                    (G = I, or G = Pi_a with offset (I - Pi_a) zeta, eq-sa-de / eq-sa-de1)
    MC station      u_MC = Q_uMC (r_yu^a - Q_r2 v) + v,   v = T (v_bar - v_bar0),  v0 = T v_bar0
                    post-filters act on r_yu^a - Q_r2 v  (eq-ad-post-filter; R_bar = R (I - Q_r2 Q_uMC))
                    or on r_PDD^a = r_yu^a - (Q_r2 + s Q_Psi) v, Q_Psi = Psi [M; N]   (eq-PFD2, eq-PFD3)

``s(k)`` is 1 while the stealthy detector's ``Psi`` term is switched on, 0 otherwise.
``eq15-38`` writes the observer as ``x_hat+ = (A - LC) x_hat + (B - LD) u + L y``, the same
recursion. Without attacks ``r_u = u_MC^a`` (``v0`` is removed), as in the proof of ``th4a``.

Modelling choices (their reasons: ``docs/decisions.md``):

* **Algebraic loops.** ``Q_r2`` and ``Q_uMC`` (and ``Psi``) may have feedthrough, so
  ``u_MC``, ``r_u``, ``r_yu`` are coupled within a sample. The loop is solved exactly as the
  transfer-function analysis of the paper assumes (``(I - Q_uMC Q_r2)^{-1}`` in ``eq16-20``),
  i.e. the network carries no delay; it must be well posed (``I - D_uMC D_r2`` invertible).
* **Psi compensation** (``eq16-32a``). The plant runs its own copy of the active mode's
  ``Q_uMC`` driven by ``r_PD = s Psi [u; y]`` (zero while the stealthy detector is off) and
  always subtracts its output, so the ``Q_uMC r_PD`` part that the MC station's ``Q_uMC``
  produces is cancelled exactly, also while its transient decays after switch-off: the
  nominal closed loop is unchanged by switching ``Psi`` on or off.
* **Mode switching** is bumpless ("warm"): every mode's filters run in parallel at all
  times (``Q_r1,i`` on ``r_y``, ``Q_r2,i`` on ``r_u``, the plant copy of ``Q_uMC,i`` on
  ``r_PD``, the MC copy of ``Q_r2,i`` on ``v``) and the MC-side ``Q_uMC,i`` of an inactive
  mode is driven by what it would receive if its mode were active,
  ``r_yu^a + (r_yu,i - r_yu) - Q_r2,i v`` with ``r_yu,i = Q_r1,i r_y + Q_r2,i r_u + r_PD``
  (the received signal with the channel corruption ``r_yu^a - r_yu`` kept). Only the active
  mode's outputs close the loop. A post-filter belongs to one mode and always sees that
  mode's residual input, so it is warm as well.
* **Switching at detection** (:class:`DetectionSwitch`, ``Scenario.switch_on_detection``):
  per run, the first alarm ``J > J_th`` of the named detector (``J_rel`` of ``eq15-55a``
  or a post-filter's ``J = r^T r`` of Algorithm 1) at sample ``k`` within the arming window
  switches that run to the given mode from sample ``k + delay`` (``delay >= 1``: the alarm
  of sample ``k`` exists only after ``u(k)`` has been applied). The active mode is then a
  per-run array, ``SimResult.mode_index`` is ``(runs, T)`` and the simulation runs sample by
  sample (the segment matrices of the fast path assume one mode for all runs).
* **True process vs design model** (``PlantSide.process``): the process block (``A, B, C, E_f,
  F_f`` and the noise covariances) may be a plant other than the design model, whose ``A, B, C,
  D`` the observer uses, with ``F``, ``L``, ``Sigma_ry`` and every mode's filters unchanged: the
  nominal design running on a member of a plant family. Default: the model itself.
* **Initial conditions** are zero (the case study's); time ``t_k = k dt``, events take
  effect from the first sample at or after their time.

Traditional configuration (``eq15-1a``, ``eq14-4b``, ``eq-Youla`` in observer form): ``y`` is
sent over the network, ``y^a = y + a_y``; the MC station runs
``x_K+ = A x_K + B u_o + L r_K``, ``r_K = y^a - C x_K - D u_o``, ``u_K = F x_K + Q r_K``,
``u_MC = u_K + v`` and the plant applies ``u = u_MC + a_uMC``. With
``reference="output"`` (default, ``eq15-1a`` literally: ``u_MC = K y^a + v``) the observer
input is the controller output ``u_o = u_K``; with ``reference="observer"`` it is
``u_o = u_MC``, i.e. ``v`` enters through ``r_u`` as in the modified configuration
(``eq-observera0``), which makes the nominal loops of both configurations equal when
``Q = Q_uMC (I - Q_r2 Q_uMC)^{-1} Q_r1``. The MC station's Kalman chi-square detector runs
``x_d+ = A x_d + B u_MC + L r_d``, ``r_d = y^a - C x_d - D u_MC``, ``J = r_d^T Sigma_ry^{-1} r_d``.

Inputs and outputs are frozen dataclasses holding arrays and ``StateSpace`` objects; they
compare by identity.

Implementation: one step of either configuration is a linear map of (state, exogenous
inputs) for a fixed (mode, ``s``, channel gain). It is written once (the engines' ``step``)
and, per segment of constant parameters, turned into a matrix by applying it to identity
probes, so the time loop is one batched matmul per sample over all Monte Carlo runs. Dynamic
channel attacks (``eq-sa-de1``) run the step itself.

Modules:

* :mod:`.config` -- the input records (:class:`PlantSide`, :class:`Mode`, :class:`PostFilter`,
  :class:`ModifiedConfig`, :class:`TraditionalMode`, :class:`TraditionalConfig`,
  :class:`DetectionSwitch`, :class:`Scenario`, :func:`psi_events`).
* :mod:`.results` -- :class:`SimResult`, :class:`TraditionalResult`.
* :mod:`.engine` -- the shared machinery: filter bank, probing a step into matrices, the fast
  and stepwise loops, noise, events, segments, exogenous inputs, reference.
* :mod:`.modified` -- the modified configuration's step and :func:`simulate_modified`.
* :mod:`.traditional` -- the traditional configuration's step and :func:`simulate_traditional`.
"""

import numpy as np

from .config import (
    J_REL, PSI_DETECTORS, DetectionSwitch, Mode, ModifiedConfig, PlantSide, PostFilter, Scenario, TraditionalConfig,
    TraditionalMode, psi_events,
)
from .modified import simulate_modified
from .results import SimResult, TraditionalResult
from .traditional import simulate_traditional

#: The case study's target velocity v_bar (horizontal m/s, vertical m/s, angular rad/s); the
#: paper does not publish its reference (``docs/decisions.md``).
CASE_STUDY_V_BAR = np.array([0.1, 0.05, 0.02])

__all__ = [
    "CASE_STUDY_V_BAR", "DetectionSwitch", "J_REL", "Mode", "ModifiedConfig", "PSI_DETECTORS",
    "PlantSide", "PostFilter", "Scenario", "SimResult", "TraditionalConfig", "TraditionalMode",
    "TraditionalResult", "psi_events", "simulate_modified", "simulate_traditional",
]
