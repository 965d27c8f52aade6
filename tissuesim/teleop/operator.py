"""A model of the operator's hand on the master, following an exploratory palpation intent.

The hand is a mass-spring-damper around a moving equilibrium point, the
intent (the equilibrium-point view of arm posture): along each axis

.. math::

    (m_h + m_d)\\,\\ddot x = k_h (x_i - x) + b_h (\\dot x_i - \\dot x) - b_d \\dot x - f_d,

with ``f_d`` the device's push-back (positive resisting pressing) and
``m_d, b_d`` the handle's mass and friction. Default hand values: one trial
of van Beek, Bergmann Tiest, Mugge and Kappers, "Haptic perception of force
magnitude and its relation to postural arm dynamics in 3D", Scientific
Reports 5, 18004 (2015), Fig. 3 (an arm holding a haptic handle: M = 0.554
kg, B = 6.45 N s/m, K = 135 N/m): a single example fit, so a plausible hand,
not a population mean.

The intent is an exploratory palpation, cycle by cycle (thesis section
6.4.1: participants investigated the models "by compressing and releasing
them"): the equilibrium point advances along the pressing axis at
``speed`` until the goal is reached (``depth``: the handle has travelled
``target`` [m]; ``force``: the felt push-back has reached ``target`` [N]),
stays for ``hold``, returns to the start at ``release_speed`` and rests for
``rest``. The goal is checked on the hand's state, so the intent is a
voluntary outer loop around the passive impedance: with a soft hand (135
N/m) the equilibrium point leads the hand by the force over the stiffness.
Sideways (``cartesian`` mode) the equilibrium point stays at ``lateral``.

The hand is integrated implicitly in its spring and damper (unconditionally
stable at 1 ms); the device force is the one rendered for this tick.
"""

import math
from dataclasses import dataclass

from tissuesim.errors import ParameterError, require_finite
from tissuesim.teleop.device import DeviceSpec

INTENTS = ("depth", "force")

HAND_MASS = 0.554  # [kg] van Beek et al., Sci. Rep. 2015, Fig. 3 (one trial)
HAND_DAMPING = 6.45  # [N s/m] same trial
HAND_STIFFNESS = 135.0  # [N/m] same trial


@dataclass(frozen=True)
class Hand:
    """Attributes:
    mass: [kg]; damping: [N s/m]; stiffness: [N/m] of the hand around its intent.
    """

    mass: float = HAND_MASS
    damping: float = HAND_DAMPING
    stiffness: float = HAND_STIFFNESS

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "stiffness"):
            require_finite(name, getattr(self, name))


@dataclass(frozen=True)
class Intent:
    """An exploratory palpation, in master units.

    Attributes:
        kind: ``depth`` (press until the handle has travelled ``target`` [m]) or
            ``force`` (press until the felt push-back is ``target`` [N]).
        target: [m] or [N].
        speed: advance of the intent while pressing [m/s].
        hold: time held once the goal is reached [s].
        release_speed: return of the intent to the start [m/s].
        rest: time at the start after each cycle [s].
        cycles: press-hold-release cycles.
        lateral: sideways position of the intent (x, y) [m] (``cartesian`` mode).
    """

    kind: str = "depth"
    target: float = 0.135
    speed: float = 0.1
    hold: float = 2.0
    release_speed: float = 0.2
    rest: float = 0.5
    cycles: int = 1
    lateral: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.kind not in INTENTS:
            raise ParameterError("intent", f"unknown intent {self.kind!r} (known: depth, force)")
        for name in ("target", "speed", "release_speed"):
            require_finite(name, getattr(self, name))
        for name in ("hold", "rest"):
            require_finite(name, getattr(self, name), strict=False)
        if not (isinstance(self.cycles, int) and self.cycles >= 1):
            raise ParameterError("cycles", f"must be an integer >= 1, got {self.cycles}")
        if not all(math.isfinite(v) for v in self.lateral):
            raise ParameterError("lateral", f"must be finite, got {self.lateral}")

    def duration_bound(self, travel: float) -> float:
        """An upper bound [s] on the whole exploration for a handle of ``travel`` [m]
        (pressing can stop early; it never goes beyond the travel)."""
        one = travel / self.speed + self.hold + travel / self.release_speed + self.rest
        return self.cycles * one + 0.5


class Operator:
    """The hand on the handle, stepped every ``dt`` [s].

    State (master frame, from the start): ``travel`` [m] and ``rate`` [m/s] along
    the pressing axis, ``x, y`` [m] sideways; ``felt`` [N] the last push-back;
    ``phase`` one of press, hold, release, rest, done.
    """

    def __init__(self, intent: Intent, device: DeviceSpec, dt: float, hand: Hand = Hand()):
        self.intent, self.device, self.dt, self.hand = intent, device, dt, hand
        self.mass = hand.mass + device.mass
        self.travel = self.rate = 0.0
        self.x = self.y = self.vx = self.vy = 0.0
        self.eq = 0.0  # the intent's position along the pressing axis [m]
        self.eq_rate = 0.0
        self.felt = 0.0
        self.phase = "press"
        self.cycle = 0
        self._timer = 0.0
        # the intent may lead the handle by what the hand needs to push the device's limit
        self._eq_limit = device.travel + device.force_limit / hand.stiffness

    @property
    def done(self) -> bool:
        return self.phase == "done"

    def _advance_intent(self) -> None:
        it, dt = self.intent, self.dt
        if self.phase == "press":
            reached = self.travel >= it.target if it.kind == "depth" else self.felt >= it.target
            if reached or self.eq >= self._eq_limit:
                self.phase, self._timer, self.eq_rate = "hold", 0.0, 0.0
            else:
                self.eq_rate = it.speed
        elif self.phase == "hold":
            self._timer += dt
            self.eq_rate = 0.0
            if self._timer >= it.hold:
                self.phase = "release"
        elif self.phase == "release":
            self.eq_rate = -it.release_speed
            if self.eq <= 0.0:
                self.eq, self.eq_rate = 0.0, 0.0
                self.phase, self._timer = "rest", 0.0
        elif self.phase == "rest":
            self._timer += dt
            if self._timer >= it.rest:
                self.cycle += 1
                self.phase = "press" if self.cycle < it.cycles else "done"
        self.eq = min(max(self.eq + self.eq_rate * dt, 0.0), self._eq_limit)

    def step(self, push: float, fx: float = 0.0, fy: float = 0.0) -> None:
        """One tick under the device force: ``push`` [N] along the pressing axis
        (resisting), ``fx, fy`` [N] sideways (on the hand, master frame)."""
        self.felt = push
        self._advance_intent()
        h, m, hand = self.dt, self.mass, self.hand
        k, b, bd = hand.stiffness, hand.damping, self.device.damping
        den = m + h * (b + bd) + h * h * k
        # implicit in the spring and the dampers: v1 = (m v0 + h F(x0 + h v1, v1)) / m
        self.rate = (
            m * self.rate + h * (k * (self.eq - self.travel) + b * self.eq_rate - push)
        ) / den
        self.travel += h * self.rate
        limit = self.device.travel
        if not -limit <= self.travel <= limit:  # the handle's mechanical stop
            self.travel, self.rate = math.copysign(limit, self.travel), 0.0
        if self.device.lateral:
            lx, ly = self.intent.lateral
            self.vx = (m * self.vx + h * (k * (lx - self.x) + fx)) / den
            self.vy = (m * self.vy + h * (k * (ly - self.y) + fy)) / den
            self.x += h * self.vx
            self.y += h * self.vy
