"""GP uncertainty sampling: press where the map is least certain (largest posterior
standard deviation), as in the GP stiffness maps with active learning of Salman, Ayvali
et al. (ICRA 2016-2018)."""

from tissuesim.active.strategies.base import GPStrategy


class GPUncertainty(GPStrategy):
    name = "gp-uncertainty"

    def acquisition(self, mu, sd):
        return sd
