"""Batched Python controllers: `control_batch(obs)` is called once per control instant for the
arms of a batched world whose instants open together, and its results are those of the
per-arm `control` in every suite (compare, robustness, margins, tune, sweep)."""

import numpy as np
import pytest

import armlab
from conftest import SHORT


def mv(m, v):
    """M v for 2×2 matrices, on one arm's (2, 2) and (2,) or on stacks (n, 2, 2) and (n, 2):
    the same arithmetic, element by element, either way."""
    return m[..., :, 0] * v[..., None, 0] + m[..., :, 1] * v[..., None, 1]


def mtv(m, v):
    """Mᵀ v, as `mv`."""
    return m[..., 0, :] * v[..., None, 0] + m[..., 1, :] * v[..., None, 1]


CALLS = {"batch": 0, "arms": 0, "control": 0}


class BatchedPD(armlab.Controller):
    """τ = Jᵀ(k_P (X_d − X) + k_D (Ẋ_d − Ẋ)) + g(q) on the nominal model, per arm or for a stack
    of arms; k_P is its rate."""

    name = "bpd"
    params = {"kp": 3000.0, "kd": 300.0}
    rate = ("kp", "k_P", 100.0, 10000.0)

    def law(self, model, q, x, xd, x_des, xd_des, kp, kd):
        f = kp * (x_des - x) + kd * (xd_des - xd)
        return mtv(model.J(q), f) + model.h(q, np.zeros_like(q))

    def control(self, obs):
        CALLS["control"] += 1
        p = self.params
        return self.law(obs.model, obs.q, obs.x, obs.xd, obs.x_des, obs.xd_des, p["kp"], p["kd"])

    def control_batch(self, obs):
        CALLS["batch"] += 1
        CALLS["arms"] += obs.n
        p = obs.params
        return self.law(obs.model, obs.q, obs.x, obs.xd, obs.x_des, obs.xd_des, p["kp"][:, None], p["kd"][:, None])


class PlainPD(BatchedPD):
    """The same controller without its batched form: the per-arm reference."""

    name = "ppd"
    control_batch = None


class BatchedCT(armlab.Controller):
    """Cartesian computed torque (eqs. 4–6) with its whole command, per arm or stacked, through
    the model's D* and h*."""

    name = "bct"

    def __init__(self, kp, kd):
        self.kp, self.kd = np.diag(kp).copy(), np.diag(kd).copy()

    def law(self, model, q, qd, x, xd, x_des, xd_des, xdd_des):
        u = xdd_des + self.kd * (xd_des - xd) + self.kp * (x_des - x)  # eq. (6)
        d_star, h_star = model.cartesian(q, qd)  # eq. (4)
        f = mv(d_star, u) + h_star  # eq. (5)
        return {"tau": mtv(model.J(q), f), "u": u, "f": f}

    def control(self, obs):
        return self.law(obs.model, obs.q, obs.qd, obs.x, obs.xd, obs.x_des, obs.xd_des, obs.xdd_des)

    def control_batch(self, obs):
        return self.law(obs.model, obs.q, obs.qd, obs.x, obs.xd, obs.x_des, obs.xd_des, obs.xdd_des)


class PlainCT(BatchedCT):
    name = "pct"
    control_batch = None


def same(a, b):
    """Two summaries of one run (but for wall time and the name), bit for bit."""
    skip = {"wall_s", "steps_per_s", "controller"}
    assert {k: v for k, v in a.items() if k not in skip} == {k: v for k, v in b.items() if k not in skip}


def test_compare_calls_control_batch_once_per_instant_and_equals_control(paper):
    kp, kd = paper.gains()
    sc = armlab.load_scenario(set=SHORT)
    CALLS.update(batch=0, arms=0, control=0)
    rows = armlab.compare(sc, [BatchedCT(kp, kd), "ct", PlainCT(kp, kd), "u"])
    same(rows[0], rows[2])
    # ct in Python is the built-in ct, to rounding.
    assert rows[0]["rms_error_late_m"] == pytest.approx(rows[1]["rms_error_late_m"], rel=1e-9)
    same(rows[0], armlab.run(sc, BatchedCT(kp, kd)).summary)


def test_robustness_with_control_batch_equals_control_cell_by_cell(short_suite):
    CALLS.update(batch=0, arms=0, control=0)
    bpd = BatchedPD()
    rows = armlab.robustness(short_suite, [bpd, PlainPD(), bpd], set=SHORT)
    for row in rows:
        b, p, b2 = row["runs"]
        same(b, p)
        same(b, b2)
    # Two scenarios of 400 instants: the batched runs answered together, never one by one
    # (the per-arm control is PlainPD's alone: 2 scenarios × 400 instants).
    assert CALLS["control"] == 2 * 400
    assert CALLS["arms"] == 2 * 2 * 400
    assert CALLS["batch"] <= 2 * 400, "one call per instant per world"


def test_margins_and_tune_with_control_batch_equal_control(short_suite):
    CALLS.update(batch=0, arms=0, control=0)
    b = armlab.margins(short_suite, [BatchedPD()], set=SHORT)
    calls = dict(CALLS)
    p = armlab.margins(short_suite, [PlainPD()], set=SHORT)
    for mb, mp in zip(b, p):
        assert mb["probes"] == mp["probes"] and mb["rate_high"] == mp["rate_high"]
    # Each probe's arms (different k_P each, from their params) were answered in batches: fewer
    # calls than arm-instants (the scan's later rounds are a few runs each).
    assert calls["control"] == 0 and calls["batch"] * 2 < calls["arms"]
    [tb] = armlab.tune(short_suite, [BatchedPD()], set=SHORT)
    [tp] = armlab.tune(short_suite, [PlainPD()], set=SHORT)
    assert {k: v for k, v in tb.items() if k != "controller"} == {k: v for k, v in tp.items() if k != "controller"}


def test_a_sweep_with_control_batch_equals_control(tmp_path):
    paper = (armlab.scenarios_dir() / "paper.toml").as_posix()
    out = {}
    for ctl in (BatchedPD(), PlainPD()):
        f = tmp_path / f"{ctl.name}.toml"
        f.write_text(
            f'base = "{paper}"\ncontrollers = ["{ctl.name}"]\nset = ["timing.duration_s=2.0"]\n'
            f'[[axes]]\nkey = "controller.{ctl.name}.kp"\nvalues = [1000.0, 2000.0, 3000.0]\n'
        )
        out[ctl.name] = [r["summary"] for r in armlab.sweep(f, [ctl])["results"]]
    for a, b in zip(out["bpd"], out["ppd"]):
        same(a, b)


class Failing(BatchedPD):
    name = "failing"

    def control_batch(self, obs):
        if obs.t[0] >= 0.5:
            raise ZeroDivisionError("the user's batched bug")
        return super().control_batch(obs)


class WrongShape(BatchedPD):
    name = "wrong"

    def control_batch(self, obs):
        return np.zeros((obs.n + 1, 2))


def test_a_failing_or_wrong_control_batch_is_a_controller_error():
    sc = armlab.load_scenario(set=SHORT)
    with pytest.raises(armlab.ControllerError, match=r"controller `failing` at t = 0.5 s: control_batch\(\) raised ZeroDivisionError") as e:
        f = Failing()
        armlab.compare(sc, [f, f])
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    with pytest.raises(armlab.ControllerError, match=r"controller `wrong` at t = 0 s: control_batch\(\) returned: expected an array of shape \(1, 2\), got shape \[2, 2\]"):
        w = WrongShape()
        armlab.compare(sc, [w, w])


def test_the_batch_obs_holds_each_arms_rows_and_model(paper):
    seen = {}

    class Look(BatchedPD):
        name = "look"

        def control_batch(self, obs):
            if "obs" not in seen:
                seen["obs"] = {k: np.array(getattr(obs, k)) for k in ["t", "q", "qd", "x", "xd", "x_des", "arm"]}
                seen["D"] = obs.model.D(obs.q)
                seen["kp"] = obs.params["kp"].copy()
            return super().control_batch(obs)

    sc = armlab.load_scenario(set=SHORT)
    look = Look()
    armlab.compare(sc, [look] * 4)  # two worlds of two arms on two cores, one of four on one
    o = seen["obs"]
    n = len(o["arm"])
    assert n >= 2 and o["q"].shape == (n, 2) and (o["t"] == 0).all() and len(set(o["arm"])) == n
    m = paper.nominal_model()
    for i in range(n):
        np.testing.assert_array_equal(seen["D"][i], m.D(o["q"][i]))
        np.testing.assert_array_equal(o["x"][i], m.X(o["q"][i]))
    assert (seen["kp"] == 3000.0).all()
