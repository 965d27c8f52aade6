"""Generalized Maxwell element: spring k0 parallel to n Maxwell branches
(thesis section 1.3.1; the Wiechert element is n = 2)."""

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Self

import numpy as np

from tissuesim.errors import ParameterError, require_finite
from tissuesim.rheology.base import LinearModel, Prony, _as_float


@dataclass(frozen=True)
class GeneralizedMaxwell(LinearModel):
    """``F(s)/U(s) = k0 + sum_i k_i b_i s / (b_i s + k_i)``.

    Flat parameter names (CLI, files): ``k0, k1..kn, b1..bn``.

    Attributes:
        k0: equilibrium stiffness [N/m], >= 0.
        k: branch stiffnesses [N/m], each > 0.
        b: branch dampings [N s/m], each > 0.
    """

    k0: float
    k: tuple[float, ...]
    b: tuple[float, ...]

    name = "generalized-maxwell"
    description = "k0 parallel to n Maxwell branches (k_i, b_i)"
    default_branches = 3

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", tuple(float(v) for v in self.k))
        object.__setattr__(self, "b", tuple(float(v) for v in self.b))
        if len(self.k) != len(self.b) or not self.k:
            raise ParameterError("k", "needs n >= 1 branches with one k_i and one b_i each")
        for name, value in self.as_dict().items():
            require_finite(name, value, strict=name != "k0")

    def as_dict(self) -> dict[str, float]:
        out = {"k0": self.k0}
        out.update({f"k{i + 1}": v for i, v in enumerate(self.k)})
        out.update({f"b{i + 1}": v for i, v in enumerate(self.b)})
        return out

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return ("k0", "k1", "b1", "...")

    @classmethod
    def parameter_names(cls, branches: int | None = None) -> tuple[str, ...]:
        n = _branch_count(branches, cls.default_branches)
        return ("k0", *(f"k{i}" for i in range(1, n + 1)), *(f"b{i}" for i in range(1, n + 1)))

    @classmethod
    def from_dict(cls, values: Mapping[str, float]) -> Self:
        idx: dict[str, dict[int, float]] = {"k": {}, "b": {}}
        k0 = None
        for name, value in values.items():
            m = re.fullmatch(r"([kb])([0-9]+)", name)
            if m is None or (m.group(1) == "b" and m.group(2) == "0"):
                raise ParameterError(
                    name, "not a parameter of 'generalized-maxwell' (k0, k1..kn, b1..bn)"
                )
            if name == "k0":
                k0 = _as_float(name, value)
            else:
                idx[m.group(1)][int(m.group(2))] = _as_float(name, value)
        if k0 is None:
            raise ParameterError("k0", "missing for model 'generalized-maxwell'")
        n = max([*idx["k"], *idx["b"], 0])
        for letter in "kb":
            for i in range(1, n + 1):
                if i not in idx[letter]:
                    raise ParameterError(f"{letter}{i}", "missing for model 'generalized-maxwell'")
        return cls(
            k0=k0,
            k=tuple(idx["k"][i] for i in range(1, n + 1)),
            b=tuple(idx["b"][i] for i in range(1, n + 1)),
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

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        den = np.array([1.0])
        for ki, bi in zip(self.k, self.b, strict=True):
            den = np.polymul(den, [bi, ki])
        num = self.k0 * den
        for i, (ki, bi) in enumerate(zip(self.k, self.b, strict=True)):
            others = np.array([1.0])
            for j, (kj, bj) in enumerate(zip(self.k, self.b, strict=True)):
                if j != i:
                    others = np.polymul(others, [bj, kj])
            num = np.polyadd(num, np.polymul([ki * bi, 0.0], others))
        return num, den

    def prony(self) -> Prony:
        return Prony(
            k_inf=self.k0,
            b0=0.0,
            k=self.k,
            tau=tuple(bi / ki for ki, bi in zip(self.k, self.b, strict=True)),
        )


def _branch_count(branches: int | None, default: int) -> int:
    n = default if branches is None else branches
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError("branches", f"must be a whole number >= 1, got {branches!r}")
    return n
