"""The slave's force reading, and a lumped slave: the PSM's shaft axis pressing one element.

The slave in the MuJoCo scene is :class:`tissuesim.drivers.teleop.TeleopDriver`
(the PSM on the distributed tissue). :class:`LumpedSlave` stands in for it
where a study or a delay sweep needs thousands of runs: the PSM's insertion
axis as one mass on its position servo, with the dVRK's gains and the same
servo law as :class:`tissuesim.drivers.servo.ArmServo` (velocity, integral
and load feed-forward), pressing a :class:`~tissuesim.teleop.contact.ContactElement`.
Along the shaft of an RCM arm only the insertion moves (docs/psm.md), so the
axis is the arm's motion in the study's 1-DoF palpation; what it omits is the
coupling to the other joints and the distributed surface.

Both slaves report the force as the study's sensor did: quantised to the
OptoForce's resolution.
"""

from tissuesim.arm import psm
from tissuesim.drivers.servo import INTEGRAL_RATE
from tissuesim.rheology import ModelParams
from tissuesim.teleop.contact import ContactElement

SENSOR_RESOLUTION = 0.0025
"""[N] resolution of the slave's force sensor (the OptoForce 3-DoF sensor, thesis section
6.3.1)."""

SHAFT_MASS = (
    sum(
        psm.INERTIA[link].mass
        for link in ("insertion_link", "tool_link", "wrist_pitch_link", "wrist_yaw_link")
    )
    + psm.SERVO["insertion"].armature
)
"""[kg] mass moved by the insertion joint: the links beyond it and its armature (the MuJoCo
model's values, tissuesim.arm.psm; the indenter's 12 g are left out)."""


def sensor_reading(force: float, resolution: float = SENSOR_RESOLUTION) -> float:
    """``force`` [N] as the sensor reports it (nearest multiple of ``resolution``)."""
    return resolution * round(force / resolution) if resolution > 0 else force


class LumpedSlave:
    """The PSM's insertion axis on a lumped element, stepped every ``dt`` [s].

    Args:
        tissue: lumped parameters of the element (SI).
        dt: physics step [s].
        depth: start depth of the contact point [m] (negative: above the surface).

    State after each :meth:`step`: ``depth`` [m], ``rate`` [m/s], ``force`` [N] (the
    tissue's push on the tool, what the F/T sensor measures at rest).
    """

    def __init__(self, tissue: ModelParams, dt: float, depth: float = 0.0):
        servo = psm.SERVO["insertion"]
        self.kp, self.kv, self.mass = servo.kp, servo.kv, SHAFT_MASS
        self.dt = dt
        self.element = ContactElement(tissue)
        self.depth, self.rate, self.force = depth, 0.0, 0.0
        self._cmd, self._cmd_rate = depth, 0.0
        self._integral = 0.0
        self._last_cmd: float | None = None

    def command(self, depth: float, rate: float = 0.0) -> None:
        """Set-point for the next step: ``depth`` [m], ``rate`` [m/s] (velocity feed-forward)."""
        self._cmd, self._cmd_rate = depth, rate

    def step(self) -> None:
        """One physics step: the servo (implicit in its gains and the tissue's tangent)."""
        h, m = self.dt, self.mass
        if self._last_cmd is not None:
            self._integral += (self._last_cmd - self.depth) * h
        self._last_cmd = self._cmd
        kp, kv = self.kp, self.kv
        kt = self.element.tangent
        # PD on the set-point, integral, and the load feed-forward of the measured force
        drive = (
            kp * (self._cmd - self.depth)
            + kv * self._cmd_rate
            + kp * INTEGRAL_RATE * self._integral
            + self.force
        )
        v = (m * self.rate + h * (drive - self.element.force)) / (m + h * kv + h * h * (kp + kt))
        self.depth += h * v
        self.rate = v
        self.force = self.element.step(self.depth, h)
