"""An exact linear interconnection of discrete state-space blocks by named signals.

python-control's ``interconnect`` closes algebraic loops by a numerical linearization (finite differences),
which loses about half the digits; the moving-target simulator needs the switched loop to agree with the
nominal one to rounding. Here the loop is closed by linear algebra: with all block outputs stacked in ``s``,
block inputs ``S s + E e`` (``e`` the exogenous inputs) and the blocks' ``(A, B, C, D)`` block-diagonal,
``s = (I - D S)^{-1} (C x + D E e)`` and ``x+ = A x + B (S s + E e)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import control as ct
import numpy as np

from ..errors import SimulationError
from ..lti.systems import Array, ss_data
from ..lti.tolerances import COND_MAX

__all__ = ["Block", "LinearSystem", "connect"]


@dataclass(frozen=True, eq=False)
class Block:
    """A system whose input is the concatenation of the signals ``inputs`` and whose output is split into ``outputs``
    (``(name, dim)`` pairs)."""

    name: str
    system: ct.StateSpace
    inputs: tuple[str, ...]
    outputs: tuple[tuple[str, int], ...]


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """``x+ = A x + B e``, ``z = C x + D e`` with the state of block ``b`` at ``states[b]`` and output ``o`` at ``outputs[o]``."""

    A: Array
    B: Array
    C: Array
    D: Array
    states: Mapping[str, slice]
    outputs: Mapping[str, slice]


def _slices(items: Sequence[tuple[str, int]]) -> dict[str, slice]:
    out, k = {}, 0
    for name, n in items:
        if name in out:
            raise SimulationError(f"signal '{name}' is defined twice")
        out[name] = slice(k, k + n)
        k += n
    return out


def connect(blocks: Sequence[Block], exogenous: Sequence[tuple[str, int]], outputs: Sequence[str]) -> LinearSystem:
    """Close the interconnection of ``blocks`` driven by ``exogenous`` and return the signals ``outputs``.

    Raises
    ------
    SimulationError
        If a signal is undefined or defined twice, a block's input width does not match, or the algebraic
        loop is not well posed (``I - D S`` singular).
    """
    data = [ss_data(b.system) for b in blocks]
    sig = _slices([o for b in blocks for o in b.outputs])
    ex = _slices(list(exogenous))
    n_s = sum(n for b in blocks for _, n in b.outputs)
    n_e = sum(n for _, n in exogenous)
    nx = [d[0].shape[0] for d in data]
    n_x = sum(nx)
    n_in = [d[1].shape[1] for d in data]
    A, B = np.zeros((n_x, n_x)), np.zeros((n_x, sum(n_in)))
    C, D = np.zeros((n_s, n_x)), np.zeros((n_s, sum(n_in)))
    S, E = np.zeros((sum(n_in), n_s)), np.zeros((sum(n_in), n_e))
    states, xo, io, so = {}, 0, 0, 0
    for b, (Ab, Bb, Cb, Db), n, m in zip(blocks, data, nx, n_in):
        width = sum(b_n for _, b_n in b.outputs)
        if width != Cb.shape[0]:
            raise SimulationError(f"block '{b.name}': outputs of {width} signals for a system with {Cb.shape[0]} outputs")
        A[xo:xo + n, xo:xo + n], B[xo:xo + n, io:io + m] = Ab, Bb
        C[so:so + width, xo:xo + n], D[so:so + width, io:io + m] = Cb, Db
        k = io
        for name in b.inputs:
            src = sig.get(name)
            target = S if src is not None else E
            src = src if src is not None else ex.get(name)
            if src is None:
                raise SimulationError(f"block '{b.name}': undefined input signal '{name}'")
            w = src.stop - src.start
            if k + w > io + m:
                raise SimulationError(f"block '{b.name}': inputs wider than the system's {m}")
            target[k:k + w, src] = np.eye(w)
            k += w
        if k != io + m:
            raise SimulationError(f"block '{b.name}': inputs of width {k - io}; the system has {m}")
        states[b.name] = slice(xo, xo + n)
        xo, io, so = xo + n, io + m, so + width
    I_DS = np.eye(n_s) - D @ S
    if np.linalg.cond(I_DS) > COND_MAX:
        raise SimulationError("the interconnection's algebraic loop is not well posed")
    M = np.linalg.inv(I_DS)
    Cs, Ds = M @ C, M @ D @ E          # s = Cs x + Ds e
    A_cl = A + B @ S @ Cs
    B_cl = B @ (S @ Ds + E)
    unknown = [o for o in outputs if o not in sig]
    if unknown:
        raise SimulationError(f"unknown output signal(s) {unknown}")
    rows = [sig[o] for o in outputs]
    out_slices = _slices([(o, r.stop - r.start) for o, r in zip(outputs, rows)])
    idx = np.concatenate([np.arange(r.start, r.stop) for r in rows])
    return LinearSystem(A_cl, B_cl, Cs[idx], Ds[idx], states, out_slices)
