"""The force sensor of a scan: the thesis's OptoForce resolution, optional noise, saturation.

The thesis's palpation study (chapter 6, docs/thesis.md section 9) used an
OptoForce 3-DoF sensor on the PSM: resolution 0.0025 N, nominal capacity
40 N. The thesis gives no noise figure; :data:`THESIS_SENSOR` assumes white
noise of one resolution step (2.5 mN standard deviation, our assumption: a
sensor is rarely quieter than it resolves, and noise of that size dithers the
quantisation so that averaging a hold is unbiased). A reading is

.. math::

    \\hat F = \\mathrm{clip}\\big(q \\,\\mathrm{round}((F + \\sigma n) / q), \\pm F_{max}\\big),
    \\qquad n \\sim \\mathcal N(0, 1),

one draw per physics step (1 kHz) from the scan's seeded generator.
"""

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.sensors import Column, Sensor

if TYPE_CHECKING:
    from tissuesim.session import Session

OPTOFORCE_RESOLUTION = 2.5e-3
"""[N] force resolution of the thesis's OptoForce 3-DoF sensor (thesis chapter 6)."""

OPTOFORCE_CAPACITY = 40.0
"""[N] its nominal capacity (thesis chapter 6)."""


@dataclass(frozen=True)
class ForceSensorModel:
    """What a force reading adds to the true force.

    Attributes:
        resolution: quantisation step [N] (0: none).
        noise: standard deviation of white Gaussian noise per sample [N] (0: none).
        capacity: saturation [N] (inf: none).
    """

    resolution: float = 0.0
    noise: float = 0.0
    capacity: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution) and self.resolution >= 0):
            raise ParameterError("resolution", f"must be >= 0 N, got {self.resolution}")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ParameterError("noise", f"must be >= 0 N, got {self.noise}")
        if not self.capacity > 0:
            raise ParameterError("capacity", f"must be > 0 N, got {self.capacity}")

    @property
    def ideal(self) -> bool:
        return self.resolution == 0 and self.noise == 0 and self.capacity == math.inf

    def measure(self, force, rng: np.random.Generator):
        """Readings [N] of true forces ``force`` [N] (a scalar or an array; an array draws
        its noise in order, as the same number of scalar calls would)."""
        if np.ndim(force) == 0:  # the per-step path: plain floats (20 us -> 1 us)
            f = float(force)
            if self.noise:
                f += self.noise * float(rng.standard_normal())
            if self.resolution:
                f = self.resolution * round(f / self.resolution)
            return min(max(f, -self.capacity), self.capacity)
        f = np.asarray(force, dtype=float)
        if self.noise:
            f = f + self.noise * rng.standard_normal(f.shape)
        if self.resolution:
            f = self.resolution * np.round(f / self.resolution)
        f = np.clip(f, -self.capacity, self.capacity)
        return f


IDEAL_SENSOR = ForceSensorModel()
THESIS_SENSOR = ForceSensorModel(OPTOFORCE_RESOLUTION, OPTOFORCE_RESOLUTION, OPTOFORCE_CAPACITY)
"""The thesis's sensor: 2.5 mN resolution, 40 N capacity; noise of one step (assumed)."""


def true_force(session: "Session") -> float:
    """The force a tool sensor sees [N], positive pressing: an arm's F/T sensor (tared);
    the kinematic indenter carries none, so its contact force."""
    return session.tool_force if session.scene.arm is not None else session.tissue.contact_force


class MeasuredForce(Sensor):
    """The scan's force reading (``force_measured_N``): :func:`true_force` through a
    :class:`ForceSensorModel`. :attr:`value` is the last reading, which drivers that
    react to force (a force target, the force controller) use in the next step."""

    columns = (Column("force_measured_N", "N", "forces/measured", "force sensor reading"),)

    def __init__(self, model: ForceSensorModel, rng: np.random.Generator):
        self.model, self.rng = model, rng
        self.value = 0.0

    def start(self, session: "Session") -> None:
        self.value = 0.0

    def read(self, session: "Session", out: np.ndarray) -> None:
        f = true_force(session)
        self.value = f if self.model.ideal else self.model.measure(f, self.rng)
        out[0] = self.value
