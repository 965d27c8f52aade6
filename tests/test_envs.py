"""tissuesim/Palpate-v0: Gymnasium's checker, seeding, the lean loop against the session,
actions and limits, bad actions and arguments, rendering, the reward, the dm_env adapter
and the scripted baseline."""

import json
import math
import os
import subprocess
import sys
import textwrap

import gymnasium
import mujoco
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils
from gymnasium.utils.env_checker import check_env

import tissuesim.envs  # noqa: F401  (registers the environment)
from tissuesim.drivers.kinematic import KinematicDriver
from tissuesim.drivers.path import ContactPath
from tissuesim.envs import ENV_ID, ActionError, InclusionPrior, PalpateEnv
from tissuesim.envs.baseline import RasterBaseline, run_episode
from tissuesim.envs.dm import DmEnv
from tissuesim.envs.palpate import MAX_ACROSS, MAX_ALONG
from tissuesim.errors import ParameterError, TissueSimError
from tissuesim.scan import IDEAL_SENSOR
from tissuesim.session import Session


def actions(n, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (n, 5)).astype(np.float32)


@pytest.mark.parametrize("arm", ["mocap", "psm"])
def test_gymnasium_makes_the_environment_and_its_checker_passes(arm):
    env = gymnasium.make(ENV_ID, arm=arm, time_budget=0.2)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs) and obs.dtype == np.float32
    assert info["inclusion_radius_m"] >= 1.5e-3
    env.close()


def test_the_same_seed_gives_the_same_episode():
    """Same seed, same actions: identical observations (sensor noise included) and rewards;
    another seed draws another inclusion."""
    env = PalpateEnv(time_budget=0.3)

    def episode(seed):
        obs, info = env.reset(seed=seed)
        trace = [obs]
        for a in actions(300):
            obs, r, *_ = env.step(a)
            trace.append(np.append(obs, r))
        return info, np.concatenate(trace)

    (info_a, a), (_, b), (info_c, _) = episode(7), episode(7), episode(8)
    assert np.array_equal(a, b)
    assert info_c["inclusion_center_m"] != info_a["inclusion_center_m"]


def test_the_kinematic_environment_is_the_session_s_physics_bit_for_bit():
    """The lean loop (MuJoCo's kinematics and the tissue, no dynamics) against a session
    run of the kinematic driver along the same tip positions, same tissue map: identical
    contact forces at every physics step."""
    env = PalpateEnv(time_budget=0.6, sensor=IDEAL_SENSOR)
    env.reset(seed=3)
    network = env.tissue.elements.network
    centre = np.array([*env.scene.spec.patch_center, 0.0])
    p, f = [np.array(env.p_des) + centre], [env.force]
    press = np.array([1.0, 0.2, -0.1, 0.0, 0.0], dtype=np.float32)
    done = False
    while not done:
        *_, done, _, info = env.step(press)
        p.append(np.array(env.p_des) + centre)
        f.append(info["force_N"])
    assert max(f) > 1e-3  # it pressed
    session = Session(env.scene.spec, network)
    path = ContactPath(env.dt * np.arange(len(p)), np.array(p))
    rec = session.run(KinematicDriver(path))
    assert np.array_equal(rec["contact_force_N"], np.array(f))


def test_the_arm_environment_steps_mujoco_as_the_session_does():
    """The PSM's two half-steps around the tissue (no passive callback) against MuJoCo's
    whole step with the tissue as its callback, the same servo commands: identical joint
    trajectories through 0.2 s of pressing (up to 3.5 mN)."""
    env = PalpateEnv(arm="psm", time_budget=0.7, sensor=IDEAL_SENSOR)
    env.reset(seed=2)
    ctrl, qpos, contact = [], [], []
    for a in np.tile([1.0, 0.3, 0.0, 0.0, 0.0], (700, 1)).astype(np.float32):
        env.step(a)
        ctrl.append(env.data.ctrl.copy())
        qpos.append(env.data.qpos.copy())
        contact.append(env.tissue.contact_force)
    assert max(contact) > 3e-3
    replay = PalpateEnv(arm="psm", time_budget=0.7, sensor=IDEAL_SENSOR)
    replay.reset(seed=2)
    m, d = replay.model, replay.data
    with replay.tissue.attached():
        for k, c in enumerate(ctrl):
            d.ctrl[:] = c
            mujoco.mj_step(m, d)
            replay.tissue.check(d)
            assert np.array_equal(d.qpos, qpos[k])


def test_actions_are_velocities_along_and_across_the_shaft_within_limits():
    """Along the shaft at full scale: 750 mm/min per step until the deepest allowed (the
    sphere's 3 mm), never deeper; across at full scale: 20 mm/s until the patch edge."""
    env = PalpateEnv(time_budget=2.0, sensor=IDEAL_SENSOR)
    obs, _ = env.reset(seed=0)
    z = [obs[2]]
    for _ in range(800):
        obs, *_ = env.step(np.array([1, 0, 0, 0, 0], dtype=np.float32))
        z.append(obs[2])
    steps = -np.diff(np.array(z, dtype=float))
    assert steps[:100] == pytest.approx(MAX_ALONG * env.dt, rel=1e-4)  # float32 observations
    assert min(z) == pytest.approx(-env.max_depth, abs=1e-9)
    for _ in range(700):
        obs, *_ = env.step(np.array([-1, 1, 0, 0, 0], dtype=np.float32))
    assert obs[0] == pytest.approx(0.01, abs=1e-9)  # held at the patch edge
    assert env.p_des[1] == pytest.approx(0.0) and MAX_ACROSS == 0.02


def test_a_control_period_runs_that_many_physics_steps():
    a = np.array([1.0, 0.1, 0.0, 0.0, 0.0], dtype=np.float32)
    fine, coarse = PalpateEnv(control_period=1), PalpateEnv(control_period=10)
    fine.reset(seed=4)
    coarse.reset(seed=4)
    for _ in range(30):
        for _ in range(10):
            *_, info_fine = fine.step(a)
        obs, *_, info_coarse = coarse.step(a)
    assert obs[9] == pytest.approx(0.3) and coarse.steps == 300
    assert info_coarse["force_N"] == info_fine["force_N"]  # the same physics


def test_the_reward_penalises_excess_force_and_scores_the_estimate():
    """Per step ``-(F - F_safe) / F_safe * dt`` above the safe force (achieved to 1e-15),
    a force beyond the limit ends the episode with -1, and at the time budget the estimate
    scores ``exp(-(e / r)^2)``: 1 on the centre."""
    env = PalpateEnv(time_budget=1.0, safe_force=1e-3, sensor=IDEAL_SENSOR)
    _, info = env.reset(seed=5)
    cx, cy = info["inclusion_center_m"]
    half = env.grid.size[0] / 2
    hunt = np.array([0, cx / 0.005, cy / 0.005, 0, 0], dtype=np.float32)
    for _ in range(250):  # over the inclusion (a P-step towards it), then press
        p = env.p_des
        hunt[1:3] = np.clip(
            [(cx - p[0]) / (MAX_ACROSS * env.dt), (cy - p[1]) / (MAX_ACROSS * env.dt)], -1, 1
        )
        env.step(hunt)
    est = np.array([1, 0, 0, cx / half, cy / half], dtype=np.float32)
    rewards, forces, done = [], [], False
    while not done:
        _, r, done, truncated, info = env.step(est)
        rewards.append(r)
        forces.append(info["force_N"])
    assert not truncated
    expected = -np.maximum(np.array(forces) - 1e-3, 0) / 1e-3 * env.dt
    assert np.array(rewards[:-1]) == pytest.approx(expected[:-1], abs=1e-15)
    assert min(rewards) < 0
    assert rewards[-1] - expected[-1] == pytest.approx(1.0, abs=1e-6)  # the estimate's score
    harsh = PalpateEnv(time_budget=5.0, force_limit=2e-3, sensor=IDEAL_SENSOR)
    harsh.reset(seed=5)
    for _ in range(3000):
        _, r, done, _, info = harsh.step(np.array([1, 0, 0, 0, 0], dtype=np.float32))
        if done:
            break
    assert done and info["force_N"] > 2e-3 and r <= -1.0 and harsh.t < 5.0


def test_the_raster_baseline_localises_the_inclusion_in_most_episodes():
    """The scripted raster (4 x 4 points 3 mm apart, 3 mm deep, force-capped at 20 mN) on 5
    seeded episodes, 5 ms control period, 14 s: the estimate lies inside the inclusion in
    at least 4 (measured: 19 of seeds 0-19, median error 0.29 mm; the default 5 x 5 raster
    in the default 30 s: 20 of 20 with the kinematic indenter, 10 of 10 with the PSM)."""
    env = gymnasium.make(ENV_ID, control_period=5, time_budget=14.0)
    policy = RasterBaseline(env, cols=4, rows=4)
    results = [run_episode(env, policy, seed) for seed in range(5)]
    assert sum(r["success"] for r in results) >= 4
    assert all(r["return"] > 0.5 for r in results if r["success"])
    assert policy.result is not None and policy.result.found


# ------------------------------------------------- bad actions, bad arguments
@pytest.fixture(scope="module")
def small_env():
    return PalpateEnv(grid=8, time_budget=0.5, sensor=IDEAL_SENSOR)


@pytest.mark.parametrize(
    ("action", "message"),
    [
        ([np.nan, 0, 0, 0, 0], r"must be finite, got v_along=nan"),
        ([0, 0, np.inf, 0, -np.inf], r"got v_across_2=inf, estimate_y=-inf"),
        ([0.0, 0.0, 0.0], r"shape \(5,\).*got shape \(3,\)"),
        ([0.0] * 7, r"got shape \(7,\)"),
        ([[0.0] * 5], r"got shape \(1, 5\)"),
        ("fast", r"expected 5 numbers"),
    ],
)
@pytest.mark.parametrize("arm", ["mocap", "psm"])
def test_a_non_finite_or_misshapen_action_is_a_value_error_and_moves_nothing(
    arm, action, message, small_env
):
    """Before: NaN left the kinematic tip at NaN for good (the PSM raised a MuJoCo
    warning), 3 values raised IndexError and 7 were accepted. Now a ValueError naming the
    values or shape, and the episode goes on from where it was."""
    env = small_env if arm == "mocap" else _psm()
    env.reset(seed=0)
    press = np.array([1.0, 0.5, 0, 0, 0], dtype=np.float32)
    for _ in range(20):
        env.step(press)
    before = (list(env.p_des), env.steps, env.data.qpos.copy())
    with pytest.raises(ActionError, match=message) as err:
        env.step(action)
    assert isinstance(err.value, ValueError) and isinstance(err.value, TissueSimError)
    assert (list(env.p_des), env.steps) == before[:2]
    assert np.array_equal(env.data.qpos, before[2])
    obs, reward, *_ = env.step(press)  # still a working episode
    assert np.isfinite(obs).all() and math.isfinite(reward)
    assert obs[0] > 0 and env.steps == before[1] + 1


_PSM = []


def _psm() -> PalpateEnv:
    if not _PSM:  # one PSM scene for the parametrised cases (it takes 0.2 s to build)
        _PSM.append(PalpateEnv(arm="psm", grid=8, time_budget=0.5, sensor=IDEAL_SENSOR))
    return _PSM[0]


def test_a_finite_action_beyond_the_space_is_clipped_to_it(small_env):
    """Gymnasium's convention: 10 (or 1e30) moves as 1 does, -5 as -1."""
    env = small_env
    env.reset(seed=1)
    big = np.array([10.0, 1e30, -5.0, 3.0, -3.0])
    env.step(big)
    after_big = list(env.p_des)
    env.reset(seed=1)
    env.step(np.clip(big, -1, 1))
    assert env.p_des == after_big
    assert env.estimate == (env.grid.size[0] / 2, -env.grid.size[1] / 2)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"grid": 0}, "grid"),  # was ZeroDivisionError
        ({"grid": -3}, "grid"),
        ({"grid": 2.5}, "grid"),
        ({"grid": 257}, "grid"),
        ({"grid": True}, "grid"),
        ({"arm": "ur5"}, "arm"),
        ({"control_period": 0}, "control_period"),
        ({"control_period": 1.5}, "control_period"),
        ({"time_budget": 0.0}, "time_budget"),
        ({"time_budget": math.nan}, "time_budget"),
        ({"time_budget": "30s"}, "time_budget"),
        ({"indenter": "sphere"}, "indenter"),
        ({"tissue": "pork"}, "tissue"),  # the library's LookupError, as a ValueError
        ({"tissue": None}, "tissue"),
        ({"tissue": "phase2-2"}, "tissue"),  # lumped, with no area: no specific values
        ({"prior": {"extent": 0.004}}, "prior"),
        ({"prior": InclusionPrior(extent=0.009)}, "prior"),  # off the 20 mm patch
        ({"sensor": None}, "sensor"),
        ({"max_depth": 0.0}, "max_depth"),  # was silently the default
        ({"max_depth": -1e-3}, "max_depth"),
        ({"max_depth": 0.03}, "max_depth"),
        ({"max_depth": math.inf}, "max_depth"),
        ({"safe_force": 0.0}, "safe_force"),
        ({"safe_force": math.nan}, "safe_force"),
        ({"force_limit": -0.5}, "force_limit"),
        ({"w_force": -1.0}, "w_force"),
        ({"render_mode": "human"}, "render_mode"),
        ({"width": 0}, "width"),
        ({"height": 64.0}, "height"),
    ],
)
def test_a_bad_constructor_argument_is_one_value_error_naming_it(kwargs, field):
    with pytest.raises(ParameterError) as err:
        PalpateEnv(**kwargs)
    assert isinstance(err.value, ValueError) and err.value.field == field
    text = str(err.value)
    assert text.startswith(f"parameter {field!r}: ") and "\n" not in text
    value = next(iter(kwargs.values()))
    if isinstance(value, int | float | str | None):
        assert repr(value) in text or value in text  # it says what it got


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"extent": -1e-3}, "prior.extent"),
        ({"radius": (2e-3, 1e-3)}, "prior.radius"),
        ({"radius": (0.0, 1e-3)}, "prior.radius"),
        ({"ratio": (3.0, math.inf)}, "prior.ratio"),
        ({"depth": (-1e-3, 0.0)}, "prior.depth"),
        ({"transition": math.nan}, "prior.transition"),
    ],
)
def test_a_bad_inclusion_prior_is_refused_when_made(kwargs, field):
    with pytest.raises(ParameterError) as err:
        InclusionPrior(**kwargs)
    assert err.value.field == field


# ------------------------------------------------------------------ render
RENDER = textwrap.dedent("""
    import json, sys
    import gymnasium, numpy as np
    from gymnasium.utils.env_checker import check_env
    import tissuesim.envs
    env = gymnasium.make("tissuesim/Palpate-v0", render_mode="rgb_array", width=96,
                         height=64, time_budget=0.5, grid=8, arm=sys.argv[1])
    env.reset(seed=0)
    try:
        first = env.render()
    except gymnasium.error.DependencyNotInstalled as exc:
        print(json.dumps({"skip": str(exc)}))
        sys.exit(0)
    again = env.render()
    for _ in range(300):  # 6 mm across the patch
        env.step(np.array([0, 1, 0, 0, 0], dtype=np.float32))
    moved = env.render()
    check_env(env.unwrapped)  # its render check included
    print(json.dumps({"shape": first.shape, "dtype": str(first.dtype),
                      "same": bool(np.array_equal(first, again)),
                      "changed": float(np.mean(first != moved)),
                      "fps": env.unwrapped.metadata["render_fps"],
                      "spread": float(first.std())}))
""")


@pytest.mark.parametrize("arm", ["mocap", "psm"])
def test_rgb_array_renders_the_scene_offscreen(arm):
    """In a fresh process with ``MUJOCO_GL=egl``, else ``osmesa`` (MuJoCo picks its GL
    backend at import, so this process, which imported it long ago, cannot switch): an
    image of the size asked, the same for the same state, another once the tool has moved;
    Gymnasium's checker renders too. Skipped, with MuJoCo's reason, where no OpenGL
    context can be made."""
    reasons = []
    for gl in ("egl", "osmesa"):  # whichever this machine has (libEGL, libosmesa6)
        env = {**os.environ, "MUJOCO_GL": gl}
        run = subprocess.run(
            [sys.executable, "-c", RENDER, arm],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert run.returncode == 0, run.stderr
        out = json.loads(run.stdout.strip().splitlines()[-1])
        if "skip" not in out:
            break
        reasons.append(out["skip"])
    else:
        pytest.skip(" / ".join(reasons))
    assert out["shape"] == [64, 96, 3] and out["dtype"] == "uint8"
    assert out["same"] and out["changed"] > 0.002 and out["spread"] > 5  # not a blank frame
    assert out["fps"] == pytest.approx(1000.0)  # a frame per 1 ms control step


def test_render_without_an_opengl_context_says_how_to_get_one(monkeypatch):
    def no_context(*args, **kwargs):
        raise mujoco.FatalError("an OpenGL platform library has not been loaded")

    monkeypatch.setattr(mujoco, "Renderer", no_context)
    env = PalpateEnv(grid=4, time_budget=0.1, render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(gymnasium.error.DependencyNotInstalled, match="MUJOCO_GL=egl"):
        env.render()
    with pytest.warns(UserWarning, match='render_mode="rgb_array"'):
        assert PalpateEnv(grid=4, time_budget=0.1).render() is None  # no render mode


# ------------------------------------------------------------------ dm_env
class DmEnvContract(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own contract tests (specs, FIRST/MID/LAST, reset after LAST) over episodes
    of 50 steps."""

    def make_object_under_test(self):
        return DmEnv(seed=0, time_budget=0.05, grid=8)

    def make_action_sequence(self):
        yield from actions(130, seed=1)


def test_the_dm_env_adapter_replays_the_gymnasium_episode():
    dm = DmEnv(seed=9, time_budget=0.02, grid=8)
    gym_env = PalpateEnv(time_budget=0.02, grid=8)
    first = dm.reset()
    obs, _ = gym_env.reset(seed=9)
    assert first.first() and np.array_equal(first.observation, obs)
    for a in actions(20, seed=2):
        ts = dm.step(a)
        obs, r, term, *_ = gym_env.step(a)
        assert np.array_equal(ts.observation, obs) and ts.reward == r
    assert ts.last() and ts.discount == 0.0 and term
    assert dm.step(actions(1)[0]).first()  # the next step starts a new episode
    assert math.isclose(dm.observation_spec().maximum[9], 0.021, rel_tol=1e-6)
