"""Nonlinear Wiechert element with n Maxwell branches (thesis Eqs. 4.14-4.16, any n).

.. math::

    F = K_0 x_0 e^{\\kappa_0 x_0} + \\sum_{j=1}^{n} K_j d_j e^{\\kappa_j d_j},
    \\qquad \\dot d_j = \\dot x_0 - \\frac{K_j}{b_j} d_j e^{\\kappa_j d_j}

One branch per ``(k_j, b_j, kappa_j)``; the parallel network takes any number
of branches, so the engine, its sensitivities and the fit are those of the
two-branch model, which is the case n = 2 (same network, same forces bit for
bit). More branches spread the relaxation over more time scales, as the
generalized Maxwell model does for the linear one.

Flat parameter names (CLI, files): ``k0, k1..kn, b1..bn, kappa0, kappa1..kappan``.
"""

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Self

from tissuesim.errors import ParameterError, require_finite
from tissuesim.rheology.base import ModelParams, _as_float
from tissuesim.rheology.generalized_maxwell import _branch_count
from tissuesim.rheology.network import Network


@dataclass(frozen=True)
class NonlinearWiechertN(ModelParams):
    """Attributes:
    k0: equilibrium spring coefficient K0 [N/m], > 0.
    kappa0: its exponent [1/m], >= 0.
    k: branch spring coefficients K_j [N/m], each > 0.
    b: branch dampings [N s/m], each > 0.
    kappa: branch exponents [1/m], each >= 0 (0 gives a linear spring).
    """

    k0: float
    kappa0: float
    k: tuple[float, ...]
    b: tuple[float, ...]
    kappa: tuple[float, ...]

    name = "nonlinear-wiechert-n"
    description = "nonlinear Wiechert with n exponential Maxwell branches (Eqs. 4.14-4.16)"
    default_branches = 3

    def __post_init__(self) -> None:
        for f in ("k", "b", "kappa"):
            object.__setattr__(self, f, tuple(float(v) for v in getattr(self, f)))
        if not (len(self.k) == len(self.b) == len(self.kappa)) or not self.k:
            raise ParameterError("k", "needs n >= 1 branches with one k_j, b_j, kappa_j each")
        for name, value in self.as_dict().items():
            require_finite(name, value, strict=not name.startswith("kappa"))

    @property
    def branches(self) -> int:
        return len(self.k)

    def as_dict(self) -> dict[str, float]:
        out = {"k0": self.k0}
        out.update({f"k{i + 1}": v for i, v in enumerate(self.k)})
        out.update({f"b{i + 1}": v for i, v in enumerate(self.b)})
        out["kappa0"] = self.kappa0
        out.update({f"kappa{i + 1}": v for i, v in enumerate(self.kappa)})
        return out

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return ("k0", "k1", "b1", "kappa0", "kappa1", "...")

    @classmethod
    def parameter_names(cls, branches: int | None = None) -> tuple[str, ...]:
        n = _branch_count(branches, cls.default_branches)
        idx = range(1, n + 1)
        return (
            "k0",
            *(f"k{i}" for i in idx),
            *(f"b{i}" for i in idx),
            "kappa0",
            *(f"kappa{i}" for i in idx),
        )

    @classmethod
    def from_dict(cls, values: Mapping[str, float]) -> Self:
        found: dict[str, dict[int, float]] = {"k": {}, "b": {}, "kappa": {}}
        for name, value in values.items():
            m = re.fullmatch(r"(k|b|kappa)([0-9]+)", name)
            if m is None or (m.group(1) == "b" and m.group(2) == "0"):
                raise ParameterError(
                    name,
                    f"not a parameter of {cls.name!r} (k0, kappa0, k1..kn, b1..bn, kappa1..kappan)",
                )
            found[m.group(1)][int(m.group(2))] = _as_float(name, value)
        for name in ("k0", "kappa0"):
            if 0 not in found[name[:-1]]:
                raise ParameterError(name, f"missing for model {cls.name!r}")
        n = max([i for part in found.values() for i in part], default=0)
        for letter, part in found.items():
            for i in range(1, n + 1):
                if i not in part:
                    raise ParameterError(f"{letter}{i}", f"missing for model {cls.name!r}")
        branch = lambda letter: tuple(found[letter][i] for i in range(1, n + 1))  # noqa: E731
        return cls(
            k0=found["k"][0],
            kappa0=found["kappa"][0],
            k=branch("k"),
            b=branch("b"),
            kappa=branch("kappa"),
        )

    def replace(self, **changes: float) -> Self:
        return self.from_dict({**self.as_dict(), **changes})

    def scaled(self, factor: float) -> Self:
        if not (math.isfinite(factor) and factor > 0):
            raise ParameterError("area", f"scale factor must be finite and > 0, got {factor}")
        return dataclasses.replace(
            self,
            k0=self.k0 * factor,
            k=tuple(v * factor for v in self.k),
            b=tuple(v * factor for v in self.b),
        )

    def network(self) -> Network:
        return Network.single(k0=self.k0, kappa0=self.kappa0, k=self.k, kappa=self.kappa, b=self.b)
