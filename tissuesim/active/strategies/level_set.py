"""GP level-set search, ILS-UCB style (Garg et al., CASE 2016, after Gotovos et al.'s
level-set estimation, IJCAI 2013): press where the GP is most ambiguous about being above
the implicit level ``h`` (a fraction of the map's peak): maximise
``beta sd - |mu - h|``."""

from tissuesim.active.estimate import BETA, level
from tissuesim.active.strategies.base import GPStrategy


class GPLevelSet(GPStrategy):
    name = "gp-levelset"

    def acquisition(self, mu, sd):
        return BETA * sd - abs(mu - level(mu))
