"""Nonlinear Wiechert element with a regularised discrete spectrum: many fixed branches.

.. math::

    F = k_0 x e^{\\kappa_0 x} + \\sum_{j=1}^{N} k_j d_j e^{\\kappa d_j},
    \\qquad \\dot d_j = \\dot x - \\frac{d_j e^{\\kappa d_j}}{\\tau_j}

the thesis's nonlinear Wiechert element (Eqs. 4.9, 4.14-4.16) with ``N`` Maxwell branches
whose relaxation times ``tau_j = b_j / k_j`` are fixed on the grid of
:func:`~tissuesim.rheology.qlv_spectrum.spectrum_times` (1 ms to the longest record,
3 per decade) and whose springs share one exponent ``kappa`` (as the nonlinear
fractional Wiechert's do). With ``kappa0`` and ``kappa`` given, a branch's extension
``d_j`` does not depend on its stiffness, so the force is linear in the non-negative
weights ``k0, k_1..k_N``: the fit (:mod:`tissuesim.fit.spectrum`) finds them by
penalised non-negative least squares with the smoothness chosen by leave-one-curve-out,
as for ``qlv-spectrum``, and the two exponents by an outer search.

It maps onto the parallel network (``b_j = k_j tau_j``; a branch of zero weight enters it
with :data:`ZERO_BRANCH` of the element's total stiffness, a force within rounding of
none, since the maps' series mixing of a buried region takes logarithms of springs), so
the compiled engine, the library, palpation's distributed tissue and the maps run it
unchanged. With ``kappa0 = kappa = 0`` it is the generalized Maxwell model on the grid.

Flat parameter names (CLI, files): ``k0, kappa0, kappa, k1..kN, tau1..tauN``.
"""

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Self

from tissuesim.errors import ParameterError, require_finite
from tissuesim.rheology.base import ModelParams, _as_float
from tissuesim.rheology.network import Network
from tissuesim.rheology.qlv_spectrum import REFERENCE_RECORD_S, refuse_branches, spectrum_times

ZERO_BRANCH = 1e-15
"""Stiffness of a zero-weight branch in the network, a fraction of ``k0 + sum k_j``."""


@dataclass(frozen=True)
class SpectrumWiechert(ModelParams):
    """Attributes:
    k0: equilibrium spring coefficient [N/m], >= 0.
    kappa0: its exponent [1/m], >= 0.
    kappa: exponent of every branch spring [1/m], >= 0.
    k: branch spring coefficients [N/m], each >= 0.
    tau: their relaxation times ``b_j / k_j`` [s], each > 0.
    """

    k0: float
    kappa0: float
    kappa: float
    k: tuple[float, ...]
    tau: tuple[float, ...]

    name = "nonlinear-wiechert-spectrum"
    description = (
        "nonlinear Wiechert with a regularised discrete spectrum (fixed log-spaced "
        "branches, non-negative weights, smoothness by leave-one-curve-out)"
    )
    regularised = True
    """The weights come from penalised non-negative least squares (:mod:`tissuesim.fit.
    spectrum`), not from the generic least squares on log-parameters."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", tuple(float(v) for v in self.k))
        object.__setattr__(self, "tau", tuple(float(v) for v in self.tau))
        if len(self.k) != len(self.tau) or not self.k:
            raise ParameterError("k", "needs n >= 1 branches with one k_j and one tau_j each")
        for name, value in self.as_dict().items():
            require_finite(name, value, strict=name.startswith("tau"))

    def as_dict(self) -> dict[str, float]:
        out = {"k0": self.k0, "kappa0": self.kappa0, "kappa": self.kappa}
        out.update({f"k{i + 1}": v for i, v in enumerate(self.k)})
        out.update({f"tau{i + 1}": v for i, v in enumerate(self.tau)})
        return out

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return ("k0", "kappa0", "kappa", "k1", "tau1", "...")

    @classmethod
    def parameter_names(cls, branches: int | None = None) -> tuple[str, ...]:
        """The names on the grid of a 100 s record (a fit names its own grid's);
        ``branches`` is refused: the grid's rule sets the number of branches."""
        if branches is not None:
            refuse_branches(cls.name, "branches")
        n = spectrum_times(REFERENCE_RECORD_S).size
        idx = range(1, n + 1)
        return ("k0", "kappa0", "kappa", *(f"k{i}" for i in idx), *(f"tau{i}" for i in idx))

    @classmethod
    def complexity(cls) -> int:
        """``k0``, the two exponents and the weights of a 100 s record's grid."""
        return 3 + spectrum_times(REFERENCE_RECORD_S).size

    @classmethod
    def from_dict(cls, values: Mapping[str, float]) -> Self:
        found: dict[str, dict[int, float]] = {"k": {}, "tau": {}}
        scalars = {}
        for name, value in values.items():
            m = re.fullmatch(r"(k|tau)([1-9][0-9]*)", name)
            if name in ("k0", "kappa0", "kappa"):
                scalars[name] = _as_float(name, value)
            elif m is None:
                raise ParameterError(
                    name,
                    f"not a parameter of {cls.name!r} (k0, kappa0, kappa, k1..kn, tau1..taun)",
                )
            else:
                found[m.group(1)][int(m.group(2))] = _as_float(name, value)
        for name in ("k0", "kappa0", "kappa"):
            if name not in scalars:
                raise ParameterError(name, f"missing for model {cls.name!r}")
        n = max([*found["k"], *found["tau"], 0])
        for letter, part in found.items():
            for i in range(1, n + 1):
                if i not in part:
                    raise ParameterError(f"{letter}{i}", f"missing for model {cls.name!r}")
        return cls(
            **scalars,
            k=tuple(found["k"][i] for i in range(1, n + 1)),
            tau=tuple(found["tau"][i] for i in range(1, n + 1)),
        )

    def replace(self, **changes: float) -> Self:
        return self.from_dict({**self.as_dict(), **changes})

    def area_scaled_fields(self) -> tuple[str, ...]:  # type: ignore[override]
        """The flat names of the springs (``k0, k1..kN``): they scale with the area (the
        dampings ``k_j tau_j`` with them). Of a set, not of the class: ``N`` is the set's."""
        return ("k0", *(f"k{i + 1}" for i in range(len(self.k))))

    def scaled(self, factor: float) -> Self:
        if not (math.isfinite(factor) and factor > 0):
            raise ParameterError("area", f"scale factor must be finite and > 0, got {factor}")
        return dataclasses.replace(self, k0=self.k0 * factor, k=tuple(v * factor for v in self.k))

    def network(self) -> Network:
        floor = ZERO_BRANCH * math.fsum([self.k0, *self.k])
        k = tuple(kj if kj > 0 else floor for kj in self.k)
        if not all(kj > 0 for kj in k):
            raise ParameterError("k0", f"{self.name} needs a positive spring")
        return Network.single(
            k0=self.k0,
            kappa0=self.kappa0,
            k=k,
            kappa=(self.kappa,) * len(k),
            b=tuple(kj * tj for kj, tj in zip(k, self.tau, strict=True)),
        )
