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
    n = sc.links
    obs = spaces.Box(-np.inf, np.inf, shape=(5 * n,), dtype=np.float64)
    lim = np.asarray(sc.torque_limits(), dtype=np.float64)
    act = spaces.Box(-lim, lim, shape=(n,), dtype=np.float64)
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


class ArmEnv(gymnasium.Env):
    """One arm of ``scenario`` (a ``Scenario``, a path, or None for the paper's) in a rapier
    world of its own. ``reset(seed=s)`` reseeds ``np_random``, from which each episode draws
    its seed (its sensor noise); ``reset()`` continues it, so successive episodes differ."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, scenario: Any = None, action: str = "torque", render_mode: Optional[str] = None):
        _check_action(action)
        _check_render_mode(render_mode)
        self.scenario = _scenario(scenario)
        self.observation_space, self.action_space = _spaces(self.scenario)
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self.scenario.control_period_s))
        self._sim = _native.Env(self.scenario)
        self._t = 0.0

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        obs = self._sim.reset(_draw(self.np_random))
        self._t = 0.0
        return obs, {"t": 0.0}

    def step(self, action):
        obs, reward, terminated, truncated, info = self._sim.step(action)
        self._t = info["t"]
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return _picture(self.scenario, self._sim.true_q(), self._t)


Seeds = Union[None, int, Sequence[Optional[int]]]


class ArmVectorEnv(VectorEnv):
    """``num_envs`` arms of ``scenario`` in one rapier world, stepped together (one world step
    per physics step for every arm), each its own episode, reset on the step after it ends
    (Gymnasium's next-step autoreset). Arm i is bit-identical to an ``ArmEnv`` given the same
    actions and seeds: each arm has its own ``np_random``, and ``reset(seed=s)`` seeds arm i
    with s + i (or with ``seed[i]`` for a list), as Gymnasium's ``SyncVectorEnv`` does. The arms
    are spread over ``threads`` rapier worlds (0: one per core), stepped in parallel on armlab's
    thread pool with the GIL released."""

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
    ):
        _check_action(action)
        _check_render_mode(render_mode)
        self.num_envs = _whole(num_envs, "num_envs", 1, MAX_ENVS)
        threads = _whole(threads, "threads", 0, MAX_THREADS)
        self.scenario = _scenario(scenario)
        self.single_observation_space, self.single_action_space = _spaces(self.scenario)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self._sim = _native.VecEnv(self.scenario, self.num_envs, threads)
        self._rngs: List[Optional[np.random.Generator]] = [None] * self.num_envs
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._t = np.zeros(self.num_envs)

    def _arm_rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i] = _generator(None)
        return self._rngs[i]

    def _seeds(self, seed: Seeds) -> list:
        """One seed (or None) per arm, as ``SyncVectorEnv.reset`` reads ``seed``."""
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed: expected an int, None or a list of {n} seeds, got a list of {len(seeds)}")
        return seeds

    def reset(self, *, seed: Seeds = None, options: Optional[dict] = None):
        seeds = self._seeds(seed)
        if isinstance(seed, numbers.Integral):
            super().reset(seed=int(seed))
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = _generator(s)
        obs = self._sim.reset([_draw(self._arm_rng(i)) for i in range(self.num_envs)])
        self._done[:] = False
        self._t[:] = 0.0
        return obs, {}

    def step(self, actions):
        obs, rewards, terminated, truncated, raw = self._sim.step(actions)
        t, e = raw["t"], raw["e_norm"]
        if self._done.any():
            for i in np.flatnonzero(self._done):
                obs[i] = self._sim.reset_one(int(i), _draw(self._arm_rng(int(i))))
                t[i] = 0.0
        self._t = t
        self._done = terminated | truncated
        info = {"t": t, "_t": np.ones(self.num_envs, bool), "e_norm": e, "_e_norm": ~np.isnan(e)}
        if "diverged" in raw:
            diverged = raw["diverged"]
            info["diverged"] = np.array([d or "" for d in diverged], dtype=object)
            info["_diverged"] = np.array([d is not None for d in diverged])
        return obs, rewards, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(_picture(self.scenario, self._sim.true_q(i), self._t[i]) for i in range(self.num_envs))


def register_envs() -> None:
    """Register ``armlab/Arm-v0`` with Gymnasium (done on ``import armlab`` already)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="armlab.gym:ArmEnv",
            vector_entry_point="armlab.gym:ArmVectorEnv",
        )


register_envs()
