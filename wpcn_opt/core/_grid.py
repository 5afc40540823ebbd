"""A uniform-grid spatial hash of the device positions, for the evaluator's neighbour search.

Cells are ``coverage_radius_m`` wide, so every device within the coverage radius of a point lies in the 3 x 3
block of cells around it.  A query returns candidate (hover, device) pairs for a whole population at once with
array operations only (repeat / cumsum), about 9 x N x (cell area / total area) candidates per hover point.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ._limits import MAX_GRID_CELLS

__all__ = ["DeviceGrid", "BLOCK_TABLE_MAX_CELLS"]

#: grids of at most this many cells keep every cell's 3 x 3 device list in one table (9 N entries and two arrays
#: per cell), so a query of a population is one gather; every paper scenario has 625 cells, a 5 km field 62,500;
#: beyond (areas above 10 km a side, up to ``MAX_GRID_CELLS``) the per-cell arrays would outweigh the few queries
BLOCK_TABLE_MAX_CELLS = 250_000


class DeviceGrid:
    def __init__(self, devices_m: np.ndarray, area_x_m, area_y_m, cell_m: float):
        self.x0, self.y0 = float(area_x_m[0]), float(area_y_m[0])
        # wider cells (never narrower than the coverage radius) keep the cell arrays bounded on large areas
        extent = float(area_x_m[1] - area_x_m[0]) * float(area_y_m[1] - area_y_m[0])
        self.cell_m = max(float(cell_m), float(np.sqrt(extent / MAX_GRID_CELLS)))
        cell_m = self.cell_m
        self.nx = max(1, int(np.ceil((area_x_m[1] - area_x_m[0]) / cell_m)))
        self.ny = max(1, int(np.ceil((area_y_m[1] - area_y_m[0]) / cell_m)))
        cid = self._cell_id(devices_m[:, 0], devices_m[:, 1])
        self.order = np.argsort(cid, kind="stable")
        counts = np.bincount(cid, minlength=self.nx * self.ny)
        self.start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.count = counts

    def _cell_xy(self, x, y):
        ix = np.clip(np.floor((x - self.x0) / self.cell_m).astype(np.int64), 0, self.nx - 1)
        iy = np.clip(np.floor((y - self.y0) / self.cell_m).astype(np.int64), 0, self.ny - 1)
        return ix, iy

    def _cell_id(self, x, y):
        ix, iy = self._cell_xy(x, y)
        return ix * self.ny + iy

    def _blocks(self, ix, iy) -> tuple[np.ndarray, np.ndarray]:
        """(query index, device index) of every device in the 3 x 3 cells around the cells (ix, iy): the cells
        in the order (-1, -1), (-1, 0), .., (1, 1), each cell's devices in ``order``."""
        off = np.array([-1, 0, 1])
        jx = ix[:, None, None] + off[None, :, None]
        jy = iy[:, None, None] + off[None, None, :]
        ok = (jx >= 0) & (jx < self.nx) & (jy >= 0) & (jy < self.ny)
        cells = np.where(ok, jx * self.ny + jy, 0).reshape(len(ix), 9)
        cnt = np.where(ok.reshape(len(ix), 9), self.count[cells], 0).ravel()
        total = int(cnt.sum())
        query = np.repeat(np.repeat(np.arange(len(ix)), 9), cnt)
        first = np.repeat(self.start[cells.ravel()], cnt)
        within = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        return query, self.order[first + within]

    @cached_property
    def _block_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every cell's ``_blocks`` list, concatenated: (start, count, devices), built once (9 N entries)."""
        n_cells = self.nx * self.ny
        cells = np.arange(n_cells)
        query, devices = self._blocks(cells // self.ny, cells % self.ny)
        count = np.bincount(query, minlength=n_cells)
        return np.cumsum(count) - count, count, devices

    def candidates(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(query index, device index) of every device in the 3 x 3 cells around each query point (in the order
        of ``_blocks``).  With at most ``BLOCK_TABLE_MAX_CELLS`` cells each query reads its cell's list from a
        table built on the first call; a finer grid assembles the lists per query."""
        ix, iy = self._cell_xy(xy[:, 0], xy[:, 1])
        if self.nx * self.ny > BLOCK_TABLE_MAX_CELLS:
            return self._blocks(ix, iy)
        start, count, devices = self._block_table
        cell = ix * self.ny + iy
        cnt = count[cell]
        total = int(cnt.sum())
        query = np.repeat(np.arange(len(xy)), cnt)
        within = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        return query, devices[np.repeat(start[cell], cnt) + within]
