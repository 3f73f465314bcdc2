"""Gymnasium 1.x conformance: seeding as Gymnasium defines it, autoreset in both modes as
`SyncVectorEnv` does it, reset masks, bounded spaces, `[randomize]` drawn per episode, and the
vector env equal, bit for bit and info for info, to a `SyncVectorEnv` of lone environments."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import armlab
from armlab.gym import ArmEnv, ArmVectorEnv

strict = pytest.mark.filterwarnings("error")

# Sensor noise, so that every episode's seed shows in its observations; short, so that episodes
# end (and autoreset) within a test.
NOISY = {"timing.duration_s": 0.3}


def noisy(**more):
    return armlab.load_scenario(armlab.scenarios_dir() / "robustness" / "sensor_noise.toml", set={**NOISY, **more})


def randomized(tmp_path):
    f = tmp_path / "randomized.toml"
    paper = (armlab.scenarios_dir() / "robustness" / "sensor_noise.toml").as_posix()
    f.write_text(
        f'base = "{paper}"\n[randomize]\n"arm.masses_kg[1]" = {{ uniform = [2.0, 3.0] }}\n'
        '"io.q_noise_rad" = { log_uniform = [1e-5, 1e-3] }\n'
    )
    return armlab.load_scenario(f, set=NOISY)


def episode(env, seed=None, steps=10):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.zeros(env.action_space.shape))
        out.append(obs)
    return np.array(out)


def test_unseeded_episodes_differ_and_seeded_ones_repeat():
    env = ArmEnv(noisy())
    a, b = episode(env, seed=5), episode(env)
    assert not np.array_equal(a, b), "reset() continues the generator: another episode"
    assert not np.array_equal(b, episode(env))
    np.testing.assert_array_equal(a, episode(env, seed=5))
    # reset(seed=1) is not reset(): they were the same episode before.
    assert not np.array_equal(episode(ArmEnv(noisy()), seed=1), episode(env, seed=2))


def test_the_vector_env_seeds_each_arm_as_syncvectorenv_does():
    venv = ArmVectorEnv(3, noisy())
    obs1, _ = venv.reset(seed=9)
    obs2, _ = venv.reset()
    assert not np.array_equal(obs1, obs2)
    np.testing.assert_array_equal(obs1, venv.reset(seed=9)[0])
    # A list of seeds, and None keeping that arm's generator going.
    obs3, _ = venv.reset(seed=[9, 10, 11])
    np.testing.assert_array_equal(obs3, obs1)
    lone = [ArmEnv(noisy()) for _ in range(3)]
    for i, e in enumerate(lone):
        np.testing.assert_array_equal(obs1[i], e.reset(seed=9 + i)[0])


def test_a_reset_mask_resets_only_the_masked_arms():
    venv = ArmVectorEnv(4, noisy())
    venv.reset(seed=0)
    for _ in range(5):
        obs, *_ = venv.step(np.zeros((4, 2)))
    mask = np.array([True, False, True, False])
    after, info = venv.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(after[~mask], obs[~mask])
    assert not np.array_equal(after[mask], obs[mask])
    assert (info["_t"] == mask).all()
    # The masked arms are at t = 0 again, the others go on.
    *_, step_info = venv.step(np.zeros((4, 2)))
    np.testing.assert_allclose(step_info["t"], [0.01, 0.06, 0.01, 0.06])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.zeros(4, bool)})
    with pytest.raises(ValueError, match="options: expected only reset_mask"):
        venv.reset(options={"mask": mask})


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("which", ["noisy", "randomized"])
def test_the_vector_env_equals_a_syncvectorenv_of_lone_envs(mode, which, tmp_path):
    sc = noisy() if which == "noisy" else randomized(tmp_path)
    n = 3
    ours = ArmVectorEnv(n, sc, autoreset_mode=mode)
    ref = SyncVectorEnv([lambda: ArmEnv(sc) for _ in range(n)], autoreset_mode=mode)
    rng = np.random.default_rng(3)
    a, b = ours.reset(seed=21), ref.reset(seed=21)
    assert data_equivalence(a, b, exact=True), (a, b)
    ends = 0
    for k in range(75):  # 30 steps an episode: two autoresets and more
        act = rng.uniform(-0.02, 0.02, (n, 2))
        a, b = ours.step(act), ref.step(act)
        ends += int((a[2] | a[3]).sum())
        for x, y, what in zip(a, b, ["obs", "reward", "terminated", "truncated", "info"]):
            assert data_equivalence(x, y, exact=True), f"step {k}, {what}: {x} != {y}"
    assert ends >= 2 * n


@strict
def test_the_vector_env_made_by_gymnasium_has_bounded_batched_spaces():
    venv = gymnasium.make_vec("armlab/Arm-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(venv, ArmVectorEnv)
    assert venv.observation_space.shape == (4, 10) and venv.action_space.shape == (4, 2)
    assert np.isfinite(venv.observation_space.low).all() and (venv.action_space.high == 1).all()
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    for _ in range(20):
        obs, *_ = venv.step(venv.action_space.sample())
        assert venv.observation_space.contains(obs)


def test_an_episode_draws_its_conditions_and_says_which(tmp_path):
    env = ArmEnv(randomized(tmp_path))
    _, i1 = env.reset(seed=1)
    _, i2 = env.reset()
    _, i3 = env.reset(seed=1)
    assert set(i1["randomize"]) == {"arm.masses_kg[1]", "io.q_noise_rad"}
    assert i1["randomize"] != i2["randomize"] and i1["randomize"] == i3["randomize"]
    assert 2.0 <= i1["randomize"]["arm.masses_kg[1]"] <= 3.0
    # The drawn start pose or noise leaves those bounds open; the path's stay.
    assert np.isinf(env.observation_space.high[:2]).all() and np.isfinite(env.observation_space.high[4:]).all()
    # armlab.run draws from the scenario's seed, and says what it drew.
    run = armlab.run(randomized(tmp_path), "ct")
    assert set(run.randomize) == {"arm.masses_kg[1]", "io.q_noise_rad"}


def test_the_action_is_a_fraction_of_the_range_clipped_to_it():
    sc = armlab.load_scenario(set={"timing.duration_s": 0.1})
    env = ArmEnv(sc)
    np.testing.assert_allclose(env.action_scale_nm, [549.36, 235.44])
    limited = ArmEnv(armlab.load_scenario(armlab.scenarios_dir() / "robustness" / "torque_saturation.toml"))
    assert (limited.action_scale_nm < env.action_scale_nm).all()
    env.reset(seed=0)
    a, *_ = env.step(np.array([1.0, -1.0]))
    env.reset(seed=0)
    b, *_ = env.step(np.array([7.0, -3.0]))  # past the range: the actuators saturate
    np.testing.assert_array_equal(a, b)
