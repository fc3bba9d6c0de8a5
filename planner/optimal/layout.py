"""Named blocks stacked into one vector: the OCP's parameters, decision variables and constraints.

A block is a (size, knots) matrix: ``size`` entries at each of ``knots`` consecutive knots
starting at ``first_knot`` (a per-problem quantity has one "knot"). A ``Stack`` places its
blocks in a vector in one of two orders:

* ``"blocks"``: block after block, each column-major (knot after knot), as CasADi's
  ``vec``/``reshape`` and numpy's ``ravel(order="F")`` lay out a matrix;
* ``"stages"``: knot after knot, each knot holding its entries of every block in the
  declared order (the stage-wise order structure-exploiting solvers such as FATROP want).

Everything else (symbolic pieces, numeric split and join, index sets) is derived from
``Stack.indices``, the only place that knows the order. Unitless: a layout holds positions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Block:
    """``size`` entries per knot over knots first_knot .. first_knot + knots - 1."""

    name: str
    size: int
    knots: int = 1
    first_knot: int = 0

    @property
    def n(self) -> int:
        return self.size * self.knots


class Stack:
    """Blocks in one vector; ``order`` is "blocks" or "stages" (see the module docstring)."""

    def __init__(self, blocks: Sequence[Block], order: str = "blocks") -> None:
        if order not in ("blocks", "stages"):
            raise ValueError(f"order: expected blocks or stages, got {order!r}")
        names = [b.name for b in blocks]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate block names in {names}")
        self.blocks = {b.name: b for b in blocks}
        self.order = order
        self.n = sum(b.n for b in blocks)
        self._index = self._place(list(blocks))

    def _place(self, blocks: list[Block]) -> dict[str, np.ndarray]:
        """Each block's (size, knots) positions in the vector."""
        out, o = {}, 0
        if self.order == "blocks":
            for b in blocks:
                out[b.name] = o + np.arange(b.n).reshape(b.size, b.knots, order="F")
                o += b.n
            return out
        for b in blocks:
            out[b.name] = np.zeros((b.size, b.knots), dtype=int)
        last = max(b.first_knot + b.knots for b in blocks)
        for k in range(last):
            for b in blocks:
                if b.first_knot <= k < b.first_knot + b.knots:
                    out[b.name][:, k - b.first_knot] = o + np.arange(b.size)
                    o += b.size
        return out

    def indices(self, name: str) -> np.ndarray:
        """(size, knots) positions of block ``name``."""
        return self._index[name]

    def flat(self, name: str) -> np.ndarray:
        """Positions of block ``name``, column-major (knot after knot)."""
        return self._index[name].ravel(order="F")

    def _is_range(self, name: str) -> bool:
        idx = self.flat(name)
        return len(idx) > 0 and idx[-1] - idx[0] == len(idx) - 1

    def symbolic(self, v: ca.MX) -> dict[str, ca.MX]:
        """Each block of the symbolic vector ``v`` as a (size, knots) matrix."""
        out = {}
        for name, b in self.blocks.items():
            idx = self.flat(name)
            part = v[int(idx[0]):int(idx[-1]) + 1] if self._is_range(name) else v[idx.tolist()]
            out[name] = ca.reshape(part, b.size, b.knots)
        return out

    def stack(self, parts: Mapping[str, ca.MX]) -> ca.MX:
        """The symbolic vector from one (size, knots) expression per block."""
        cat = ca.vertcat(*(ca.vec(parts[name]) for name in self.blocks))
        if self.order == "blocks":
            return cat
        where = np.concatenate([self.flat(name) for name in self.blocks])  # each entry's place
        return cat[np.argsort(where).tolist()]

    def split(self, v: np.ndarray) -> dict[str, np.ndarray]:
        """Each block of the numeric vector ``v`` as a (size, knots) array."""
        v = np.asarray(v).ravel()
        return {name: v[self._index[name]] for name in self.blocks}

    def join(self, parts: Mapping[str, np.ndarray | float]) -> np.ndarray:
        """The numeric vector from one value per block (a (size, knots) array, anything of that
        many entries in column-major order, or a scalar for every entry)."""
        out = np.empty(self.n)
        for name, b in self.blocks.items():
            value = np.asarray(parts[name], dtype=float)
            if value.ndim and value.size != b.n:
                raise ValueError(f"block {name}: expected {b.n} values ({b.size} x {b.knots}), got {value.shape}")
            out[self.flat(name)] = value if value.ndim == 0 else value.ravel(order="F")
        return out
