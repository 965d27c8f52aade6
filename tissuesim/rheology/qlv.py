"""Fung's quasi-linear viscoelasticity (QLV) with a Prony-series relaxation function.

.. math::

    F(t) = \\int_{-\\infty}^{t} G(t - s)\\, \\frac{d\\sigma_e(x(s))}{ds}\\, ds,
    \\qquad \\sigma_e(x) = A\\,(e^{B x} - 1),
    \\qquad G(t) = g_\\infty + \\sum_i g_i e^{-t / \\tau_i},\\quad G(0) = 1

(Fung, Biomechanics: Mechanical Properties of Living Tissues, 2nd ed., Springer
1993, section 7.6). The instantaneous elastic response ``sigma_e`` [N] is
exponential; the reduced relaxation function ``G`` is normalised
(``g_inf = 1 - sum g_i > 0``). Unlike every other model, the nonlinearity
acts before the relaxation, so QLV does not map onto the parallel network: it
has its own compiled step (:func:`tissuesim.rheology.kernel.qlv_run`, one
exact exponential integration per Prony term with ``sigma_e`` linear over each
step) and is simulated as a single element (fitting, validation), not as a
tissue grid.

Limit cases (tested): a linear elastic response (``B -> 0`` with ``A B = k``)
is the generalized Maxwell model ``k0 = k g_inf``, ``k_i = k g_i``,
``b_i = k g_i tau_i``; all ``g_i = 0`` is the elastic law; one term has a
closed form under a ramp.

Flat parameter names (CLI, files): ``A, B, g1..gn, tau1..taun``.
"""

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Self

import numpy as np

from tissuesim.errors import ModelValidityError, ParameterError, require_finite
from tissuesim.rheology import kernel
from tissuesim.rheology.base import ModelParams, _as_float
from tissuesim.rheology.generalized_maxwell import _branch_count
from tissuesim.rheology.network import Network


@dataclass(frozen=True)
class QuasiLinearViscoelastic(ModelParams):
    """Attributes:
    A: force scale of the elastic response [N], > 0.
    B: its exponent [1/m], > 0.
    g: Prony fractions of the reduced relaxation function, each >= 0, sum < 1.
    tau: their time constants [s], each > 0.
    """

    A: float
    B: float
    g: tuple[float, ...]
    tau: tuple[float, ...]

    name = "qlv"
    description = "Fung's quasi-linear viscoelasticity: A (exp(B x) - 1) * Prony G(t)"
    default_branches = 3
    uses_network = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "g", tuple(float(v) for v in self.g))
        object.__setattr__(self, "tau", tuple(float(v) for v in self.tau))
        if len(self.g) != len(self.tau) or not self.g:
            raise ParameterError("g", "needs n >= 1 Prony terms with one g_i and one tau_i each")
        for name, value in self.as_dict().items():
            require_finite(name, value, strict=not name.startswith("g"))
        if not self.g_inf > 0:
            raise ParameterError("g1", f"the fractions must sum below 1, got {sum(self.g)}")

    @property
    def g_inf(self) -> float:
        """Equilibrium fraction of the reduced relaxation function."""
        return 1.0 - math.fsum(self.g)

    def as_dict(self) -> dict[str, float]:
        out = {"A": self.A, "B": self.B}
        out.update({f"g{i + 1}": v for i, v in enumerate(self.g)})
        out.update({f"tau{i + 1}": v for i, v in enumerate(self.tau)})
        return out

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return ("A", "B", "g1", "tau1", "...")

    @classmethod
    def parameter_names(cls, branches: int | None = None) -> tuple[str, ...]:
        n = _branch_count(branches, cls.default_branches)
        return (
            "A",
            "B",
            *(f"g{i}" for i in range(1, n + 1)),
            *(f"tau{i}" for i in range(1, n + 1)),
        )

    @classmethod
    def area_scaled_fields(cls) -> tuple[str, ...]:
        return ("A",)

    @classmethod
    def from_dict(cls, values: Mapping[str, float]) -> Self:
        found: dict[str, dict[int, float]] = {"g": {}, "tau": {}}
        ab = {}
        for name, value in values.items():
            m = re.fullmatch(r"(g|tau)([1-9][0-9]*)", name)
            if name in ("A", "B"):
                ab[name] = _as_float(name, value)
            elif m is None:
                raise ParameterError(
                    name, f"not a parameter of {cls.name!r} (A, B, g1..gn, tau1..taun)"
                )
            else:
                found[m.group(1)][int(m.group(2))] = _as_float(name, value)
        for name in ("A", "B"):
            if name not in ab:
                raise ParameterError(name, f"missing for model {cls.name!r}")
        n = max([*found["g"], *found["tau"], 0])
        for letter, part in found.items():
            for i in range(1, n + 1):
                if i not in part:
                    raise ParameterError(f"{letter}{i}", f"missing for model {cls.name!r}")
        return cls(
            A=ab["A"],
            B=ab["B"],
            g=tuple(found["g"][i] for i in range(1, n + 1)),
            tau=tuple(found["tau"][i] for i in range(1, n + 1)),
        )

    def replace(self, **changes: float) -> Self:
        return self.from_dict({**self.as_dict(), **changes})

    def scaled(self, factor: float) -> Self:
        if not (math.isfinite(factor) and factor > 0):
            raise ParameterError("area", f"scale factor must be finite and > 0, got {factor}")
        return dataclasses.replace(self, A=self.A * factor)

    def network(self) -> Network:
        raise ParameterError(
            "model",
            "qlv does not map onto the parallel network: it is fitted and simulated "
            "as one element (QuasiLinearViscoelastic.simulate_batch), not as a tissue grid",
        )

    @property
    def is_linear(self) -> bool:
        return False

    def elastic_force(self, x: np.ndarray) -> np.ndarray:
        """The instantaneous elastic response ``sigma_e`` [N] at depths ``x`` [m]."""
        return self.A * np.expm1(self.B * np.asarray(x, dtype=float))

    @staticmethod
    def simulate_batch(
        params: list["QuasiLinearViscoelastic"], t: np.ndarray, x: np.ndarray
    ) -> np.ndarray:
        """Forces [N] ``(T, P)`` of parameter sets ``params`` (equal numbers of terms) under
        depths ``x`` [m] (``(T,)``, shared, or ``(T, P)``) at times ``t`` [s]; NaN for a
        set whose force overflows."""
        t = np.ascontiguousarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        x = np.ascontiguousarray(
            np.broadcast_to(x[:, None] if x.ndim == 1 else x, (t.size, len(params)))
        )
        col = lambda f: np.array([f(p) for p in params], dtype=float)  # noqa: E731
        g = np.ascontiguousarray(np.array([p.g for p in params], dtype=float).T)
        tau = np.ascontiguousarray(np.array([p.tau for p in params], dtype=float).T)
        out = np.empty((t.size, len(params)))
        args = (col(lambda p: p.A), col(lambda p: p.B), col(lambda p: p.g_inf), g, tau)
        if not kernel.qlv_run(t, x, *args, out):
            for j in range(len(params)):  # find the overflowing sets
                one = np.empty((t.size, 1))
                if not kernel.qlv_run(
                    t, x[:, j : j + 1].copy(), *(a[..., j : j + 1].copy() for a in args), one
                ):
                    out[:, j] = np.nan
                else:
                    out[:, j] = one[:, 0]
        return out

    def simulate(self, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Force [N] ``(T,)`` under depths ``x`` [m] at times ``t`` [s], from rest.

        Raises:
            ModelValidityError: the force overflows.
        """
        f = self.simulate_batch([self], t, x)[:, 0]
        if not np.all(np.isfinite(f)):
            raise ModelValidityError("QLV force is not finite (the exponential overflows)")
        return f


class PronyQLV(ModelParams):
    """A QLV whose reduced relaxation is given in closed form and run as Prony terms: a
    subclass gives :meth:`prony`, the :class:`QuasiLinearViscoelastic` it stands for;
    simulating is that model's."""

    def prony(self) -> QuasiLinearViscoelastic:
        raise NotImplementedError

    def network(self) -> Network:
        return self.prony().network()  # raises: QLV does not map onto the network

    @property
    def is_linear(self) -> bool:
        return False

    @staticmethod
    def simulate_batch(params: list["PronyQLV"], t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Forces [N] ``(T, P)``, as :meth:`QuasiLinearViscoelastic.simulate_batch`."""
        return QuasiLinearViscoelastic.simulate_batch([p.prony() for p in params], t, x)

    def simulate(self, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Force [N] ``(T,)`` under depths ``x`` [m] at times ``t`` [s], from rest."""
        return self.prony().simulate(t, x)
