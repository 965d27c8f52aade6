"""GP level-set search, ILS-UCB style (Garg et al., CASE 2016, after Gotovos et al.'s
level-set estimation, IJCAI 2013): press where the GP is most ambiguous about being above
the implicit level ``h``: maximise ``beta sd - |mu - h|``. ``h`` is
:meth:`GPStrategy.level`: with the press's footprint, the level the fitted outline sits
at in the map of the presses (the half maximum is not the boundary of a blurred disc)."""

from tissuesim.active.estimate import BETA
from tissuesim.active.strategies.base import GPStrategy


class GPLevelSet(GPStrategy):
    name = "gp-levelset"
    needs_level = True

    def acquisition(self, mu, sd):
        return BETA * sd - abs(mu - self.h)
