"""A Python controller's signals of its own (`"extra"` in the dict `control()` returns) reach the
log's /controller and `Run.extra` as a Rust controller's `Command::with_signal` do; bad names,
values and counts are refused by name; a batched controller's extras leave its results equal."""

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import armlab
from conftest import SHORT, PDGravity


class Watcher(PDGravity):
    """PD plus gravity that also reports the instant's number and the first joint's angle in
    degrees (from t = 0.5 s on)."""

    name = "watcher"

    def reset(self):
        super().reset()
        self.k = 0

    def control(self, obs):
        self.k += 1
        tau = super().control(obs)
        extra = {"instant": self.k}
        if obs.t >= 0.5:
            extra["q1_deg"] = float(np.degrees(obs.q[0]))
        return {"tau": tau, "extra": extra}


def controller_messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [m for _, ch, _, m in reader.iter_decoded_messages() if ch.topic == "/controller"]


def test_extra_signals_reach_the_log_and_run_extra_bit_for_bit(tmp_path):
    sc = armlab.load_scenario(set=SHORT)
    path = tmp_path / "watcher.mcap"
    run = armlab.run(sc, Watcher(), out=path)
    k = len(run.t)
    assert list(run.extra) == ["instant", "q1_deg"]
    np.testing.assert_array_equal(run.extra["instant"], np.arange(1, k + 1, dtype=float))
    late = run.t >= 0.5
    assert np.isnan(run.extra["q1_deg"][~late]).all() and late.any() and (~late).any()
    np.testing.assert_array_equal(run.extra["q1_deg"][late], np.degrees(run.q[late, 0]))
    msgs = controller_messages(path)
    assert len(msgs) == k
    for i, m in enumerate(msgs):
        names = list(m.extra_names)
        assert names == (["instant", "q1_deg"] if late[i] else ["instant"])
        assert list(m.extra) == [run.extra[n][i] for n in names]
    # A controller without extras logs none, and its Run.extra is empty.
    assert armlab.run(sc, PDGravity()).extra == {}


class Bad(PDGravity):
    name = "bad"

    def __init__(self, extra):
        self.bad = extra
        self.calls = 0

    def control(self, obs):
        return {"tau": super().control(obs), "extra": self.bad}


@pytest.mark.parametrize(
    "extra, says",
    [
        ({"not a name": 1.0}, "is not 1 to 64 ASCII letters"),
        ({"x" * 65: 1.0}, "is not 1 to 64 ASCII letters"),
        ({1: 1.0}, "a signal's name must be a str, got int"),
        ({"k": "high"}, "[\"k\"]: expected a number, got str"),
        ({"k": True}, "[\"k\"]: expected a number, got bool"),
        ({"k": 1j}, "[\"k\"]: expected a number, got complex"),
        ({f"s{i}": 1.0 for i in range(9)}, "expected at most 8 extra signals"),
        ([1.0], "expected a dict of name: value, got list"),
    ],
)
def test_bad_extra_signals_are_refused_naming_the_controller_and_key(extra, says):
    sc = armlab.load_scenario(set=SHORT)
    with pytest.raises(armlab.ControllerError) as e:
        armlab.run(sc, Bad(extra))
    msg = str(e.value)
    assert "controller `bad`" in msg and "[\"extra\"]" in msg and says in msg, msg


class BatchedWatcher(PDGravity):
    """PD plus gravity with a signal, per arm and for a stack of arms."""

    name = "bwatch"

    def control(self, obs):
        return {"tau": super().control(obs), "extra": {"kp": self.params["kp"]}}

    def control_batch(self, obs):
        kp, kd = obs.params["kp"][:, None], obs.params["kd"][:, None]
        f = kp * (obs.x_des - obs.x) + kd * (obs.xd_des - obs.xd)
        J = obs.model.J(obs.q)
        tau = np.einsum("nji,nj->ni", J, f) + obs.model.h(obs.q, np.zeros_like(obs.q))
        return {"tau": tau, "extra": {"kp": obs.params["kp"]}}


def test_a_batched_controllers_extras_are_checked_and_leave_its_results_equal(short_suite):
    rows = armlab.robustness(short_suite, [BatchedWatcher(), PDGravity()], set=SHORT)
    for row in rows:
        b, p = row["runs"]
        for key in ("rms_error_m", "rms_error_late_m", "max_error_m", "peak_torque_nm"):
            assert b[key] == pytest.approx(p[key], rel=1e-9), key

    class BadBatch(BatchedWatcher):
        name = "badbatch"

        def control_batch(self, obs):
            out = super().control_batch(obs)
            out["extra"] = {"kp": np.append(obs.params["kp"], 0.0)}
            return out

    with pytest.raises(armlab.ControllerError, match=r"\[\"extra\"\]\[\"kp\"\]: expected an array of shape"):
        armlab.robustness(short_suite, [BadBatch()], set=SHORT)
