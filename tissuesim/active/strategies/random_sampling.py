"""Random: presses drawn uniformly over the scan area (a floor any strategy must beat)."""

from tissuesim.active.strategies.base import Strategy


class RandomSampling(Strategy):
    name = "random"

    def next_press(self, presses):
        if len(presses) >= self.budget:
            return None
        x, y = self.rng.uniform(-self.half_width, self.half_width, 2)
        return float(x), float(y)
