"""The navigable grid: where the agent's centre may be, on a regular 2-D lattice."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class NavigableGrid:
    """Boolean free-space grid (already eroded by the agent radius).

    ``free[i, j]`` is True when the agent centre may stand in cell (i, j); rows run along
    +y, columns along +x, cell centres at ``origin + (j + 0.5, i + 0.5) * cell_size``.
    """

    free: np.ndarray  # (H, W) bool
    origin: tuple[float, float]  # world (x, y) of the grid's lower-left corner
    cell_size: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape  # type: ignore[return-value]

    def world_to_cell(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) world points -> (N, 2) integer (row, col); may be out of bounds."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        col = np.floor((p[:, 0] - self.origin[0]) / self.cell_size).astype(np.int64)
        row = np.floor((p[:, 1] - self.origin[1]) / self.cell_size).astype(np.int64)
        return np.stack([row, col], axis=1)

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """(N, 2) (row, col) -> (N, 2) world (x, y) of the cell centres."""
        c = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        x = self.origin[0] + (c[:, 1] + 0.5) * self.cell_size
        y = self.origin[1] + (c[:, 0] + 0.5) * self.cell_size
        return np.stack([x, y], axis=1)

    def is_navigable(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: whether each world point lies in a free cell (False outside the grid)."""
        cells = self.world_to_cell(points)
        h, w = self.free.shape
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        out = np.zeros(len(cells), dtype=bool)
        out[inside] = self.free[cells[inside, 0], cells[inside, 1]]
        return out

    def free_points(self) -> np.ndarray:
        """World coordinates of every free cell centre, (N, 2)."""
        return self.cell_to_world(np.argwhere(self.free))
