"""Parameter uncertainty from the Jacobian at the optimum (Gauss-Newton).

Residuals are taken as independent: measured noise is often correlated, so the
standard errors are lower bounds. A parameter is flagged undetermined when its
relative standard error exceeds :data:`UNDETERMINED_REL_SE` or the data leave a
direction of parameter space flat. The posterior (:mod:`tissuesim.fit.posterior`)
answers the same question without the linearisation.
"""

import numpy as np

UNDETERMINED_REL_SE = 0.5
"""Relative standard error above which a parameter counts as undetermined."""

FLAT = 1e-8
"""Singular value, relative to the largest, below which a direction is flat."""


def gauss_newton(jac: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Relative standard errors, correlation matrix and flat-direction flags.

    Gauss-Newton covariance of theta = ln p, ``s^2 (J^T J)^-1`` with
    ``s^2 = |r|^2 / (N - p)``; on log-parameters its diagonal is the squared
    relative standard error. Directions with a singular value below
    :data:`FLAT` of the largest are flat: parameters with weight on them are
    undetermined.
    """
    n, p = jac.shape
    s2 = float(r @ r) / max(n - p, 1)
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    ok = sv > FLAT * sv[0] if sv.size and sv[0] > 0 else np.zeros(p, bool)
    v = vt.T
    cov = (v[:, ok] / sv[ok] ** 2) @ v[:, ok].T * s2
    flat = np.linalg.norm(v[:, ~ok], axis=1) > 1e-3 if np.any(~ok) else np.zeros(p, bool)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sd_safe = np.where(sd > 0, sd, 1.0)
    corr = cov / np.outer(sd_safe, sd_safe)
    sd = np.where(flat, np.inf, sd)
    return sd, corr, flat


def undetermined(names, rel_se, flat) -> list[str]:
    """Names whose relative standard error exceeds the threshold, or on a flat direction."""
    return [
        n
        for n, s, fl in zip(names, rel_se, flat, strict=True)
        if fl or not s <= UNDETERMINED_REL_SE
    ]
