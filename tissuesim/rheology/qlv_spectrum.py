"""QLV with a regularised discrete relaxation spectrum: many fixed relaxation times.

.. math::

    F(t) = \\int_0^t G(t - s)\\, d\\sigma_e(x(s)),
    \\qquad \\sigma_e(x) = A\\,(e^{B x} - 1),
    \\qquad G(t) = g_\\infty + \\sum_{i=1}^{N} g_i e^{-t / \\tau_i}

(Fung's QLV, Biomechanics, 2nd ed., Springer 1993, section 7.6) with the relaxation
times ``tau_i`` fixed on a grid by a rule (:func:`spectrum_times`) and only the
non-negative weights ``g_i`` and the elastic law ``A, B`` fitted. The weights are the
discrete relaxation spectrum; the fit (:mod:`tissuesim.fit.spectrum`) finds them by
non-negative least squares with a second-difference smoothness penalty whose strength
is chosen by leave-one-curve-out: the regularised spectrum of linear rheology
(Provencher, Comput. Phys. Commun. 27, 1982, CONTIN; Honerkamp & Weese, Macromolecules
22, 1989; Baumgaertel & Winter, Rheol. Acta 28, 1989, for the discrete spectrum on
fixed times), here with Fung's exponential elastic response.

The grid rule, fixed before any data set (nothing tuned to one): the first time is
:data:`TAU_FIRST` (1 ms, the simulator's haptic step: at that step a faster term is
part of the instantaneous response; the lower end of the fractional models' grids
too), the last the longest record of the fitted curves (a slower term is, over the
data, the equilibrium ``g_inf``), :data:`PER_DECADE` terms per decade between them
(rounded to a whole number of terms, evenly spaced in ``ln tau``).

It is the Prony-series QLV (:class:`~tissuesim.rheology.qlv.QuasiLinearViscoelastic`):
the same parameters (``A, B, g1..gN, tau1..tauN``: every set names its own times, so a
fitted set simulates without the data it came from), the same exact compiled step.
Unlike that model's fractions, a weight may be 0 (the non-negativity constraint is
active on part of every fitted spectrum), and the equilibrium fraction ``g_inf`` is at
least :data:`G_INF_FLOOR`. QLV does not map onto the parallel network: the model is
fitted, validated and simulated as one element, not as a tissue grid.
"""

import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.rheology.qlv import QuasiLinearViscoelastic

TAU_FIRST = 1e-3
"""The grid's first relaxation time [s]: the simulator's 1 ms step (module docstring)."""

PER_DECADE = 3
"""Relaxation times per decade of the grid (as the fractional QLV's)."""

G_INF_FLOOR = 1e-6
"""Smallest equilibrium fraction ``g_inf`` a fit returns (QLV's ``G(inf) > 0``; a tissue
that relaxes fully within its record shows as this floor)."""

REFERENCE_RECORD_S = 100.0
"""Record [s] of the grid that :meth:`SpectrumQLV.parameter_names` counts (a fit takes
its curves' own): 1 ms to 100 s, 16 times."""


def spectrum_times(record_s: float) -> np.ndarray:
    """The grid's relaxation times [s] for curves whose longest record is ``record_s``
    [s]: from :data:`TAU_FIRST` to ``record_s``, ``round(PER_DECADE log10(record_s /
    TAU_FIRST)) + 1`` times evenly spaced in ``ln tau`` (at least 3: the smoothness
    penalty's second difference needs them).

    Raises:
        ParameterError: the record is not longer than 10 :data:`TAU_FIRST`.
    """
    if not (math.isfinite(record_s) and record_s >= 10 * TAU_FIRST):
        raise ParameterError(
            "curve",
            f"a regularised spectrum needs a record of at least {10 * TAU_FIRST:g} s "
            f"(its grid starts at {TAU_FIRST:g} s), got {record_s:g} s",
        )
    n = max(3, round(PER_DECADE * math.log10(record_s / TAU_FIRST)) + 1)
    return np.geomspace(TAU_FIRST, record_s, n)


def refuse_branches(model: str, terms: str) -> None:
    """A spectrum model's number of ``terms`` (its name for them) is set by the grid
    rule, not asked for.

    Raises:
        ParameterError: always (``branches``).
    """
    raise ParameterError(
        "branches",
        f"model {model!r} sets its number of {terms} by its grid rule "
        f"({PER_DECADE} per decade from {TAU_FIRST:g} s to the longest record)",
    )


@dataclass(frozen=True)
class SpectrumQLV(QuasiLinearViscoelastic):
    """Attributes (as :class:`QuasiLinearViscoelastic`'s):
    A: force scale of the elastic response [N], > 0.
    B: its exponent [1/m], > 0.
    g: spectrum weights (fractions of ``G(0) = 1``), each >= 0, sum < 1.
    tau: their relaxation times [s], each > 0 (a fit puts them on :func:`spectrum_times`).
    """

    name = "qlv-spectrum"
    description = (
        "QLV: A (exp(B x) - 1) with a regularised discrete spectrum (fixed log-spaced "
        "times, non-negative weights, smoothness by leave-one-curve-out)"
    )
    default_branches = None
    regularised = True
    """The weights come from penalised non-negative least squares (:mod:`tissuesim.fit.
    spectrum`): they have no Gauss-Newton standard error, and a fit of this model is not
    the generic least squares on log-parameters."""

    @classmethod
    def parameter_names(cls, branches: int | None = None) -> tuple[str, ...]:
        """The names on the grid of a :data:`REFERENCE_RECORD_S` record (a fit names its
        own grid's); ``branches`` is refused: the grid's rule sets the number of terms."""
        if branches is not None:
            refuse_branches(cls.name, "terms")
        n = spectrum_times(REFERENCE_RECORD_S).size
        return (
            "A",
            "B",
            *(f"g{i}" for i in range(1, n + 1)),
            *(f"tau{i}" for i in range(1, n + 1)),
        )

    @classmethod
    def complexity(cls) -> int:
        """``A``, ``B`` and the weights of a 100 s record's grid (the times are not fitted):
        ``fit --model all`` fits this model among the most flexible."""
        return 2 + spectrum_times(REFERENCE_RECORD_S).size

    @classmethod
    def from_weights(cls, B: float, c_inf: float, c: np.ndarray, tau: np.ndarray) -> "SpectrumQLV":
        """The model of unnormalised weights [N]: ``F = c_inf sigma(x) + sum_i c_i
        (e^(-t/tau_i) * dsigma)(t)``, ``sigma = e^(B x) - 1``; ``A = c_inf + sum c_i``,
        ``g_i = c_i / A`` (``c_inf`` > 0, ``c_i`` >= 0)."""
        c = np.asarray(c, dtype=float)
        A = math.fsum([c_inf, *c.tolist()])
        g = tuple(float(v) for v in c / A)
        return cls(A=A, B=float(B), g=g, tau=tuple(float(v) for v in tau))
