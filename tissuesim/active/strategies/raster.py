"""Raster: today's scan, the baseline (tissuesim scan's default 9 x 9 points 1.5 mm
apart, serpentine), whatever the presses show."""

import numpy as np

from tissuesim.active.strategies.base import Strategy


class Raster(Strategy):
    """``cols`` x ``cols`` points ``spacing`` [m] apart around the patch centre."""

    name = "raster"

    def __init__(
        self,
        half_width,
        rng,
        budget: int | None = None,
        footprint=None,
        cols: int = 9,
        spacing: float = 1.5e-3,
    ):
        v = (np.arange(cols) - (cols - 1) / 2) * spacing
        pts = []
        for j, y in enumerate(v):
            row = [(float(x), float(y)) for x in v]
            pts += row if j % 2 == 0 else row[::-1]
        super().__init__(half_width, rng, len(pts) if budget is None else budget, footprint)
        self.points = pts[: self.budget]

    def next_press(self, presses):
        return self.points[len(presses)] if len(presses) < len(self.points) else None
