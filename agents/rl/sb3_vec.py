"""A stable-baselines3 ``VecEnv`` over the native batch of arms.

SB3 cannot take a Gymnasium ``VectorEnv``; :class:`TwoLinkArmVecEnv` drives one
:class:`~two_link_env.vector.TwoLinkArmVectorEnv` in ``SameStep`` autoreset mode and speaks
SB3's ``VecEnv`` protocol, so ``PPO``, ``VecNormalize``, ``VecMonitor`` and ``evaluate_policy``
work on it directly, thousands of arms per compiled call::

    from agents.rl.sb3_vec import TwoLinkArmVecEnv
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecNormalize(VecMonitor(TwoLinkArmVecEnv(16, seed=0, task="random")))
    PPO("MlpPolicy", venv, seed=0).learn(10_000)

Contract (as SB3's ``DummyVecEnv``):

* ``reset()`` returns the observations only, ``(num_envs, 16)`` float32; it uses the seeds of
  :meth:`seed` (arm ``i`` gets ``seed + i``) and the options of ``set_options`` once, then
  forgets them. Without a seed the first reset draws one and records it
  (``venv.base_seed``); later resets continue each arm's generator.
* ``step_wait()`` returns ``(obs, rewards float32, dones bool, infos)``; a done arm is reset in
  the same step, its last observation is ``infos[i]["terminal_observation"]`` and
  ``infos[i]["TimeLimit.truncated"]`` is ``truncated and not terminated`` (present on every
  step). ``reset_infos[i]`` holds the arm's plant (the ``params_*`` keys of the env's info).
* ``get_attr`` / ``env_method`` read the shared vector env; per-arm attributes
  (:data:`ARM_ATTRIBUTES`) are indexed by arm. ``set_attr`` sets a shared attribute and so
  needs every index. ``env_is_wrapped`` is ``False`` for every arm: there are no Gymnasium
  wrappers; the time limit (``max_episode_steps``, default 1000) is built in.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Final

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from two_link_env.plant_info import params_info
from two_link_env.vector import TwoLinkArmVectorEnv

ARM_ATTRIBUTES: Final = ("plant_params", "np_random", "np_random_seed", "elapsed_steps")
"""Attributes of the vector env that hold one value per arm; ``get_attr`` indexes them."""


class TwoLinkArmVecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` TwoLinkArm arms stepped in one batch.

    Args:
        num_envs: Number of arms, >= 1.
        seed: Seed of the first ``reset()`` (arm ``i`` gets ``seed + i``); ``None`` draws one.
        max_episode_steps: Time limit per episode (steps), or ``None`` for none.
        num_threads: Threads of the compiled step, or ``"auto"`` (see ``TwoLinkArmVectorEnv``).
        **env_kwargs: Keywords of ``TwoLinkArmEnv`` (``task``, ``randomization``, ...).

    Examples:
        >>> from agents.rl.sb3_vec import TwoLinkArmVecEnv
        >>> venv = TwoLinkArmVecEnv(4, seed=0)
        >>> venv.reset().shape
        (4, 16)
        >>> obs, rewards, dones, infos = venv.step(np.zeros((4, 2), dtype=np.float32))
        >>> rewards.dtype, dones.shape, infos[0]["TimeLimit.truncated"]
        (dtype('float32'), (4,), False)
    """

    def __init__(
        self,
        num_envs: int = 1,
        *,
        seed: int | None = None,
        max_episode_steps: int | None = 1000,
        num_threads: int | str = 1,
        **env_kwargs: Any,
    ) -> None:
        """Build the vector env; see the class docstring."""
        venv = TwoLinkArmVectorEnv(
            num_envs,
            max_episode_steps=max_episode_steps,
            autoreset_mode=AutoresetMode.SAME_STEP,
            num_threads=num_threads,
            **env_kwargs,
        )
        self._init_from(venv)
        if seed is not None:
            self.seed(seed)

    @classmethod
    def from_vector_env(cls, venv: TwoLinkArmVectorEnv) -> TwoLinkArmVecEnv:
        """Wrap an existing vector env, which must use ``autoreset_mode="SameStep"``.

        Raises:
            TypeError: If ``venv`` is not a ``TwoLinkArmVectorEnv``.
            ValueError: If its autoreset mode is not ``SameStep``.
        """
        if not isinstance(venv, TwoLinkArmVectorEnv):
            raise TypeError(f"venv must be a TwoLinkArmVectorEnv, got {type(venv).__name__}")
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                "venv must be built with autoreset_mode='SameStep' (SB3 resets in the same "
                f"step), got {venv.autoreset_mode.value!r}"
            )
        self = cls.__new__(cls)
        self._init_from(venv)
        return self

    def _init_from(self, venv: TwoLinkArmVectorEnv) -> None:
        self.venv = venv
        self._actions: NDArray[np.float32] | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    # -- the VecEnv protocol ---------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        """Reset every arm with the pending seeds and options; return the observations."""
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, _ = self.venv.reset(seed=seeds, options=self._batched_options())
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [self._reset_info(i) for i in range(self.num_envs)]
        return obs

    def _batched_options(self) -> dict[str, Any] | None:
        opts = self._options
        if not any(opts):
            return None
        keys = set(opts[0])
        if any(set(o) != keys for o in opts):
            raise ValueError("set_options: every arm needs the same option keys")
        batched: dict[str, Any] = {}
        for key in keys:
            values = [o[key] for o in opts]
            if key == "params":
                batched[key] = values
            else:
                batched[key] = np.array([np.asarray(v, dtype=float) for v in values])
        return batched

    def _reset_info(self, i: int) -> dict[str, Any]:
        return params_info(self.venv.plant_params[i])

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions, shape ``(num_envs, 2)``, for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every arm; done arms are reset in the same step (see the module docstring)."""
        if self._actions is None:
            raise RuntimeError("call step_async() before step_wait()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, rows, final_obs = self.venv.step_arrays(actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": False} for _ in range(self.num_envs)]
        if rows.size and final_obs is not None:  # SameStep mode: the reset arms' last obs
            for j, i in enumerate(rows.tolist()):
                infos[i]["terminal_observation"] = final_obs[j]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                self.reset_infos[i] = self._reset_info(i)
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Frames of the first arms (``render_mode="rgb_array"``), else an empty list."""
        frames = self.venv.render()
        return [] if frames is None else list(frames)

    # -- attributes ------------------------------------------------------------------------------

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """One value per index: per-arm attributes indexed, shared ones repeated.

        Raises:
            AttributeError: If the vector env has no such attribute.
        """
        idx = list(self._get_indices(indices))
        value = getattr(self.venv, attr_name)
        if attr_name in ARM_ATTRIBUTES:
            return [value[i] for i in idx]
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set a shared attribute of the vector env (all arms share it, so all indices).

        Raises:
            ValueError: If ``indices`` does not select every arm, or for a per-arm attribute.
        """
        idx = sorted(set(self._get_indices(indices)))
        if idx != list(range(self.num_envs)) or attr_name in ARM_ATTRIBUTES:
            raise ValueError(
                f"set_attr({attr_name!r}): the arms share one configuration; set it for all "
                f"{self.num_envs} indices (per-arm attributes {list(ARM_ATTRIBUTES)} are "
                "read-only)"
            )
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Call the shared vector env's method once; its result is returned for every index."""
        idx = list(self._get_indices(indices))
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """``False`` for every arm: the native batch has no Gymnasium wrappers."""
        del wrapper_class
        return [False for _ in self._get_indices(indices)]
