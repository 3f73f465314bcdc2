"""Gymnasium environments on armlab's rapier2d arm.

- ``ArmEnv``: one arm, registered as ``gymnasium.make("armlab/Arm-v0")``;
- ``ArmVectorEnv``: ``num_envs`` arms in one rapier world, stepped together, a
  ``gymnasium.vector.VectorEnv`` (also ``gymnasium.make_vec("armlab/Arm-v0", num_envs,
  vectorization_mode="vector_entry_point")``).

An episode is one run of the scenario with the action as its controller: each step is one
control period T, the action (N joint torques, N·m) held over its physics steps after the
scenario's actuator delay and saturation. The observation is ``[q, q̇, X_d, Ẋ_d, Ẍ_d]`` (5N
values: the sensed joints, after noise and delay, and the desired state); the reward is
−‖E‖² = −‖X_d − X‖² (m²) at the instant the step ends in. Scenario events (payloads, friction,
pulses) happen inside episodes at their times. An episode is truncated at the scenario's
duration and terminated when the run diverges (the reason is in ``info["diverged"]``).
"""

from __future__ import annotations

import numbers
from typing import Any, List, Optional, Sequence, Union

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native, load_scenario
from ._native import Scenario

ENV_ID = "armlab/Arm-v0"

__all__ = ["ENV_ID", "ArmEnv", "ArmVectorEnv", "register_envs"]

#: Most arms an ``ArmVectorEnv`` holds, and most worlds it spreads them over.
MAX_ENVS, MAX_THREADS = 1 << 16, 1024

#: Episode seeds are drawn below this bound from each arm's ``np_random``.
_SEED_BOUND = 1 << 63


def _scenario(scenario: Any) -> Scenario:
    if scenario is None:
        return load_scenario()
    if isinstance(scenario, Scenario):
        return scenario
    return load_scenario(scenario)


def _spaces(sc: Scenario):
    """The observation space (bounded where the scenario bounds it, ``observation_bounds``) and
    the action space ([-1, 1] per joint, a fraction of its actuator range)."""
    n = sc.links
    low, high = _native.observation_bounds(sc)
    obs = spaces.Box(low, high, shape=(5 * n,), dtype=np.float64)
    act = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float64)
    return obs, act


def _check_action(action: str) -> None:
    if action != "torque":
        raise ValueError(f'action: expected "torque" (joint torques in N·m), got {action!r}')


def _check_render_mode(render_mode: Optional[str]) -> None:
    if render_mode is not None and render_mode != "rgb_array":
        raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")


def _whole(value: Any, what: str, lo: int, hi: int) -> int:
    """``value`` as a whole number in [lo, hi], or a ``ValueError`` naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= int(value) <= hi:
        raise ValueError(f"{what}: expected a whole number from {lo} to {hi}, got {value!r}")
    return int(value)


def _generator(seed: Optional[int]) -> np.random.Generator:
    """A generator seeded as Gymnasium seeds ``np_random`` (``seeding.np_random``)."""
    return seeding.np_random(seed)[0]


def _draw(rng: np.random.Generator) -> int:
    """The seed of one episode (its sensor noise, and everything else random in it), drawn from
    an environment's ``np_random``: successive episodes differ, and a seeded reset repeats."""
    return int(rng.integers(0, _SEED_BOUND))


def _picture(sc: Scenario, q, t: float) -> np.ndarray:
    """The arm at joint angles ``q`` over the desired path, as an RGB array (H, W, 3)."""
    h, w, data = _native.draw_arm(sc, np.asarray(q, dtype=np.float64), float(t))
    return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3).copy()


def _no_options(options: Optional[dict]) -> None:
    if options:
        raise ValueError(f"options: ArmEnv.reset takes none, got {sorted(options)}")


class ArmEnv(gymnasium.Env):
    """One arm of ``scenario`` (a ``Scenario``, a path, or None for the paper's) in a rapier
    world of its own. The action is N joint torques, each a fraction in [-1, 1] of its joint's
    range ``action_scale_nm`` (the actuator limit, or where the scenario has none ten times the
    joint's static gravity torque), clipped there. ``reset(seed=s)`` reseeds ``np_random``, from
    which each episode draws its seed (its sensor noise); ``reset()`` continues it, so
    successive episodes differ."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, scenario: Any = None, action: str = "torque", render_mode: Optional[str] = None):
        _check_action(action)
        _check_render_mode(render_mode)
        self.scenario = _scenario(scenario)
        self.observation_space, self.action_space = _spaces(self.scenario)
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self.scenario.control_period_s))
        self._sim = _native.VecEnv(self.scenario, 1, 1)
        self.action_scale_nm = self._sim.action_scale_nm
        self._n = self.scenario.links
        self._t = 0.0
        self._running = False

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        _no_options(options)
        obs = self._sim.reset([_draw(self.np_random)])
        self._t, self._running = 0.0, True
        info: dict = {"t": 0.0}
        if self._sim.randomized:
            info["randomize"] = self._sim.draws(0)
        return obs[0].copy(), info

    def step(self, action):
        if not self._running:
            raise RuntimeError("the episode is over (or never began): call reset() first")
        if np.shape(action) != (self._n,):
            raise ValueError(f"action: expected an array of shape ({self._n},), got shape {np.shape(action)}")
        obs, rew, term, trunc, t, e, _, diverged = self._sim.step(np.reshape(action, (1, self._n)))
        self._t = float(t[0])
        self._running = not (term[0] or trunc[0])
        info = {"t": self._t, "e_norm": float(e[0])}
        if diverged:
            info["diverged"] = diverged[0][1]
        return obs[0].copy(), float(rew[0]), bool(term[0]), bool(trunc[0]), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return _picture(self.scenario, self._sim.true_q(0), self._t)


Seeds = Union[None, int, Sequence[Optional[int]]]


class ArmVectorEnv(VectorEnv):
    """``num_envs`` arms of ``scenario`` in one rapier world per thread, stepped together (one
    world step per physics step for every arm of a world), each its own episode: a
    ``gymnasium.vector.VectorEnv`` equal, arm for arm and bit for bit, to a
    ``gymnasium.vector.SyncVectorEnv`` of ``ArmEnv`` s given the same actions and seeds, in
    either autoreset mode (``autoreset_mode``: ``NEXT_STEP``, the default, or ``SAME_STEP``).

    Each arm has its own ``np_random``: ``reset(seed=s)`` seeds arm i with s + i, a list seeds
    each arm with its own (None leaves it), and every episode draws its seed from its arm's.
    ``reset(options={"reset_mask": m})`` resets only the arms ``m`` selects. The arms are spread
    over ``threads`` rapier worlds (0: one per core), stepped in parallel on armlab's thread pool
    with the GIL released, and the results are written into arrays made once (returned as they
    are with ``copy=False``, copied otherwise, as ``SyncVectorEnv`` does)."""

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 100,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        scenario: Any = None,
        action: str = "torque",
        render_mode: Optional[str] = None,
        threads: int = 0,
        autoreset_mode: Union[str, AutoresetMode] = AutoresetMode.NEXT_STEP,
        copy: bool = True,
    ):
        _check_action(action)
        _check_render_mode(render_mode)
        self.num_envs = _whole(num_envs, "num_envs", 1, MAX_ENVS)
        threads = _whole(threads, "threads", 0, MAX_THREADS)
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode: expected next_step or same_step, got {autoreset_mode!r}") from None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode: expected next_step or same_step, got {mode.value!r}")
        self.autoreset_mode = mode
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.copy = bool(copy)
        self.scenario = _scenario(scenario)
        self.single_observation_space, self.single_action_space = _spaces(self.scenario)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.metadata["render_fps"] = round(1.0 / self.scenario.control_period_s)
        self._sim = _native.VecEnv(self.scenario, self.num_envs, threads)
        self.action_scale_nm = self._sim.action_scale_nm
        self._rngs: List[Optional[np.random.Generator]] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._t = np.zeros(self.num_envs)
        self._ready = False

    def _arm_rng(self, i: int) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:
            rng = self._rngs[i] = _generator(None)
        return rng

    def _episode_seeds(self, mask: np.ndarray) -> list:
        """A new episode's seed for each arm ``mask`` selects (0 for the others)."""
        return [_draw(self._arm_rng(i)) if mask[i] else 0 for i in range(self.num_envs)]

    def _seeds(self, seed: Seeds) -> list:
        """One seed (or None) per arm, as ``SyncVectorEnv.reset`` reads ``seed``."""
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        seeds = list(seed)  # type: ignore[arg-type]
        if len(seeds) != n:
            raise ValueError(f"seed: expected an int, None or a list of {n} seeds, got a list of {len(seeds)}")
        return seeds

    def _mask(self, options: Optional[dict]) -> np.ndarray:
        """The arms a reset resets: ``options["reset_mask"]`` (checked as ``SyncVectorEnv``
        checks it), or all of them."""
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(f"options: expected only reset_mask, got {sorted(options)}")
        if mask is None:
            return np.ones(self.num_envs, dtype=bool)
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask']: expected a bool array of shape ({self.num_envs},), got {mask!r}")
        if not mask.any():
            raise ValueError("options['reset_mask']: expected at least one True value")
        if not self._ready and not mask.all():
            raise ValueError("options['reset_mask']: the first reset resets every arm")
        return mask

    def reset(self, *, seed: Seeds = None, options: Optional[dict] = None):
        seeds, mask = self._seeds(seed), self._mask(options)
        if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            super().reset(seed=int(seed))
        for i, s in enumerate(seeds):
            if s is not None and mask[i]:
                self._rngs[i] = _generator(s)
        obs = self._sim.reset(self._episode_seeds(mask), mask)
        self._ready = True
        self._autoreset[mask] = False
        self._t[mask] = 0.0
        info = self._draws({"t": np.zeros(self.num_envs), "_t": mask.copy()}, mask)
        return (obs.copy() if self.copy else obs), info

    def _draws(self, info: dict, started: np.ndarray) -> dict:
        """``info`` with the ``[randomize]`` draws of the arms that ``started`` new episodes, as
        ``SyncVectorEnv`` gathers their reset infos."""
        if self._sim.randomized:
            for i in np.flatnonzero(started):
                info = self._add_info(info, {"randomize": self._sim.draws(int(i))}, int(i))
        return info

    def step(self, actions):
        if not self._ready:
            raise RuntimeError("call reset() first")
        n = self.num_envs
        restarting = self._autoreset.copy() if self.autoreset_mode is AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        if restarting.any():
            result = self._sim.step(actions, restarting, self._episode_seeds(restarting))
        else:
            result = self._sim.step(actions)
        obs, rew, term, trunc, t, e, stepped, diverged = result
        rew, term, trunc, t = rew.copy(), term.copy(), trunc.copy(), t.copy()
        info = self._draws(_step_info(n, t, e, stepped, diverged), restarting)
        if self.autoreset_mode is AutoresetMode.SAME_STEP:
            ended = term | trunc
            if ended.any():
                final_obs = np.full(n, None, dtype=object)
                for i in np.flatnonzero(ended):
                    final_obs[i] = obs[i].copy()
                info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
                info["final_info"], info["_final_info"] = _final_info(info, ended), ended.copy()
                obs = self._sim.reset(self._episode_seeds(ended), ended)
                info = self._draws(info, ended)
                # The new episode's reset info ({"t": 0}) replaces the step's at the top level.
                t[ended] = 0.0
                for key, empty in (("e_norm", 0.0), ("diverged", None)):
                    if key in info:
                        info[key][ended], info[f"_{key}"][ended] = empty, False
                        if not info[f"_{key}"].any():
                            del info[key], info[f"_{key}"]
        self._t = t
        self._autoreset = term | trunc
        return (obs.copy() if self.copy else obs), rew, term, trunc, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(_picture(self.scenario, self._sim.true_q(i), self._t[i]) for i in range(self.num_envs))


def _step_info(n: int, t: np.ndarray, e: np.ndarray, stepped: np.ndarray, diverged: list) -> dict:
    """A step's info as ``SyncVectorEnv`` gathers ``ArmEnv`` s' infos: every arm's ``t``; the
    stepped arms' ``e_norm`` (an arm that started a new episode has the reset's info, ``t``
    alone); the reasons of the arms that diverged; each with its ``_key`` mask."""
    info = {"t": t, "_t": np.ones(n, dtype=bool)}
    if stepped.any():
        info["e_norm"], info["_e_norm"] = np.where(stepped, e, 0.0), stepped.copy()
    if diverged:
        why = np.full(n, None, dtype=object)
        for i, d in diverged:
            why[i] = d
        info["diverged"], info["_diverged"] = why, np.array([w is not None for w in why])
    return info


def _final_info(info: dict, ended: np.ndarray) -> dict:
    """The ended arms' step infos, gathered as ``SyncVectorEnv`` gathers ``final_info``."""
    out = {}
    for key in ("t", "e_norm", "diverged"):
        if key not in info:
            continue
        present = info[f"_{key}"] & ended
        if not present.any():
            continue
        values = info[key].copy()
        if values.dtype == object:
            values[~present] = None
        else:
            values[~present] = 0
        out[key], out[f"_{key}"] = values, present
    return out


def register_envs() -> None:
    """Register ``armlab/Arm-v0`` with Gymnasium (done on ``import armlab`` already)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="armlab.gym:ArmEnv",
            vector_entry_point="armlab.gym:ArmVectorEnv",
        )


register_envs()
