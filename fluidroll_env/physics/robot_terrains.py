"""Which terrain each robot of a batch rolls on, as the matrix of kernel rows the integrator reads.

While every robot rolls on the same terrain (the env's setting, or a task's fixed one) the
matrix is one row broadcast over the batch: the kernels then read the same few cache lines
for every robot, instead of a copy per robot (a 65-knot profile is 2.6 kB a row, 11 MB for
4096 robots). As soon as robots differ (a terrain drawn per episode) it becomes a real
(N, width) array, and it goes back to one shared row once all robots share a terrain again.
"""

from __future__ import annotations

import numpy as np

from .terrain import KNOT_FIELDS, T_HEADER, Terrain

__all__ = ["RobotTerrains", "padded"]


def padded(rows: np.ndarray, width: int) -> np.ndarray:
    """Terrain rows widened with zeros to ``width`` columns (knots beyond a row's count are never read)."""
    if rows.shape[1] >= width:
        return rows
    out = np.zeros((rows.shape[0], width))
    out[:, : rows.shape[1]] = rows
    return out


class RobotTerrains:
    """The terrain of each of N robots: ``terrains`` (a list of `Terrain`) and ``matrix``, their kernel rows.

    ``matrix`` is read-only while shared (a broadcast view); write through `set` and `assign` only.
    """

    def __init__(self, num_robots: int, terrain: Terrain):
        self.num_robots = num_robots
        self.terrains: list[Terrain] = [terrain] * num_robots
        self._counts: dict[int, int] = {id(terrain): num_robots}
        self._share(terrain, terrain.row().size)

    @property
    def width(self) -> int:
        return self.matrix.shape[1]

    @property
    def shared(self) -> bool:
        """True while every robot rolls on one terrain and ``matrix`` is a single row broadcast."""
        return self.matrix.strides[0] == 0

    def _share(self, terrain: Terrain, width: int) -> None:
        row = terrain.row(max(terrain.num_knots, (width - T_HEADER) // KNOT_FIELDS))
        self.matrix = np.broadcast_to(row, (self.num_robots, row.size))

    def _own(self, width: int) -> None:
        """Make ``matrix`` a writable (N, ≥ width) array."""
        if self.shared or self.width < width:
            self.matrix = padded(np.array(self.matrix), width)

    def set(self, row: int, terrain: Terrain) -> None:
        """Robot ``row`` rolls on ``terrain`` from now on."""
        old = self.terrains[row]
        if old is terrain:
            return
        self._counts[id(old)] -= 1
        if not self._counts[id(old)]:
            del self._counts[id(old)]
        self._counts[id(terrain)] = self._counts.get(id(terrain), 0) + 1
        self.terrains[row] = terrain
        values = terrain.row()
        if self._counts[id(terrain)] == self.num_robots:
            self._share(terrain, max(self.width, values.size))
            return
        self._own(values.size)
        self.matrix[row] = padded(values[None, :], self.width)[0]

    def assign(self, terrains, rows: np.ndarray) -> None:
        """Every robot at once: ``terrains`` (one per robot, or a single one for all) with their kernel ``rows``."""
        terrains = list(terrains)
        if len(terrains) == 1:
            terrains = terrains * self.num_robots
        self.terrains = terrains
        self._counts = {}
        for t in terrains:
            self._counts[id(t)] = self._counts.get(id(t), 0) + 1
        width = max(self.width, rows.shape[1])
        if len(self._counts) == 1:
            self._share(terrains[0], width)
        else:
            self._own(width)
            self.matrix[:] = padded(np.asarray(rows), width)

    def rows(self, index) -> np.ndarray:
        """A writable copy of the rows ``index``."""
        return np.array(self.matrix[index])
