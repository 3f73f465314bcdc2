#!/usr/bin/env python3
"""armlab from Python against MuJoCo from Python, and the vector env against the lone env:
ratios measured side by side in one run (README, "From Python").

1. The closed loop with one NumPy computed-torque controller (eqs. 5-6, on the paper's 10%-wrong
   model, written once below) on the paper scenario: in armlab's Rust loop on rapier (the
   controller called once per control instant, T = 10 ms) and on MuJoCo (`mujoco` from PyPI,
   the same arm as MJCF, RK4 at armlab's physics step dt = 1 ms, the controller called the same
   way and its torque held over the period). MuJoCo is stepped two ways: one `mj_step` call per
   physics step (a plain Python loop) and one call per period (`nstep`, MuJoCo's fastest from
   Python). Both tracks must agree (same arm, same path) before any time counts.
2. `ArmVectorEnv(64)` against 64 `ArmEnv`s stepped one after another, both replaying the torques
   of a ct run as actions: arm-steps per second.
3. Issue 27's two targets, each a ratio measured in the same run:
   - `ArmVectorEnv(64)`'s physics steps per second (arm-steps × physics steps per period) against
     the Rust batched sweep's (`armlab.sweep` of the built-in ct over 64 seeds, batched worlds on
     the same threads): target ≥ 0.8;
   - a batched NumPy computed torque (`control_batch`, with a gain on K_P as its rate) through
     `armlab.margins` on the robustness suite, in runs per second, against the built-in ct's runs
     per second on the same suite and length (`armlab.robustness`, ct's own rate-free runs, 8
     copies of the suite): target ≥ 0.5.

And what limits them, by subtraction within the same round: the built-in ct in Rust on the same
run (the loop without Python), a Python controller that only replays ct's torques (the price of
the call itself: the GIL, the `obs` arrays, the torque's conversion), the NumPy law alone, and
`ArmVectorEnv` on one thread (batching alone, without the second core).

Each measurement is the best of `--repeat` rounds, the contenders interleaved within a round.
Usage: python3 scripts/bench_python.py [--repeat 3] [--duration 20] [--envs 64] [--json]
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

import armlab
from armlab.gym import ArmEnv, ArmVectorEnv

try:
    import mujoco
except ImportError as e:  # pragma: no cover
    raise SystemExit(f"needs `pip install mujoco` ({e})")


class ArmModel:
    """The paper's two-link arm with point masses at the link ends, in NumPy: D(q), h(q, q̇) (eq.
    2), X(q), J(q) and J̇q̇ (eq. 1). The controller's model (masses 1.1× the true ones)."""

    def __init__(self, l1, l2, m1, m2, g):
        self.l1, self.l2, self.m1, self.m2, self.g = l1, l2, m1, m2, g

    def terms(self, q, qd):
        l1, l2, m1, m2, g = self.l1, self.l2, self.m1, self.m2, self.g
        c1, s1 = np.cos(q[0]), np.sin(q[0])
        c12, s12 = np.cos(q[0] + q[1]), np.sin(q[0] + q[1])
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        d11 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2 * m2 * l1 * l2 * c2
        d12 = m2 * l2 * l2 + m2 * l1 * l2 * c2
        D = np.array([[d11, d12], [d12, m2 * l2 * l2]])
        k = m2 * l1 * l2 * s2
        h = np.array(
            [
                -k * (2 * qd[0] * qd[1] + qd[1] ** 2) + (m1 + m2) * g * l1 * c1 + m2 * g * l2 * c12,
                k * qd[0] ** 2 + m2 * g * l2 * c12,
            ]
        )
        x = np.array([l1 * c1 + l2 * c12, l1 * s1 + l2 * s12])
        J = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
        w1, w12 = qd[0], qd[0] + qd[1]
        jdq = np.array([-l1 * c1 * w1**2 - l2 * c12 * w12**2, -l1 * s1 * w1**2 - l2 * s12 * w12**2])
        return D, h, x, J, jdq


def computed_torque(model, kp, kd, q, qd, x_des, xd_des, xdd_des):
    """Cartesian computed torque: U = Ẍ_d + K_D Ė + K_P E (6), F = D*U + h* (5), τ = JᵀF, with
    D* = J⁻ᵀ D J⁻¹ and h* = J⁻ᵀ h − D* J̇q̇ (4)."""
    D, h, x, J, jdq = model.terms(q, qd)
    u = xdd_des + kd @ (xd_des - J @ qd) + kp @ (x_des - x)
    j_inv = np.linalg.inv(J)
    d_star = j_inv.T @ D @ j_inv
    h_star = j_inv.T @ h - d_star @ jdq
    return J.T @ (d_star @ u + h_star)


class NumpyCT:
    """The controller in armlab's loop: the NumPy law on what `obs` holds."""

    name = "numpy_ct"
    description = "Cartesian computed torque in NumPy"

    def __init__(self, model, kp, kd):
        self.model, self.kp, self.kd = model, kp, kd

    def control(self, obs):
        return computed_torque(self.model, self.kp, self.kd, obs.q, obs.qd, obs.x_des, obs.xd_des, obs.xdd_des)


class Replay:
    """A Python controller that does no work: it returns the torques of a recorded run in turn,
    so that its run costs the plant, armlab's loop and the call, and nothing else."""

    name = "replay"
    description = "a recorded run's torques, in turn"

    def __init__(self, taus):
        self.taus, self.k = taus, 0

    def reset(self):
        self.k = 0

    def control(self, obs):
        tau = self.taus[min(self.k, len(self.taus) - 1)]
        self.k += 1
        return tau


class BatchedNumpyCT(armlab.Controller):
    """Cartesian computed torque (eqs. 4-6) on the arm's own nominal model, per arm or for a
    stack of arms in one NumPy call (`control_batch`); `gain` scales K_P (the rate margins scans)."""

    name = "batched_numpy_ct"
    params = {"gain": 1.0}
    rate = ("gain", "K_P factor", 0.1, 10.0)

    def __init__(self, kp, kd):
        self.kp, self.kd = np.diag(kp).copy(), np.diag(kd).copy()

    def law(self, model, q, qd, x, xd, x_des, xd_des, xdd_des, gain):
        u = xdd_des + self.kd * (xd_des - xd) + gain * self.kp * (x_des - x)  # eq. (6)
        d_star, h_star = model.cartesian(q, qd)  # eq. (4)
        f = np.einsum("...ij,...j->...i", d_star, u) + h_star  # eq. (5)
        return np.einsum("...ji,...j->...i", model.J(q), f)  # τ = Jᵀ F

    def control(self, obs):
        return self.law(obs.model, obs.q, obs.qd, obs.x, obs.xd, obs.x_des, obs.xd_des, obs.xdd_des, self.params["gain"])

    def control_batch(self, obs):
        g = obs.params["gain"][:, None]
        return self.law(obs.model, obs.q, obs.qd, obs.x, obs.xd, obs.x_des, obs.xd_des, obs.xdd_des, g)


def mjcf(arm, dt):
    """The true arm as MJCF: hinge joints about z, point masses at the link ends (MuJoCo needs a
    positive inertia: 1e-9 kg·m²), gravity along −y, no damping or armature, RK4 at `dt`."""
    (l1, l2), (m1, m2) = arm.lengths_m, arm.masses_kg
    return f"""
<mujoco model="armlab_paper_arm">
  <option timestep="{dt}" integrator="RK4" gravity="0 -9.81 0"/>
  <worldbody>
    <body name="link1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <inertial pos="{l1} 0 0" mass="{m1}" diaginertia="1e-9 1e-9 1e-9"/>
      <body name="link2" pos="{l1} 0 0">
        <joint name="j2" type="hinge" axis="0 0 1"/>
        <inertial pos="{l2} 0 0" mass="{m2}" diaginertia="1e-9 1e-9 1e-9"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" gear="1"/>
    <motor joint="j2" gear="1"/>
  </actuator>
</mujoco>"""


def mujoco_loop(m, d, ctl, q0, des, steps_per_control, batched, track=False):
    """The closed loop on MuJoCo: the same controller each period, its torque held; with
    `track`, ‖E‖ at every instant (outside the timed runs)."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = q0
    x_des, xd_des, xdd_des = des
    kp, kd, model = ctl.kp, ctl.kd, ctl.model
    err = np.empty(len(x_des)) if track else None
    for k in range(len(x_des)):
        q, qd = d.qpos.copy(), d.qvel.copy()
        if track:
            err[k] = np.linalg.norm(x_des[k] - model.terms(q, qd)[2])
        d.ctrl[:] = computed_torque(model, kp, kd, q, qd, x_des[k], xd_des[k], xdd_des[k])
        if batched:
            mujoco.mj_step(m, d, nstep=steps_per_control)
        else:
            for _ in range(steps_per_control):
                mujoco.mj_step(m, d)
    return err


def best(f, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    sc = armlab.load_scenario(set={"timing.duration_s": a.duration})
    kp, kd = sc.gains()
    nom = sc.nominal_model()
    (l1, l2), (m1, m2) = nom.lengths_m, nom.masses_kg
    ctl = NumpyCT(ArmModel(l1, l2, m1, m2, 9.81), kp, kd)
    spc = round(sc.control_period_s / sc.physics_dt_s)
    instants = round(sc.duration_s / sc.control_period_s)
    physics_steps = instants * spc

    # The NumPy model is armlab's nominal model, to rounding.
    for q, qd in [(np.array([0.3, 0.9]), np.array([0.5, -1.0])), (np.array([-1.0, 2.0]), np.array([2.0, 0.3]))]:
        D, h, x, J, jdq = ctl.model.terms(q, qd)
        for mine, theirs in [(D, nom.D(q)), (h, nom.h(q, qd)), (x, nom.X(q)), (J, nom.J(q)), (jdq, nom.Jdot_qd(q, qd))]:
            np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-12)

    ref = armlab.run(sc, "ct")
    des = (ref.x_des, ref.xd_des, ref.xdd_des)
    m = mujoco.MjModel.from_xml_string(mjcf(sc.true_model(), sc.physics_dt_s))
    d = mujoco.MjData(m)

    # Same arm, same law: the tracks agree before anything is timed.
    arm_run = armlab.run(sc, ctl)
    e_armlab = np.linalg.norm(arm_run.error, axis=1)
    e_mujoco = mujoco_loop(m, d, ctl, ref.q[0], des, spc, True, track=True)
    late = lambda e: float(np.sqrt(np.mean(e[instants // 2 :] ** 2)))
    np.testing.assert_allclose(late(e_armlab), late(e_mujoco), rtol=0.05)

    replay = Replay(ref.tau)
    np.testing.assert_allclose(armlab.run(sc, replay).summary["rms_error_m"], ref.summary["rms_error_m"], rtol=1e-9)
    # Two replaying controllers in one compare: their runs share a rapier world on a pool thread,
    # so this times the call from armlab's worker threads (against two Rust controllers).
    pair = [Replay(ref.tau), Replay(ref.tau)]
    pair[1].name = "replay_2"
    rounds = {
        "armlab": [], "mujoco_step": [], "mujoco_nstep": [], "rust_ct": [], "python_replay": [],
        "compare_ct_oracle": [], "compare_two_replays": [],
    }
    for _ in range(a.repeat):
        for name, f in [
            ("rust_ct", lambda: armlab.run(sc, "ct")),
            ("python_replay", lambda: armlab.run(sc, replay)),
            ("compare_ct_oracle", lambda: armlab.compare(sc, ["ct", "oracle"])),
            ("compare_two_replays", lambda: armlab.compare(sc, pair)),
            ("armlab", lambda: armlab.run(sc, ctl)),
            ("mujoco_step", lambda: mujoco_loop(m, d, ctl, ref.q[0], des, spc, False)),
            ("mujoco_nstep", lambda: mujoco_loop(m, d, ctl, ref.q[0], des, spc, True)),
        ]:
            t0 = time.perf_counter()
            f()
            rounds[name].append(time.perf_counter() - t0)
    loop = {k: min(v) for k, v in rounds.items()}

    # The controller alone: what the loop's Python half costs per instant.
    obs_like = (ref.q[0], np.zeros(2), ref.x_des[0], ref.xd_des[0], ref.xdd_des[0])
    t_ctl, _ = best(lambda: [computed_torque(ctl.model, kp, kd, *obs_like) for _ in range(instants)], a.repeat)

    # Environments: ct's torques replayed as actions, every arm the same.
    taus = ref.tau
    n = a.envs

    def lone():
        envs = [ArmEnv(sc) for _ in range(n)]
        for e in envs:
            e.reset()
        # An action is each joint's torque as a fraction of its range (action_scale_nm), in the
        # action space's float32: the open-loop replay drifts from ct's path by that rounding, and
        # on long runs leaves the arm's reach (about 8 s on the paper scenario), when an episode
        # ends and is reset, as the vector env's autoreset does.
        scale = envs[0].action_scale_nm
        for k in range(instants):
            act = taus[k] / scale
            for e in envs:
                _, _, term, trunc, _ = e.step(act)
                if term or trunc:
                    e.reset()

    def vector(threads=0):
        venv = ArmVectorEnv(n, sc, threads=threads)
        venv.reset()
        scale = venv.action_scale_nm
        for k in range(instants):
            venv.step(np.broadcast_to(taus[k] / scale, (n, 2)))

    env_rounds = {"ArmEnv": [], "ArmVectorEnv": [], "ArmVectorEnv_1_thread": []}
    for _ in range(a.repeat):
        for name, f in [("ArmEnv", lone), ("ArmVectorEnv", vector), ("ArmVectorEnv_1_thread", lambda: vector(1))]:
            t0 = time.perf_counter()
            f()
            env_rounds[name].append(time.perf_counter() - t0)
    env = {k: min(v) for k, v in env_rounds.items()}

    # Issue 27's targets. (1) the vector env against the Rust batched sweep, physics steps/s.
    import os
    import tempfile

    tmp = tempfile.mkdtemp(prefix="armlab-bench-")
    sweep_file = os.path.join(tmp, "seeds.toml")
    with open(sweep_file, "w") as f:
        paper = (armlab.scenarios_dir() / "paper.toml").as_posix()
        f.write(f'base = "{paper}"\ncontrollers = ["ct"]\n\n[[axes]]\nkey = "timing.duration_s"\nvalues = [{a.duration}]\n\n'
                f'[[axes]]\nkey = "seed"\nvalues = {list(range(1, n + 1))}\n')
    sweep_t, _ = best(lambda: armlab.sweep(sweep_file), a.repeat)
    sweep_steps_per_s = n * physics_steps / sweep_t
    vector_steps_per_s = n * physics_steps / env["ArmVectorEnv"]
    # (2) a batched NumPy ct through margins against the built-in ct, runs/s, on the suite.
    # The robustness scenarios that run at this length (a payload event at 8 s needs longer), up
    # to four, copied to a suite of their own.
    short = {"timing.duration_s": min(a.duration, 4.0)}
    suite = os.path.join(tmp, "margins_suite")
    os.makedirs(suite)
    kept = 0
    for f in sorted((armlab.scenarios_dir() / "robustness").glob("*.toml")):
        try:
            armlab.load_scenario(f, set=short)
        except armlab.ScenarioError:
            continue
        with open(os.path.join(suite, f.name), "w") as g:
            g.write(f'base = "{f.as_posix()}"\nname = "{f.stem}"\n')
        kept += 1
        if kept == 4:
            break
    bct = BatchedNumpyCT(kp, kd)
    margins_runs = []

    def margins():
        rows = armlab.margins(suite, [bct], set=short)
        margins_runs.append(sum(len(r["probes"]) for r in rows))

    margins_t, _ = best(margins, a.repeat)
    copies = os.path.join(tmp, "suite")
    os.makedirs(copies)
    for f in sorted(Path(suite).glob("*.toml")):
        for c in range(8):
            with open(os.path.join(copies, f"{f.stem}_{c}.toml"), "w") as g:
                g.write(f'base = "{f.resolve().as_posix()}"\nname = "{f.stem}_{c}"\nseed = {c + 1}\n')
    ct_rows = []
    ct_t, _ = best(lambda: ct_rows.append(len(armlab.robustness(copies, ["ct"], set=short))), a.repeat)
    margins_runs_per_s = margins_runs[-1] / margins_t
    ct_runs_per_s = ct_rows[-1] / ct_t

    out = {
        "targets": {
            "vector_env_over_rust_batched_sweep": {
                "value": vector_steps_per_s / sweep_steps_per_s,
                "target": 0.8,
                "vector_env_physics_steps_per_s": vector_steps_per_s,
                "rust_batched_sweep_physics_steps_per_s": sweep_steps_per_s,
            },
            "numpy_ct_margins_over_builtin_ct": {
                "value": margins_runs_per_s / ct_runs_per_s,
                "target": 0.5,
                "numpy_ct_margins_runs_per_s": margins_runs_per_s,
                "builtin_ct_runs_per_s": ct_runs_per_s,
                "margins_runs": margins_runs[-1],
                "ct_runs": ct_rows[-1],
            },
        },
        "scenario": f"paper, {a.duration} s: {instants} control instants, {physics_steps} physics steps (dt = {sc.physics_dt_s} s)",
        "tracking_rms_last_half_m": {"armlab": late(e_armlab), "mujoco": late(e_mujoco)},
        "closed_loop_physics_steps_per_s": {k: physics_steps / v for k, v in loop.items() if not k.startswith("compare")},
        "closed_loop_ratio_armlab_over": {k: loop[k] / loop["armlab"] for k in ["mujoco_step", "mujoco_nstep"]},
        "controller_alone_us_per_call": 1e6 * t_ctl / instants,
        "python_share_of_armlab_loop": t_ctl / loop["armlab"],
        "call_us_per_instant": 1e6 * (loop["python_replay"] - loop["rust_ct"]) / instants,
        "loop_without_python_share_of_armlab_loop": loop["rust_ct"] / loop["armlab"],
        "call_us_per_instant_in_compare": 1e6 * (loop["compare_two_replays"] - loop["compare_ct_oracle"]) / (2 * instants),
        "env_arm_steps_per_s": {k: n * instants / v for k, v in env.items()},
        "env_ratio_vector_over_lone": env["ArmEnv"] / env["ArmVectorEnv"],
        "env_ratio_vector_1_thread_over_lone": env["ArmEnv"] / env["ArmVectorEnv_1_thread"],
        "envs": n,
        "repeat": a.repeat,
    }
    if a.json:
        print(json.dumps(out, indent=2))
        return
    print(out["scenario"])
    print(f"tracking (rms ‖E‖, last half): armlab {out['tracking_rms_last_half_m']['armlab']:.4e} m, mujoco {out['tracking_rms_last_half_m']['mujoco']:.4e} m")
    for k, v in out["closed_loop_physics_steps_per_s"].items():
        print(f"closed loop, {k:13s} {v:12.0f} physics steps/s  ({loop[k]:.3f} s)")
    for k, v in out["closed_loop_ratio_armlab_over"].items():
        print(f"  armlab / {k}: {v:.2f}x")
    print(f"the NumPy controller alone: {out['controller_alone_us_per_call']:.1f} µs per call, {100 * out['python_share_of_armlab_loop']:.0f}% of armlab's loop")
    print(f"the call itself (replay minus Rust ct): {out['call_us_per_instant']:.1f} µs per instant; the loop without Python (Rust ct) is {100 * out['loop_without_python_share_of_armlab_loop']:.0f}% of armlab's loop")
    print(f"the call from armlab's worker threads (a compare of two replays minus ct and oracle): {out['call_us_per_instant_in_compare']:.1f} µs per instant and run")
    for k, v in out["env_arm_steps_per_s"].items():
        print(f"{k:21s} x{n}: {v:10.0f} arm-steps/s  ({env[k]:.3f} s)")
    print(f"  ArmVectorEnv / ArmEnv: {out['env_ratio_vector_over_lone']:.2f}x (on one thread {out['env_ratio_vector_1_thread_over_lone']:.2f}x)")
    t = out["targets"]
    v = t["vector_env_over_rust_batched_sweep"]
    print(f"target 1: ArmVectorEnv({n}) {v['vector_env_physics_steps_per_s']:.0f} physics steps/s, the Rust batched sweep {v['rust_batched_sweep_physics_steps_per_s']:.0f}: {v['value']:.2f}x (target >= {v['target']}: {'met' if v['value'] >= v['target'] else 'NOT met'})")
    m = t["numpy_ct_margins_over_builtin_ct"]
    print(f"target 2: batched NumPy ct through margins {m['numpy_ct_margins_runs_per_s']:.1f} runs/s ({m['margins_runs']} runs), built-in ct {m['builtin_ct_runs_per_s']:.1f} runs/s ({m['ct_runs']} runs): {m['value']:.2f}x (target >= {m['target']}: {'met' if m['value'] >= m['target'] else 'NOT met'})")


if __name__ == "__main__":
    main()
