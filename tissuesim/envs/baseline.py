"""A scripted baseline for ``tissuesim/Palpate-v0``: a raster of indentations, then the map.

The policy presses a ``cols`` x ``rows`` raster covering the prior's extent
(serpentine order): move lifted to the point, press along the shaft to
``depth`` (or until the force reaches ``force_cap``), hold ``hold`` while
averaging the force reading and the depth, lift. Then it builds the
stiffness map (mean force / mean depth per point) and reports the centre
:func:`tissuesim.detection.detect` finds (the stiffest point if nothing is
significant) as its estimate for the rest of the episode. It sees only what
the environment observes (tip, shaft, force reading, time) and what it
commanded; velocities are proportional to the remaining distance, within the
environment's limits.
"""

import numpy as np

from tissuesim import detection
from tissuesim.envs.palpate import MAX_ACROSS, MAX_ALONG, PalpateEnv, _across
from tissuesim.scan.raster import raster_points, serpentine

MOVE, PRESS, HOLD, LIFT, DONE = range(5)

GAIN = 100.0
"""[1/s] gain of the position loop on the policy's own command (not on the observed tip:
the PSM's tip lags its command and its lateral servos ring at about 8 Hz, and a loop
closed through them at 100/s diverges, measured)."""

TOLERANCE = {"mocap": 2e-5, "arm": 1e-4}
"""[m] how close the observed tip must be to a point to press there: the kinematic indenter
is exactly where it is commanded; the PSM rings by about 0.1 mm when it arrives."""


class RasterBaseline:
    """Raster-scan policy for a :class:`PalpateEnv` (module doc); call it with each
    observation, :meth:`reset` it with each episode.

    It steers its own command (the tip position its velocities add up to, clamped to the
    workspace as the environment clamps it) towards each goal, and waits for the
    observed tip to arrive before pressing.

    Args:
        env: the environment (for its patch, prior, control period and limits).
        cols, rows: the raster; spacing: between points [m] (default: the prior's extent
            covered edge to edge).
        depth: pressing depth [m] (default the environment's deepest); force_cap: stop
            pressing at this force [N] (default the environment's safe force).
        hold: averaging time [s]; lift: height while moving [m].
    """

    def __init__(
        self,
        env,
        cols: int = 5,
        rows: int = 5,
        spacing: float | None = None,
        depth: float | None = None,
        force_cap: float | None = None,
        hold: float = 0.1,
        lift: float = 3e-4,
    ):
        env = env.unwrapped
        if not isinstance(env, PalpateEnv):
            raise TypeError("RasterBaseline drives a tissuesim PalpateEnv")
        self.env = env
        extent = env.prior.extent
        if spacing is None:
            spacing = 2 * extent / max(cols - 1, rows - 1, 1)
        self.cols, self.rows, self.spacing = cols, rows, spacing
        self.points = raster_points(cols, rows, spacing)
        self.order = serpentine(cols, rows)
        self.depth = env.max_depth if depth is None else depth
        self.force_cap = env.safe_force if force_cap is None else force_cap
        self.tolerance = TOLERANCE["mocap" if env.arm is None else "arm"]
        self.hold, self.lift = hold, lift
        self.half = np.asarray(env.grid.size) / 2
        self.period = env.control_period * env.dt
        self.radius = env.indenter.size if env.indenter.kind == "sphere" else 0.0
        self.reset()

    def reset(self) -> None:
        self.j, self.phase, self.held, self.capped = 0, MOVE, [], False
        n = self.points.shape[0]
        self.force, self.depth_at = np.full(n, np.nan), np.full(n, np.nan)
        self.at = self.points.copy()  # where the probe held (its lowest point)
        self.estimate = np.zeros(2)
        self.result: detection.Detection | None = None
        self.cmd: np.ndarray | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        tip, u, f = obs[0:3].astype(float), tuple(obs[3:6].astype(float)), float(obs[8])
        if self.cmd is None:
            self.cmd = tip.copy()
        down = np.array([0.0, 0.0, -MAX_ALONG])
        v = np.zeros(3)  # commanded tip velocity, world [m/s]
        if self.phase != DONE:
            target = self.points[self.order[self.j]]
            if self.phase == MOVE:
                goal = np.array([*target, self.lift])
                v = GAIN * (goal - self.cmd)
                arrived = np.linalg.norm(goal - self.cmd) < 1e-6
                if arrived and np.linalg.norm(goal - tip) < self.tolerance:
                    self.phase = PRESS
            elif self.phase == PRESS:
                v = down
                self.capped = f >= self.force_cap
                if -tip[2] >= self.depth - 5e-5 or self.capped:
                    self.phase, self.held = HOLD, []
            elif self.phase == HOLD:
                # at the depth limit keep pressing into it (the command stays at the limit
                # while an arm's tip settles there); at the force cap, stay
                v = np.zeros(3) if self.capped else down
                low = tip - self.radius * (np.asarray(u) + [0.0, 0.0, 1.0])  # lowest point
                self.held.append((f, -low[2], low[0], low[1]))
                if len(self.held) * self.period >= self.hold - 1e-12:
                    i = self.order[self.j]
                    self.force[i], self.depth_at[i], *self.at[i] = np.mean(self.held, axis=0)
                    self.phase = LIFT
            elif self.phase == LIFT:
                v = -down
                if tip[2] >= self.lift - self.tolerance and self.cmd[2] >= self.lift:
                    self.j += 1
                    self.phase = MOVE if self.j < self.points.shape[0] else DONE
                    if self.phase == DONE:
                        self._conclude()
        e1, e2 = _across(u)
        a = np.empty(5, dtype=np.float32)
        a[0] = np.clip(v @ np.asarray(u) / MAX_ALONG, -1, 1)
        a[1] = np.clip(v @ np.asarray(e1) / MAX_ACROSS, -1, 1)
        a[2] = np.clip(v @ np.asarray(e2) / MAX_ACROSS, -1, 1)
        a[3:5] = np.clip(self.estimate / self.half, -1, 1)
        # the command moves as the environment will move it: clipped, then clamped
        moved = MAX_ALONG * float(a[0]) * np.asarray(u) + MAX_ACROSS * (
            float(a[1]) * np.asarray(e1) + float(a[2]) * np.asarray(e2)
        )
        lo, hi = self.env.workspace
        self.cmd = np.clip(self.cmd + moved * self.period, lo, hi)
        return a

    def stiffness_map(self) -> detection.StiffnessMap:
        """The map of the points pressed so far [N/m], at the positions held."""
        S = self.force / self.depth_at
        zero = np.zeros(S.size)
        return detection.StiffnessMap(
            self.at[:, 0],
            self.at[:, 1],
            S,
            zero,
            self.depth_at,
            self.force,
            (self.rows, self.cols),
            (self.spacing, self.spacing),
        )

    def _conclude(self) -> None:
        m = self.stiffness_map()
        self.result = detection.detect(m)
        if self.result.found:
            self.estimate = np.asarray(self.result.centre)
        else:
            self.estimate = self.at[int(np.nanargmax(m.stiffness))].copy()


def run_episode(env, policy: RasterBaseline, seed: int | None = None) -> dict:
    """One episode of ``policy`` in ``env``: the last step's ``info`` with the episode's
    ``return`` and ``steps``."""
    obs, info = env.reset(seed=seed)
    policy.reset()
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        done = terminated or truncated
    return {**info, "return": total, "steps": steps}
