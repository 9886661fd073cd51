"""Native batched ``TwoLinkArm-v0``: thousands of arms stepped by one compiled call.

``gymnasium.make_vec("TwoLinkArm-v0", num_envs=N, vectorization_mode="vector_entry_point",
**env_kwargs)`` returns a :class:`TwoLinkArmVectorEnv`. It packs ``N`` arms into one
:class:`~two_link_env.simulation.ArmBatch` and steps them with the same kernel as the single
env (no copied physics), so arm ``i`` of a vector env reset with ``seed=s`` follows exactly the
trajectory of ``gym.make("TwoLinkArm-v0", **env_kwargs)`` reset with ``seed=s + i`` under the same
actions, across autoresets (``tests/test_vector_env.py`` checks it bit for bit).
"""

from __future__ import annotations

import secrets
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Final

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from two_link_env import MAX_EPISODE_STEPS
from two_link_env.actions import as_actions
from two_link_env.env import STEP_INFO_KEYS, ConfigAccessors, action_space, observation_space
from two_link_env.kernel import (
    OUT,
    OUT_CONTACT,
    OUT_DDQD,
    OUT_DQ,
    OUT_DQD,
    OUT_Q,
    OUT_QD,
    OUT_TAU,
    OUT_TAU_CMD,
    OUT_TAU_DIST,
)
from two_link_env.params import ArmParams
from two_link_env.plant_info import PlantInfoArrays
from two_link_env.simulation import (
    RESET_OPTION_KEYS,
    ArmBatch,
    EnvConfig,
    EnvKwargs,
    check_seed,
    parse_options,
    sample_episode,
)

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from two_link_env.rendering import ArmRenderer

INFO_KEYS: Final = STEP_INFO_KEYS
"""Keys of every step's ``info`` (the single env's) besides the plant's
(:data:`~two_link_env.plant_info.PARAMS_INFO_KEYS`): arrays over arms, each with a ``_key``
mask."""

RENDER_ARMS: Final = 4
"""``render()`` draws at most this many arms (the first ones)."""

_PAIR_OPTIONS: Final = ("q0", "dq0", "qd")


def _as_mode(mode: str | AutoresetMode) -> AutoresetMode:
    try:
        return mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
    except ValueError:
        raise ValueError(
            f"autoreset_mode must be one of {[m.value for m in AutoresetMode]}, got {mode!r}"
        ) from None


def _count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int >= {low}, got {value!r}")
    if value < low:
        raise ValueError(f"{name} must be an int >= {low}, got {value}")
    return int(value)


def _subset(full: dict[str, Any], rows: NDArray[np.int64], n: int) -> dict[str, Any]:
    """Keep only arms ``rows`` of an all-arms info (zeros elsewhere, masks true on ``rows``)."""
    out: dict[str, Any] = {}
    mask = np.zeros(n, dtype=bool)
    mask[rows] = True
    for key, value in full.items():
        if key.startswith("_"):
            continue
        array = np.zeros_like(value)
        array[rows] = value[rows]
        out[key] = array
        out[f"_{key}"] = mask.copy()
    return out


class TwoLinkArmVectorEnv(
    # VectorEnv's one ArrayType types the rewards and the termination flags alike: NDArray[Any].
    ConfigAccessors,
    VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]],
):
    r"""``N`` independent two-link arms in one NumPy/Numba batch (a Gymnasium ``VectorEnv``).

    Each arm is a :class:`~two_link_env.env.TwoLinkArmEnv` with its own
    :class:`numpy.random.Generator`, sampled plant parameters, disturbance, target, observation
    noise, episode clock and time limit. Spaces are the single env's, batched:
    ``observation_space`` is ``Box((N, 16), float32)``, ``action_space`` ``Box(-1, 1, (N, 2))``.

    ## Seeding

    ``reset(seed=s)`` seeds arm ``i`` with ``s + i`` (as ``SyncVectorEnv`` does); a list seeds
    each arm explicitly (``None`` entries keep that arm's generator). ``seed=None`` on the first
    reset draws one base seed from the OS, records it in :attr:`base_seed` and uses
    ``base_seed + i``; :attr:`np_random_seed` holds every arm's seed. Later resets without a seed,
    and every autoreset, continue each arm's generator exactly as the single env's
    ``reset()`` does, so arm ``i`` reproduces ``gym.make(...).reset(seed=s + i)`` step for step.

    ## Autoreset

    ``autoreset_mode`` (``metadata["autoreset_mode"]``) is one of Gymnasium 1.x's modes:

    * ``"NextStep"`` (default, as Gymnasium's own vector envs): after an arm terminates or
      truncates, the next ``step`` ignores its action and resets it, returning the first
      observation with reward 0 and ``terminated = truncated = False``; its ``info`` is the reset
      info (with the new episode's plant).
    * ``"SameStep"``: the arm is reset inside the step that ended it; the returned observation is
      the new episode's first, the last one is in ``info["final_obs"]`` (object array) and its
      step info in ``info["final_info"]`` (masked as Gymnasium does). The SB3 adapter uses it.
    * ``"Disabled"``: nothing is reset automatically; call
      ``reset(options={"reset_mask": mask})`` with a boolean ``(N,)`` array.

    ## Info

    The single env's keys (:data:`INFO_KEYS`), each an array with a leading arm axis plus the
    boolean ``"_key"`` mask of Gymnasium's vector convention (``SyncVectorEnv._add_info``), so the
    ``info`` equals that of ``make_vec(..., vectorization_mode="sync")``. The plant of each arm's
    episode is in the ``params_*`` keys (:data:`~two_link_env.plant_info.PARAMS_INFO_KEYS`,
    listed on :class:`~two_link_env.env.TwoLinkArmEnv`), arrays of shape ``(N,)``; they are the
    same arrays on every step until an arm is reset (read them, do not write into them).

    ## Episode End

    Termination on numerical divergence, as the single env; truncation after
    ``max_episode_steps`` steps of an arm's episode (``gym.make``'s ``TimeLimit`` semantics:
    ``truncated`` is also set on a terminating last step). ``make_vec`` passes the registered
    limit (1000 steps); ``None`` disables it.

    ## Arguments

    ``num_envs`` (>= 1), ``max_episode_steps`` (int >= 1 or ``None``, default 1000),
    ``autoreset_mode`` (above), ``num_threads`` (most threads of the compiled step for
    batches of at least 1024 arms, >= 1 or ``"auto"`` for Numba's thread count, default 1; each
    step runs on one thread per CPU that other processes leave free, measured every 0.2 s, since
    a thread waiting for a core another process holds stalls every step;
    :attr:`threads_in_use` tells how many the last step used; results are identical for any
    count), ``render_mode``
    (``None`` or ``"rgb_array"``: ``render()`` returns frames of the first :data:`RENDER_ARMS`
    arms), and every keyword of
    :class:`~two_link_env.env.TwoLinkArmEnv` with the same meaning and validation.

    ``reset(options=...)`` takes the single env's options, either shared by all arms
    (``"qd": (q1, q2)``, ``"params": ArmParams``) or per arm (``"qd"`` of shape ``(N, 2)``,
    ``"params"`` a list of ``N``), plus ``"reset_mask"`` to reset only some arms.

    Examples:
        >>> import gymnasium as gym
        >>> import two_link_env
        >>> from two_link_env import ParamRandomization, UniformScale
        >>> envs = gym.make_vec(
        ...     "TwoLinkArm-v0", num_envs=8, vectorization_mode="vector_entry_point",
        ...     randomization=ParamRandomization(m2=UniformScale(0.5, 2.0)),
        ... )
        >>> obs, info = envs.reset(seed=0)
        >>> obs.shape, info["params_m2"].shape
        ((8, 16), (8,))
        >>> obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        >>> reward.shape, info["tau"].shape
        ((8,), (8, 2))
    """

    # An instance attribute, as Gymnasium declares it: __init__ sets the per-env render_fps.
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "render_fps": 100,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int | None = MAX_EPISODE_STEPS,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        num_threads: int | str = 1,
        render_mode: str | None = None,
        **kwargs: Unpack[EnvKwargs],
    ) -> None:
        """Build ``num_envs`` arms; every keyword is described in the class docstring."""
        self.num_envs = _count("num_envs", num_envs, 1)
        self.max_episode_steps = (
            None if max_episode_steps is None else _count("max_episode_steps", max_episode_steps, 1)
        )
        self.autoreset_mode = _as_mode(autoreset_mode)
        self.num_threads = (
            num_threads if num_threads == "auto" else _count("num_threads", num_threads, 1)
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.config = EnvConfig.from_kwargs("TwoLinkArmVectorEnv", kwargs)
        self.metadata = {
            **type(self).metadata,
            "render_fps": max(1, round(1.0 / self.config.dt)),
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._batch = ArmBatch(self.config, self.num_envs, num_threads=self.num_threads)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._seeds: list[int | None] = [None] * self.num_envs
        self.base_seed: int | None = None
        """The seed drawn by the first ``reset(seed=None)`` (arm ``i`` got ``base_seed + i``)."""
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._has_reset = False
        self._renderer: ArmRenderer | None = None
        self._plant_info = PlantInfoArrays(self.num_envs, self.config.params)
        self._stops = self.config.joint_limits is not None

    # -- properties ------------------------------------------------------------------------------

    @property
    def plant_params(self) -> tuple[ArmParams, ...]:
        """True plant of each arm's episode (analysis only; controllers must not read it)."""
        return tuple(self._batch.params)

    # One generator per arm, read-only, in place of VectorEnv's single settable one.
    @property  # type: ignore[misc]
    def np_random(self) -> tuple[np.random.Generator | None, ...]:  # type: ignore[override]
        """Each arm's generator (``None`` before its first reset)."""
        return tuple(self._rngs)

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:  # type: ignore[override]
        """Each arm's seed (``None`` before its first reset)."""
        return tuple(self._seeds)

    @property
    def threads_in_use(self) -> int:
        """Threads the compiled kernel ran on in the last step (see ``num_threads``)."""
        return self._batch.threads_in_use

    @property
    def elapsed_steps(self) -> NDArray[np.int64]:
        """Steps taken in each arm's current episode."""
        return self._batch.k.copy()

    # -- reset -----------------------------------------------------------------------------------

    def _arm_seeds(
        self, seed: int | list[int | None] | None
    ) -> tuple[list[int | None], int | None]:
        """Each arm's new seed (``None``: keep its generator) and the base seed to record.

        Pure: nothing is stored, so that a reset refused later leaves the env as it was.
        """
        n = self.num_envs
        if isinstance(seed, (list, tuple)):
            if len(seed) != n:
                raise ValueError(f"a seed list must have num_envs={n} entries, got {len(seed)}")
            seeds = [check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        else:
            base = check_seed(seed)
            seeds = [None if base is None else base + i for i in range(n)]
        base_seed = self.base_seed
        if any(s is None and self._rngs[i] is None for i, s in enumerate(seeds)):
            if base_seed is None:
                base_seed = secrets.randbits(63)
            seeds = [
                base_seed + i if s is None and self._rngs[i] is None else s
                for i, s in enumerate(seeds)
            ]
        return seeds, base_seed

    def _arm_options(self, options: dict[str, Any], rows: NDArray[np.int64]) -> list[dict]:
        """Split batched reset options into one dict per reset arm."""
        n = self.num_envs
        per_arm: list[dict[str, Any]] = [{} for _ in rows]
        for key, value in options.items():
            if key not in RESET_OPTION_KEYS:
                raise ValueError(
                    f"unknown reset option {key!r}; allowed: {[*RESET_OPTION_KEYS, 'reset_mask']}"
                )
            if key in _PAIR_OPTIONS:
                arr = np.asarray(value, dtype=object)  # values are checked by parse_options
                if arr.shape == (n, 2) and not (n == 2 and arr.ndim == 1):
                    values = [arr[i] for i in rows]
                elif arr.shape == (2,):
                    values = [arr] * len(rows)
                else:
                    raise ValueError(
                        f"reset option {key!r} must have shape (2,) (all arms) or "
                        f"(num_envs={n}, 2) (per arm), got {arr.shape}"
                    )
            elif isinstance(value, (list, tuple)):
                if len(value) != n:
                    raise ValueError(
                        f"reset option 'params' as a sequence needs num_envs={n} entries, "
                        f"got {len(value)}"
                    )
                values = [value[i] for i in rows]
            else:
                values = [value] * len(rows)
            for d, v in zip(per_arm, values, strict=True):
                d[key] = v
        return per_arm

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset all arms, or those of ``options["reset_mask"]``; see the class docstring.

        Returns:
            The observations of all arms, shape ``(N, 16)``, and the reset ``info`` of the arms
            that were reset.

        Raises:
            ValueError, TypeError: For malformed seeds (each must be ``None`` or an int >= 0),
                options or masks; the env is then left exactly as it was.
        """
        n = self.num_envs
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(n, dtype=np.int64)
        else:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(
                    f"options['reset_mask'] must be a bool numpy array of shape ({n},), got "
                    f"{getattr(mask, 'dtype', type(mask).__name__)} {np.shape(mask)}"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one arm")
            rows = np.flatnonzero(mask).astype(np.int64)
        if not self._has_reset and mask is not None and rows.size != n:
            raise RuntimeError("the first reset() must reset every arm (no reset_mask)")
        seeds, base_seed = self._arm_seeds(seed)
        arm_options = self._arm_options(options, rows) if options else None
        for arm_option in arm_options or ():
            parse_options(arm_option, self.config)  # every arm's options, before any change
        self.base_seed = base_seed
        for i in rows.tolist():
            if seeds[i] is not None:
                self._rngs[i], self._seeds[i] = seeding.np_random(int(seeds[i]))
        batch = self._batch
        batch.fresh_outputs() if mask is None else self._copy_outputs()
        self._load(rows, arm_options)
        self._autoreset[rows] = False
        self._has_reset = True
        info = self._info()
        if mask is not None:
            info = _subset(info, rows, n)
        return batch.obs, info

    def _copy_outputs(self) -> None:
        b = self._batch
        b.obs, b.out = b.obs.copy(), b.out.copy()

    def _load(
        self, rows: NDArray[np.int64], arm_options: Sequence[dict[str, Any] | None] | None = None
    ) -> None:
        """Sample new episodes for arms ``rows`` from their generators and load them."""
        b = self._batch
        if arm_options is None and b.fixed_episode is not None:
            b.load_rows(rows, None)
            self._plant_info.load(rows, b.fixed_episode.params)
            return
        opts = arm_options or [None] * len(rows)
        episodes = [
            sample_episode(self.config, self._rngs[i], o)
            for i, o in zip(rows.tolist(), opts, strict=True)
        ]
        b.load_rows(rows, episodes)
        self._plant_info.load(rows, [e.params for e in episodes])

    # -- step ------------------------------------------------------------------------------------

    def _advance(
        self, actions: NDArray[np.floating], final_info: bool
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        NDArray[np.int64],
        NDArray[np.float32] | None,
        dict[str, Any] | None,
    ]:
        """Step every arm once with the autoreset mode; the core of :meth:`step`.

        Returns:
            ``(rewards, terminated, truncated, reset_rows, final_obs, final_info)``: the arms
            reset in this call, and, in ``SameStep`` mode, the last observations of those arms
            (rows in ``reset_rows`` order) and, if asked, their last step info (masked to them).
            The observations are in ``self._batch.obs`` (a fresh array each call).
        """
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        b = self._batch
        # the arms being reset (NextStep) may send anything real, even NaN
        stepped = ~self._autoreset if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        a = as_actions(actions, (self.num_envs, 2), name="actions", stepped=stepped)
        b.fresh_outputs()
        b.action[:] = a
        final_obs = None
        final = None
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            reset_rows = np.flatnonzero(self._autoreset).astype(np.int64)
            b.step(~self._autoreset)
            self._load(reset_rows)
        else:
            b.step()
            reset_rows = np.zeros(0, dtype=np.int64)
        rewards = b.out[:, OUT.reward].copy()
        terminated = b.terminated()
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = b.k >= self.max_episode_steps
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if done.any():
                reset_rows = np.flatnonzero(done).astype(np.int64)
                final_obs = b.obs[reset_rows].copy()
                if final_info:
                    final = _subset(self._info(), reset_rows, self.num_envs)
                self._load(reset_rows)
            self._autoreset[:] = False
        else:
            self._autoreset = done
        return rewards, terminated, truncated, reset_rows, final_obs, final

    def step(
        self, actions: NDArray[np.floating]
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        """Apply one action per arm, shape ``(N, 2)``, for one control period.

        Raises:
            TypeError: If ``actions`` is not a numeric (float or int) array (strings, complex,
                bool, object).
            ValueError: On a wrong shape or a NaN/infinite action of a stepped arm. A rejected
                step changes nothing.
        """
        rewards, terminated, truncated, rows, final_obs, final = self._advance(
            actions, final_info=True
        )
        info = self._info()
        if final_obs is not None:
            n = self.num_envs
            objs = np.full(n, None, dtype=object)
            for j, i in enumerate(rows.tolist()):
                objs[i] = final_obs[j]
            mask = np.zeros(n, dtype=bool)
            mask[rows] = True
            info["final_obs"], info["_final_obs"] = objs, mask
            info["final_info"], info["_final_info"] = final, mask.copy()
        return self._batch.obs, rewards, terminated, truncated, info

    def step_arrays(
        self, actions: NDArray[np.floating]
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        NDArray[np.int64],
        NDArray[np.float32] | None,
    ]:
        """:meth:`step` without the info dict, for adapters that build their own (SB3's).

        Returns:
            ``(obs, rewards, terminated, truncated, reset_rows, final_obs)``: the arms reset in
            this call and, in ``SameStep`` mode, their last observations (rows in
            ``reset_rows`` order; ``None`` otherwise). Per-arm state is then read from
            :attr:`plant_params` and the next :meth:`step`'s info.

        Raises:
            TypeError, ValueError: As :meth:`step`.
        """
        rewards, terminated, truncated, rows, final_obs, _ = self._advance(
            actions, final_info=False
        )
        return self._batch.obs, rewards, terminated, truncated, rows, final_obs

    def _info(self) -> dict[str, Any]:
        """Info of all arms: :data:`INFO_KEYS` and the plants, each with its ``_key`` mask."""
        b = self._batch
        n = self.num_envs
        out = b.out  # fresh every step, and holds the state and time of every arm
        values = (
            out[:, OUT.t],
            out[:, OUT_Q],
            out[:, OUT_DQ],
            out[:, OUT_QD],
            out[:, OUT_DQD],
            out[:, OUT_DDQD],
            out[:, OUT_TAU],
            out[:, OUT_TAU_CMD],
            out[:, OUT_TAU_DIST],
            out[:, OUT.reward_tracking],
            out[:, OUT.reward_velocity],
            out[:, OUT.reward_control],
            out[:, OUT.reward_divergence],
            out[:, OUT.reward_limit],
            b.diverged.copy(),
            # without stops the kernel's contact counts are always 0
            out[:, OUT_CONTACT] != 0.0 if self._stops else np.zeros((n, 2), dtype=bool),
        )  # in INFO_KEYS order
        masks = np.ones((len(INFO_KEYS), n), dtype=bool)
        info: dict[str, Any] = {}
        for j, key in enumerate(INFO_KEYS):
            info[key] = values[j]
            info[f"_{key}"] = masks[j]
        info.update(self._plant_info.entries())
        return info

    # -- rendering and closing -------------------------------------------------------------------

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """Frames (``rgb_array``) of the first :data:`RENDER_ARMS` arms, or ``None``."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from two_link_env.rendering import ArmRenderer

            self._renderer = ArmRenderer(self.render_mode, fps=self.metadata["render_fps"])
        renderer = self._renderer
        return tuple(self._draw(renderer, i) for i in range(min(self.num_envs, RENDER_ARMS)))

    def _draw(self, renderer: ArmRenderer, i: int) -> NDArray[np.uint8]:
        b = self._batch
        frame = renderer.draw(
            q=b.x[i, :2], qd=b.out[i, OUT_QD], tau=b.out[i, OUT_TAU],
            max_torque=self.config.max_torque, params=b.params[i], t=float(b.k[i] * self.dt),
        )  # fmt: skip
        if frame is None:  # only "human" mode draws no frame, and the vector env has none
            raise RuntimeError(f"render mode {self.render_mode!r} gave no frame")
        return frame

    def close_extras(self, **kwargs: Any) -> None:
        """Close the renderer, if any."""
        del kwargs
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
