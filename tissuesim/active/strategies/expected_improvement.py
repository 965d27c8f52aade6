"""Bayesian optimisation of stiffness by expected improvement (after Yan et al., RA-L
2021, Bayesian-optimisation probing): press where the excess stiffness is expected to
beat the best so far by the most."""

import numpy as np
from scipy.special import ndtr

from tissuesim.active.strategies.base import GPStrategy

XI = 0.01
"""Exploration margin of the improvement (of ln S: 1 %)."""


class GPExpectedImprovement(GPStrategy):
    name = "gp-ei"

    def acquisition(self, mu, sd):
        best = float(mu.max())
        sd = np.maximum(sd, 1e-12)
        z = (mu - best - XI) / sd
        return (mu - best - XI) * ndtr(z) + sd * np.exp(-0.5 * z * z) / np.sqrt(2 * np.pi)
