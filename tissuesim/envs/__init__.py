"""Reinforcement-learning environments: ``gymnasium.make("tissuesim/Palpate-v0")``.

Importing this package registers the environment with Gymnasium::

    import gymnasium
    import tissuesim.envs  # noqa: F401  (registers tissuesim/Palpate-v0)

    env = gymnasium.make("tissuesim/Palpate-v0", grid=32, arm="mocap", control_period=1)

(``gymnasium.make("tissuesim.envs:tissuesim/Palpate-v0")`` imports it for you.)
:class:`~tissuesim.envs.dm.DmEnv` adapts it to ``dm_env`` for dm_control users;
:class:`~tissuesim.envs.baseline.RasterBaseline` is a scripted raster-scan policy.
The task, observations, actions and reward: :mod:`tissuesim.envs.palpate` and
docs/inclusions.md.
"""

import gymnasium

from tissuesim.envs.palpate import (
    ACTION_NAMES,
    OBS_NAMES,
    ActionError,
    InclusionPrior,
    PalpateEnv,
)

ENV_ID = "tissuesim/Palpate-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="tissuesim.envs.palpate:PalpateEnv")

__all__ = ["ACTION_NAMES", "ENV_ID", "OBS_NAMES", "ActionError", "InclusionPrior", "PalpateEnv"]
