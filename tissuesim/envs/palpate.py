"""``tissuesim/Palpate-v0``: find a stiff inclusion by palpation, within a time budget.

Each episode draws (from the seed) a liver patch (the Table 4.6 set, 20 x 20
mm) with one stiff disc: centre uniform within :attr:`InclusionPrior.extent`,
radius uniform in :attr:`InclusionPrior.radius`, stiffness ratio log-uniform
in :attr:`InclusionPrior.ratio` (published lesion-to-healthy ratios:
docs/inclusions.md), at the surface unless a depth range is given.

Observation (``float32``, SI, 10 values): tool-tip position relative to the
patch centre (x, y, z [m]; z = 0 the undeformed surface), the tool shaft's
direction (unit vector into the tissue), the force sensor reading (x, y, z
[N], world axes, z positive pressing; the thesis's sensor model unless
``sensor`` says otherwise) and the time since the episode started [s]. The
kinematic indenter's shaft is vertical and the quasi-static tissue pushes
only vertically, so its x and y forces are 0.

Action (``float32``, 5 values in [-1, 1]): tool-tip velocity along the shaft
(positive into the tissue; x :data:`MAX_ALONG`), across it (two axes, x
:data:`MAX_ACROSS`: the first is the world x axis made perpendicular to the
shaft, the second the shaft x the first), and the current estimate of the
inclusion's centre (x, y as fractions of the patch's half-sides). The tip
stays within the workspace (the patch, 5 mm above the surface to
:attr:`PalpateEnv.max_depth` deep); the PSM's joints stay within their limits.
A finite action outside [-1, 1] is clipped to the action space (Gymnasium's
convention); a non-finite one, or one that is not 5 values, raises
:class:`ActionError` (a ``ValueError``) naming the values or the shape, before
anything moves: a NaN would otherwise stay in the tip's position for the rest
of the episode. Bad constructor arguments raise
:class:`~tissuesim.errors.ParameterError` (also a ``ValueError``) naming the
argument.

Reward: every control step ``-w_force * max(0, F - safe_force) / safe_force *
dt`` (pressing harder than needed risks the tissue; the integral of the excess
over time), ``-1`` and the end of the episode if the force exceeds
``force_limit`` (damage), and at the end of the time budget the localisation
score ``exp(-(e / r)^2)`` (``e`` the estimate's distance from the centre, ``r``
the inclusion's radius): 1 at the centre, 0.37 on its rim. ``info`` reports
``localisation_error_m`` and ``success`` (the estimate inside the inclusion).
The time budget is part of the task (the observation holds the time), so the
episode ends ``terminated``, not truncated.

The environment steps at the physics rate (1 ms): ``control_period`` physics
steps per :meth:`~PalpateEnv.step`. It is lean: one compiled scene per
environment, a new tissue per episode on it, and a loop of its own rather
than :meth:`Session.run`. The kinematic indenter needs no dynamics: each
physics step is MuJoCo's kinematics and the tissue's step. The PSM steps
MuJoCo in two halves (``mj_step1``, the tissue, ``mj_step2``: no passive
callback, so several environments live in one process); the tip's command goes
through the scene's :class:`~tissuesim.drivers.actuator.Actuator` (the mocap
body, or one Newton step of IK per physics step into the PSM's joint servos).

``render_mode="rgb_array"``: :meth:`PalpateEnv.render` returns the scene as an
RGB image (MuJoCo's offscreen renderer; without a display it needs
``MUJOCO_GL=egl`` or ``osmesa`` set before ``mujoco`` is imported:
docs/envs.md).
"""

import math
import numbers
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np

from tissuesim import library, scene
from tissuesim.drivers.actuator import Actuator
from tissuesim.errors import LibraryError, ParameterError, TissueSimError
from tissuesim.indenters import Indenter
from tissuesim.scan.sensor import OPTOFORCE_CAPACITY, THESIS_SENSOR, ForceSensorModel
from tissuesim.tissue import PATCH_SIDE, GridSpec
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Disc

MAX_ALONG = 750e-3 / 60
"""[m/s] fastest tool speed along the shaft: 750 mm/min, the fastest rate the Table 4.6
liver was measured at (thesis section 4.1.3)."""

MAX_ACROSS = 0.02
"""[m/s] fastest tool speed across the shaft (20 mm/s, the force controller's rate limit:
a plausible tool speed)."""

CEILING = 0.005
"""[m] highest the tip may go above the surface (where an episode starts)."""

ARMS = ("mocap", "psm")
MAX_GRID = 256
"""Nodes per side at most (as ``tissuesim palpate --grid``)."""
MAX_DEPTH = 0.02
"""[m] deepest ``max_depth``: the tissue's thickness (as ``tissuesim palpate``)."""

OBS_NAMES = (
    "tip_x_m",
    "tip_y_m",
    "tip_z_m",
    "shaft_x",
    "shaft_y",
    "shaft_z",
    "force_x_N",
    "force_y_N",
    "force_z_N",
    "time_s",
)
ACTION_NAMES = ("v_along", "v_across_1", "v_across_2", "estimate_x", "estimate_y")


@dataclass(frozen=True)
class InclusionPrior:
    """How episodes draw their inclusion (SI).

    Attributes:
        extent: the centre is uniform within ``[-extent, extent]`` on both axes [m].
        radius: (low, high) [m], uniform.
        ratio: (low, high) stiffness ratio to the base, log-uniform: 3 to 8.2 (Samani et
            al. 2007, malignant breast tumours 3-6 times fibroglandular tissue; Zhang et
            al. 2020, malignant liver lesions 8.2 times healthy liver by shear-wave speed
            squared; docs/inclusions.md).
        depth: (low, high) depth of the inclusion's top [m], uniform (0: at the surface).
        transition: its edge's width [m].
    """

    extent: float = 0.0045
    radius: tuple[float, float] = (0.0015, 0.0025)
    ratio: tuple[float, float] = (3.0, 8.2)
    depth: tuple[float, float] = (0.0, 0.0)
    transition: float = 0.0005

    def __post_init__(self) -> None:
        if not (_finite(self.extent) and self.extent >= 0):
            raise ParameterError("prior.extent", f"must be finite and >= 0 m, got {self.extent!r}")
        for name, low in (("radius", 0.0), ("ratio", 0.0), ("depth", None)):
            pair = getattr(self, name)
            ok = isinstance(pair, tuple) and len(pair) == 2 and all(_finite(v) for v in pair)
            if not (
                ok and pair[0] <= pair[1] and (pair[0] > low if low is not None else pair[0] >= 0)
            ):
                bound = "0 <= low" if low is None else "0 < low"
                raise ParameterError(
                    f"prior.{name}",
                    f"must be finite (low, high) with {bound} <= high, got {pair!r}",
                )
        if not (_finite(self.transition) and self.transition >= 0):
            raise ParameterError(
                "prior.transition", f"must be finite and >= 0 m, got {self.transition!r}"
            )

    def draw(self, rng: np.random.Generator) -> Disc:
        centre = rng.uniform(-self.extent, self.extent, 2)
        ratio = math.exp(rng.uniform(math.log(self.ratio[0]), math.log(self.ratio[1])))
        return Disc(
            stiffness_scale=ratio,
            transition=self.transition,
            depth=float(rng.uniform(*self.depth)),
            name="inclusion",
            center=(float(centre[0]), float(centre[1])),
            radius=float(rng.uniform(*self.radius)),
        )


class PalpateEnv(gym.Env):
    """Palpate a liver patch for its stiff inclusion (module doc).

    Args:
        grid: nodes per side of the 20 mm patch.
        arm: ``mocap`` (kinematic indenter) or ``psm``.
        control_period: physics steps (1 ms each) per environment step.
        time_budget: episode length [s].
        indenter: the probe (default a 3 mm sphere).
        tissue: library entry of the base tissue (specific values).
        prior: how inclusions are drawn.
        sensor: the force sensor (default the thesis's: 2.5 mN resolution).
        max_depth: deepest the tip may go [m] (default the sphere's radius, 3 mm: within
            the liver's measured 4 mm).
        safe_force, force_limit: [N] where the force penalty starts, and where the
            episode ends with a penalty (default 20 mN, 0.5 N).
        w_force: weight of the force penalty [1/s].
        render_mode: None or ``"rgb_array"`` (:meth:`render`).
        width, height: the rendered image's size [px].

    Raises:
        ParameterError: a bad argument (a ``ValueError``; the message names it).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1000}

    def __init__(
        self,
        grid: int = 32,
        arm: str = "mocap",
        control_period: int = 1,
        time_budget: float = 30.0,
        indenter: Indenter | None = None,
        tissue: str = "beef-liver-nonlinear-specific",
        prior: InclusionPrior | None = None,
        sensor: ForceSensorModel = THESIS_SENSOR,
        max_depth: float | None = None,
        safe_force: float = 0.02,
        force_limit: float = 0.5,
        w_force: float = 1.0,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ):
        _check_arguments(locals())
        self.render_mode, self.width, self.height = render_mode, width, height
        self.indenter = indenter or Indenter("sphere", 0.003)
        if max_depth is None:
            max_depth = self.indenter.size if self.indenter.kind == "sphere" else 0.004
        self.max_depth = float(max_depth)
        try:
            self.base = library.get(tissue).specific_params()
        except LibraryError as exc:  # a LookupError: Gymnasium users expect a ValueError
            raise ParameterError("tissue", str(exc)) from None
        self.tissue_name = tissue
        self.prior = prior or InclusionPrior()
        self.sensor = sensor
        self.control_period, self.time_budget = int(control_period), float(time_budget)
        self.safe_force, self.force_limit = float(safe_force), float(force_limit)
        self.w_force = float(w_force)
        self.grid = GridSpec(grid, grid, PATCH_SIDE / grid)
        if self.prior.extent + self.prior.radius[1] > PATCH_SIDE / 2:
            raise ParameterError(
                "prior",
                f"an inclusion (extent {self.prior.extent} m + radius "
                f"{self.prior.radius[1]} m) must fit on the {PATCH_SIDE} m patch",
            )
        spec = scene.SceneSpec(arm=arm, indenter=self.indenter, grid=self.grid, clearance=CEILING)
        self.scene = scene.build(spec)
        self.model = self.scene.compile()  # physics options: the world file's
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self._center = np.array([*spec.patch_center, 0.0])
        half = self.grid.size[0] / 2
        self._lo = (-half, -half, -self.max_depth)
        self._hi = (half, half, CEILING)
        self.actuator = Actuator(self.scene).bind(self.model, self.data)
        self.arm = self.scene.arm
        if self.arm is not None:
            ft = self.model.site(self.scene.ft_site).id
            adr = self.model.sensor("ft_force").adr[0]
            self._ft, self._R_ft = self.data.sensordata[adr : adr + 3], self.data.site_xmat[ft]
        cap = np.float32(OPTOFORCE_CAPACITY)
        end = np.float32(self.time_budget + control_period * self.dt)
        margin = 1e-3  # the arm's tip may stray from its command by its tracking error
        low = np.array(
            [*(np.array(self._lo) - margin), -1, -1, -1, -cap, -cap, -cap, 0.0], dtype=np.float32
        )
        high = np.array(
            [*(np.array(self._hi) + margin), 1, 1, 1, cap, cap, cap, end], dtype=np.float32
        )
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (5,), dtype=np.float32)
        self._obs = np.zeros(10, dtype=np.float32)
        self.inclusion: Disc | None = None
        self.tissue = None
        self._renderer: mujoco.Renderer | None = None
        # a render frame per control step
        self.metadata = {**self.metadata, "render_fps": 1.0 / (self.control_period * self.dt)}

    @property
    def workspace(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(low, high) corners [m] the commanded tip stays within, relative to the patch
        centre (the patch, from ``max_depth`` deep to :data:`CEILING` above)."""
        return self._lo, self._hi

    # ------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.inclusion = self.prior.draw(self.np_random)
        tissue_map = TissueMap(self.base, (self.inclusion,), self.tissue_name)
        m, d = self.model, self.data
        self.scene.reset_home(m, d)
        self.tissue = self.scene.tissue(m, tissue_map.network(self.grid))
        self.steps, self.t = 0, 0.0
        self.p_des = (self.actuator.tip - self._center).tolist()  # desired tip, patch frame [m]
        self.estimate = (0.0, 0.0)
        self.force = 0.0  # true pressing force of the last physics step [N]
        self._f_vec = np.zeros(3)
        self.actuator.bind(m, d)  # the servos' integral and memory from rest, at home
        if self.arm is None:
            self._tissue_step()
        else:
            mujoco.mj_forward(m, d)
            self.tissue.passive(m, d)
            mujoco.mj_forward(m, d)  # the tissue's (zero) wrench in place: tare the F/T sensor
            self._tare = self._R_ft.reshape(3, 3) @ self._ft
            self.tissue.check(d)
        return self._observe(), self._info()

    def step(self, action):
        """One control step: ``action`` (5 values, :data:`ACTION_NAMES`) held for
        ``control_period`` physics steps.

        A finite action outside [-1, 1] is clipped to the action space (Gymnasium's
        convention: a policy's Gaussian sample may overshoot). A non-finite action, or one
        of another shape, is a bug of the caller: :class:`ActionError` (a ``ValueError``)
        naming it, and the environment is left as it was.
        """
        if self.tissue is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        # the hot path runs on Python floats: numpy's per-call overhead on 3-vectors (clip,
        # cross) cost more than the tissue itself
        a = [min(max(x, -1.0), 1.0) for x in _checked_action(action)]
        u = self.actuator.axis()
        e1, e2 = _across(u)
        v = [MAX_ALONG * a[0] * u[i] + MAX_ACROSS * (a[1] * e1[i] + a[2] * e2[i]) for i in range(3)]
        hx, hy = self.grid.size[0] / 2, self.grid.size[1] / 2
        self.estimate = (a[3] * hx, a[4] * hy)
        lo, hi, dt, p = self._lo, self._hi, self.dt, self.p_des
        reward, terminated = 0.0, False
        for _ in range(self.control_period):
            for i in range(3):
                p[i] = min(max(p[i] + v[i] * dt, lo[i]), hi[i])
            if self.arm is None:
                c = self._center
                self.actuator.place((p[0] + c[0], p[1] + c[1], p[2] + c[2]))
                self.data.time += dt
                self.steps += 1
                self._tissue_step()
            else:
                self._arm_step()
            if self.force > self.safe_force:
                reward -= self.w_force * (self.force - self.safe_force) / self.safe_force * dt
            if self.force > self.force_limit:
                reward -= 1.0
                terminated = True
                break
        self.t = self.steps * dt
        info = self._info()
        if not terminated and self.t >= self.time_budget - 1e-9:
            terminated = True
            e = info["localisation_error_m"]
            reward += math.exp(-((e / self.inclusion.radius) ** 2))
        return self._observe(), float(reward), terminated, False, info

    # -------------------------------------------------------------- render
    def render(self) -> np.ndarray | None:
        """The scene (``render_mode="rgb_array"``) as an RGB image, ``height`` x ``width``
        x 3, ``uint8``: a camera 60 mm from the patch centre, looking down at 35 deg.

        MuJoCo renders offscreen through an OpenGL context: on a machine without a display
        set ``MUJOCO_GL=egl`` (or ``osmesa``) before ``mujoco`` is first imported; where no
        context can be made this raises Gymnasium's ``DependencyNotInstalled`` saying so.
        """
        if self.render_mode is None:
            gym.logger.warn(
                'render() without a render mode: make the environment with render_mode="rgb_array"'
            )
            return None
        if self._renderer is None:
            self._renderer = _renderer(self.model, self.height, self.width)
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = self._center
            cam.distance, cam.azimuth, cam.elevation = 0.06, 135.0, -35.0
            self._camera = cam
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------- physics
    def _tissue_step(self) -> None:
        """The kinematic indenter's physics at ``data.time``: kinematics, then the tissue
        (no dynamics: the indenter goes where it is put)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        self.tissue.passive(m, d)
        if self.tissue.error is not None:
            self.tissue.check(d)
        self.force = self.tissue.contact_force
        self._f_vec[2] = self.force

    def _arm_step(self) -> None:
        """One physics step of the PSM: the actuator's command towards the desired tip (a
        Newton step of IK from the last set-point, the servos), MuJoCo's two halves around
        the tissue."""
        m, d = self.model, self.data
        self.actuator.command(np.asarray(self.p_des) + self._center, self.force)
        mujoco.mj_step1(m, d)
        self.tissue.passive(m, d)
        mujoco.mj_step2(m, d)
        self.tissue.check(d)
        self.steps += 1
        f = self._R_ft.reshape(3, 3) @ self._ft - self._tare
        self._f_vec[:] = -f  # the sensor reads the tissue pushing back: pressing is +z
        self.force = float(self._f_vec[2])

    def _observe(self) -> np.ndarray:
        o = self._obs
        o[0:3] = self.actuator.tip - self._center
        o[3:6] = self.actuator.axis()
        f, sensor, cap = self._f_vec, self.sensor, OPTOFORCE_CAPACITY
        for i in range(3):
            r = float(f[i]) if sensor.ideal else sensor.measure(float(f[i]), self.np_random)
            o[6 + i] = min(max(r, -cap), cap)
        o[9] = self.t
        return o.copy()

    def _info(self) -> dict:
        c = self.inclusion.center
        e = math.hypot(self.estimate[0] - c[0], self.estimate[1] - c[1])
        inc = self.inclusion
        return {
            "localisation_error_m": e,
            "success": e <= inc.radius,
            "inclusion_center_m": c,
            "inclusion_radius_m": inc.radius,
            "stiffness_ratio": inc.stiffness_scale,
            "force_N": self.force,
        }


_MOCAP_AXES = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0))  # world x, and down x x = -y


def _across(u) -> tuple[tuple, tuple]:
    """The two across-shaft axes: world x made perpendicular to ``u``, then ``u x`` it."""
    if u == (0.0, 0.0, -1.0):
        return _MOCAP_AXES
    ux, uy, uz = u
    e = (1.0 - ux * ux, -ux * uy, -ux * uz)
    n = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    e = (e[0] / n, e[1] / n, e[2] / n)
    return e, (uy * e[2] - uz * e[1], uz * e[0] - ux * e[2], ux * e[1] - uy * e[0])


class ActionError(TissueSimError, ValueError):
    """An action that is not 5 finite numbers (a ``ValueError``, as Gymnasium users expect)."""


def _checked_action(action) -> list[float]:
    """``action`` as 5 Python floats, or an :class:`ActionError` naming what is wrong."""
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ActionError(f"action: expected 5 numbers {ACTION_NAMES}, got {action!r}") from None
    if a.shape != (5,):
        raise ActionError(f"action: expected shape (5,) {ACTION_NAMES}, got shape {a.shape}")
    if not np.isfinite(a).all():
        bad = ", ".join(
            f"{n}={v}" for n, v in zip(ACTION_NAMES, a, strict=True) if not math.isfinite(v)
        )
        raise ActionError(f"action: values must be finite, got {bad}")
    return a.tolist()


def _finite(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _whole(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _check_arguments(a: dict) -> None:
    """Every constructor argument of :class:`PalpateEnv`, or one :class:`ParameterError`
    (a ``ValueError``) naming the first bad one."""
    checks = (
        (
            "grid",
            _whole(a["grid"]) and 1 <= a["grid"] <= MAX_GRID,
            f"an integer from 1 to {MAX_GRID} (nodes per side of the patch)",
        ),
        ("arm", a["arm"] in ARMS, f"one of {ARMS}"),
        (
            "control_period",
            _whole(a["control_period"]) and a["control_period"] >= 1,
            "an integer >= 1 (physics steps per environment step)",
        ),
        ("time_budget", _finite(a["time_budget"]) and a["time_budget"] > 0, "finite and > 0 s"),
        (
            "indenter",
            a["indenter"] is None or isinstance(a["indenter"], Indenter),
            "an Indenter or None",
        ),
        ("tissue", isinstance(a["tissue"], str), "a tissue library name"),
        (
            "prior",
            a["prior"] is None or isinstance(a["prior"], InclusionPrior),
            "an InclusionPrior or None",
        ),
        ("sensor", isinstance(a["sensor"], ForceSensorModel), "a ForceSensorModel"),
        (
            "max_depth",
            a["max_depth"] is None or (_finite(a["max_depth"]) and 0 < a["max_depth"] <= MAX_DEPTH),
            f"None or finite in (0, {MAX_DEPTH}] m (the tissue's thickness)",
        ),
        ("safe_force", _finite(a["safe_force"]) and a["safe_force"] > 0, "finite and > 0 N"),
        ("force_limit", _finite(a["force_limit"]) and a["force_limit"] > 0, "finite and > 0 N"),
        ("w_force", _finite(a["w_force"]) and a["w_force"] >= 0, "finite and >= 0 [1/s]"),
        (
            "render_mode",
            a["render_mode"] in (None, *PalpateEnv.metadata["render_modes"]),
            f"None or one of {PalpateEnv.metadata['render_modes']}",
        ),
        ("width", _whole(a["width"]) and 1 <= a["width"] <= 4096, "an integer in 1..4096 [px]"),
        ("height", _whole(a["height"]) and 1 <= a["height"] <= 4096, "an integer in 1..4096 [px]"),
    )
    for name, ok, what in checks:
        if not ok:
            raise ParameterError(name, f"must be {what}, got {a[name]!r}")


def _renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """MuJoCo's offscreen renderer, or Gymnasium's ``DependencyNotInstalled`` saying why
    there is none (no OpenGL context: no display, and ``MUJOCO_GL`` not egl or osmesa)."""
    import os

    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001 - FatalError, ImportError, OSError by backend
        gl = os.environ.get("MUJOCO_GL", "")
        raise gym.error.DependencyNotInstalled(
            f"rgb_array rendering needs an OpenGL context, and MuJoCo could not make one "
            f"(MUJOCO_GL={gl!r}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__});"
            " without a display set MUJOCO_GL=egl (libEGL) or osmesa (libosmesa6) before "
            "mujoco is imported"
        ) from None
