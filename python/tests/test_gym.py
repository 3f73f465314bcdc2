"""The Gymnasium environments: check_env, the registered id, the vector env's arms equal to lone
environments, events inside episodes, the picture."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import armlab
import armlab.gym
from armlab.gym import ArmEnv, ArmVectorEnv


def ct_torque(sc, obs):
    """Computed torque (eqs. 5-6) on the nominal model from an observation [q, q̇, X_d, Ẋ_d, Ẍ_d]."""
    kp, kd = sc.gains()
    m = sc.nominal_model()
    q, qd, xd_, xdd_d, xddd = np.split(obs, 5)
    J = m.J(q)
    u = xddd + kd @ (xdd_d - J @ qd) + kp @ (xd_ - m.X(q))
    j_inv = np.linalg.inv(J)
    d_star = j_inv.T @ m.D(q) @ j_inv
    h_star = j_inv.T @ m.h(q, qd) - d_star @ m.Jdot_qd(q, qd)
    return J.T @ (d_star @ u + h_star)


def ct_action(sc, obs, scale=None):
    """ct's torque as an action: a fraction of each joint's range."""
    scale = ArmEnv(sc).action_scale_nm if scale is None else scale
    return ct_torque(sc, obs) / scale


strict = pytest.mark.filterwarnings("error")


@strict
def test_check_env_passes_with_warnings_as_errors():
    # Through gymnasium.make, so that the env has the spec the render-mode check needs.
    check_env(gymnasium.make("armlab/Arm-v0", render_mode="rgb_array").unwrapped)


@strict
def test_check_env_passes_on_the_registered_env():
    env = gymnasium.make("armlab/Arm-v0", render_mode="rgb_array")
    check_env(env.unwrapped)
    assert isinstance(env.unwrapped, ArmEnv)
    assert env.observation_space.shape == (10,) and env.action_space.shape == (2,)
    assert np.isfinite(env.observation_space.low).all() and np.isfinite(env.observation_space.high).all()
    assert (env.action_space.low == -1).all() and (env.action_space.high == 1).all()


# The paper's two-link arm, and the three-link arm (task (x, y, φ), observations of 15 values).
ARMS = pytest.mark.parametrize("arm", ["paper", "three_link"])


def arm_scenario(arm, suite=None, **set):
    """The two- or three-link scenario, or its file of a robustness suite."""
    if suite is None:
        return armlab.load_scenario(None if arm == "paper" else armlab.scenarios_dir() / "three_link.toml", set=set)
    folder = "robustness" if arm == "paper" else "robustness_three_link"
    return armlab.load_scenario(armlab.scenarios_dir() / folder / suite, set=set)


@strict
def test_check_env_passes_on_a_three_link_arm_env():
    env = gymnasium.make("armlab/Arm-v0", scenario=arm_scenario("three_link"), render_mode="rgb_array").unwrapped
    check_env(env)
    assert env.observation_space.shape == (15,) and env.action_space.shape == (3,)


@ARMS
def test_an_episode_with_ct_actions_is_the_ct_run(arm):
    sc = arm_scenario(arm, **{"timing.duration_s": 2.0})
    env = ArmEnv(sc)
    obs, info = env.reset()
    rewards, steps = [], 0
    while True:
        action = ct_action(sc, obs)
        assert np.abs(action).max() <= 1.0  # ct's torques fit the range
        obs, r, term, trunc, info = env.step(action)
        rewards.append(r)
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and steps == 200  # 2 s at T = 10 ms
    run = armlab.run(sc, "ct")
    e2 = (run.error**2).sum(axis=1)
    # The reward of step k is −‖E‖² at instant k + 1: the ct run's errors, to rounding.
    np.testing.assert_allclose(-np.array(rewards[:-1]), e2[1:], rtol=1e-9, atol=1e-15)
    assert -rewards[-1] < 1e-4  # tracking at the end


@ARMS
def test_the_vector_env_gives_each_arm_what_a_lone_env_gives(arm):
    # Sensor noise: each arm's own seed, and the noise is in the observations.
    sc = arm_scenario(arm, "sensor_noise.toml", **{"timing.duration_s": 1.0})
    n, links = 4, sc.links
    venv = ArmVectorEnv(n, sc)
    obs, _ = venv.reset(seed=7)
    lone = [ArmEnv(sc) for _ in range(n)]
    lone_obs = [e.reset(seed=7 + i)[0] for i, e in enumerate(lone)]
    np.testing.assert_array_equal(obs, np.stack(lone_obs))
    assert not np.array_equal(obs[0, :4], obs[1, :4])  # different seeds, different noise
    rng = np.random.default_rng(0)
    for k in range(100):
        acts = np.stack([ct_action(sc, o) for o in obs]) + rng.normal(0, 0.01, (n, links))
        obs, rew, term, trunc, info = venv.step(acts)
        for i, e in enumerate(lone):
            o, r, te, tr, _ = e.step(acts[i])
            assert np.array_equal(obs[i], o) and rew[i] == r and term[i] == te and trunc[i] == tr
    assert trunc.all()
    # Next-step autoreset: every arm starts a new episode, reward 0, each drawing its seed from
    # its own np_random as a lone env's unseeded reset() does (so the noise differs from the
    # first episode's, and from arm to arm).
    obs2, rew2, term2, trunc2, _ = venv.step(np.zeros((n, links)))
    np.testing.assert_array_equal(obs2, np.stack([e.reset()[0] for e in lone]))
    assert (rew2 == 0).all() and not term2.any() and not trunc2.any()
    assert not np.array_equal(obs2[0, :4], lone_obs[0][:4])


def test_a_payload_event_happens_inside_the_episode():
    # payload_step.toml attaches 0.5 kg at the tip at t = 8 s. Under computed-torque actions the
    # episode is the plain paper one until then, differs after, and is the armlab run of ct on
    # the same scenario throughout (the event happened inside the episode, at its time).
    def errors(sc):
        env = ArmEnv(sc)
        obs, _ = env.reset()
        out = []
        for _ in range(900):
            obs, r, *_ = env.step(ct_action(sc, obs))
            out.append(-r)
        return np.array(out)

    short = {"timing.duration_s": 9.0}
    sc = armlab.load_scenario(armlab.scenarios_dir() / "payload_step.toml", set=short)
    with_event, plain = errors(sc), errors(armlab.load_scenario(set=short))
    np.testing.assert_array_equal(with_event[:799], plain[:799])
    assert (np.abs(with_event[805:] - plain[805:]) > 1e-9).all()
    e2 = (armlab.run(sc, "ct").error ** 2).sum(axis=1)
    np.testing.assert_allclose(with_event[:-1], e2[1:], rtol=1e-9, atol=1e-15)


def test_render_draws_the_arm():
    env = ArmEnv(render_mode="rgb_array")
    env.reset()
    img = env.render()
    assert img.shape == (640, 640, 3) and img.dtype == np.uint8
    # Mostly white paper, with dark links and the blue desired path.
    assert (img == 255).all(axis=2).mean() > 0.5
    assert ((img[..., 2] > 150) & (img[..., 0] < 60)).sum() > 100
    assert (img.max(axis=2) < 80).sum() > 100


def test_bad_actions_are_refused():
    env = ArmEnv()
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    env.reset()
    with pytest.raises(ValueError, match="torque"):
        ArmEnv(action="position")
    venv = ArmVectorEnv(3)
    venv.reset()
    with pytest.raises(ValueError, match=r"shape \(3, 2\)"):
        venv.step(np.zeros((2, 2)))
    three = ArmEnv(arm_scenario("three_link"))
    three.reset()
    with pytest.raises(ValueError, match=r"expected an array of shape \(3,\), got shape \(2,\)"):
        three.step(np.zeros(2))
    venv3 = ArmVectorEnv(2, arm_scenario("three_link"))
    venv3.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        venv3.step(np.zeros((2, 2)))
