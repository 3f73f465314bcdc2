"""Bad input gets the command line's message as a ValueError; a Python controller that raises,
returns the wrong shape or a NaN stops the run with a clear error and a finalised log."""

import json
import subprocess

import numpy as np
import pytest
from mcap.reader import make_reader

import armlab
from conftest import SHORT, PDGravity
from test_log import read


def test_a_bad_key_in_a_file_names_file_line_column_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    paper = (armlab.scenarios_dir() / "paper.toml").as_posix()
    bad.write_text(f'base = "{paper}"\nname = "bad"\n\n[timing]\nduration_s = -3.0\n')
    with pytest.raises(ValueError) as e:
        armlab.load_scenario(bad)
    msg = str(e.value)
    assert msg.startswith(f"{bad}:5:1: key `timing.duration_s`: expected a positive time in s, got -3"), msg


def test_a_bad_set_value_names_the_key():
    with pytest.raises(ValueError, match=r"arm\.masses_kg") as e:
        armlab.load_scenario(set={"arm.masses_kg": [-1, 2]})
    assert "--set" in str(e.value)
    with pytest.raises(ValueError, match="arm.masses_kg"):
        armlab.load_scenario(set=["arm.masses_kg=[-1,2]"])


def test_an_unknown_key_and_a_missing_file_are_refused(tmp_path):
    with pytest.raises(ValueError, match="timing.durration_s"):
        armlab.load_scenario(set={"timing.durration_s": 1.0})
    with pytest.raises(ValueError, match="cannot read"):
        armlab.load_scenario(tmp_path / "nowhere.toml")
    with pytest.raises(ValueError, match="no controller `nope`"):
        armlab.run(armlab.load_scenario(set=SHORT), "nope")


class Raises(PDGravity):
    name = "raises"

    def control(self, obs):
        if obs.t >= 1.0:
            raise ZeroDivisionError("the user's bug at t = 1")
        return super().control(obs)


class Shape(PDGravity):
    name = "shape"

    def control(self, obs):
        return np.zeros(3)


class NaN(PDGravity):
    name = "nan"

    def control(self, obs):
        return np.array([np.nan, 0.0]) if obs.t > 0.5 else super().control(obs)


def test_an_exception_stops_the_run_and_the_log_is_finalised(tmp_path):
    path = tmp_path / "x.mcap"
    with pytest.raises(armlab.ControllerError, match="controller `raises` at t = 1 s: control.. raised ZeroDivisionError: the user's bug at t = 1") as e:
        armlab.run(armlab.load_scenario(set=SHORT), Raises(), out=path)
    # The controller's own exception is the cause; its name and the instant are attributes.
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    assert (e.value.controller, e.value.t) == ("raises", 1.0)
    # The log is complete and valid: its summary says the run diverged at t = 1 s with the message.
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    log = read(path)
    assert len(log["/arm/joint_state"]) == 101  # t = 0 … 1 s
    last = log["/events"][-1]
    assert (last.t, last.kind) == (1.0, "diverged")
    assert "the controller failed: controller `raises` at t = 1 s: control() raised ZeroDivisionError: the user's bug at t = 1" in last.detail
    assert not list(tmp_path.glob("*.partial"))


SEEN = {"calls": 0}


class Counting(PDGravity):
    """PD plus gravity that counts its calls in every copy armlab makes of it."""

    name = "counting"

    def control(self, obs):
        SEEN["calls"] += 1
        return super().control(obs)


def test_an_exception_in_a_suite_stops_it_and_is_raised(short_suite):
    # Alone, the counting controller answers every instant of both scenarios (4 s at 100 Hz).
    SEEN["calls"] = 0
    armlab.robustness(short_suite, [Counting()], set=SHORT)
    whole = SEEN["calls"]
    assert whole == 2 * 400
    # Beside a controller that raises at t = 1 s, the suite stops and the exception reaches
    # the caller: the work not yet done is never done. How much the other runs did before the
    # stop depends on how the two worlds were scheduled (measured 110 to 413 calls of 800 over
    # scenario pairs and controller lists): at most one world finishes, so fewer than all.
    SEEN["calls"] = 0
    with pytest.raises(armlab.ControllerError) as e:
        armlab.robustness(short_suite, ["ct", Counting(), Raises()], set=SHORT)
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    assert SEEN["calls"] < whole, SEEN["calls"]
    with pytest.raises(armlab.ControllerError) as e:
        armlab.compare(armlab.load_scenario(set=SHORT), [Raises(), "u"])
    assert isinstance(e.value.__cause__, ZeroDivisionError) and e.value.controller == "raises"


def test_a_wrong_shape_is_a_clear_error_and_a_nan_torque_a_divergence():
    sc = armlab.load_scenario(set=SHORT)
    with pytest.raises(armlab.ControllerError, match=r"controller `shape` at t = 0 s: control\(\) returned: expected an array of shape \(2,\), got shape \(3,\)"):
        armlab.run(sc, Shape())
    # A NaN torque diverges the run at that instant, as a built-in's does (issue 28).
    run = armlab.run(sc, NaN())
    assert run.summary["diverged"] and run.t[-1] == pytest.approx(0.51)
    assert run.events[-1]["kind"] == "diverged" and "not finite" in run.events[-1]["detail"]


class DictCommand(PDGravity):
    name = "dict"

    def __init__(self, **parts):
        self.parts = parts

    def control(self, obs):
        return {"tau": super().control(obs), **self.parts}


class NoTau(PDGravity):
    name = "no_tau"

    def control(self, obs):
        return {"phi": np.zeros(2)}


def test_a_command_dict_is_checked_key_by_key():
    sc = armlab.load_scenario(set=SHORT)
    with pytest.raises(armlab.ControllerError, match=r"controller `dict` at t = 0 s: control\(\) returned a dict with the key `phii`; expected `tau` and any of u, f, phi, v"):
        armlab.run(sc, DictCommand(phii=np.zeros(2)))
    with pytest.raises(armlab.ControllerError, match=r'control\(\)\["phi"\]: expected an array of shape \(2,\), got shape \(3,\)'):
        armlab.run(sc, DictCommand(phi=np.zeros(3)))
    with pytest.raises(armlab.ControllerError, match=r'control\(\)\["param_l1"\]: expected Σ\|w\| ≥ 0, got -1'):
        armlab.run(sc, DictCommand(param_l1=-1.0))
    with pytest.raises(armlab.ControllerError, match=r'control\(\)\["singular"\]: expected a bool'):
        armlab.run(sc, DictCommand(singular="yes"))
    with pytest.raises(armlab.ControllerError, match=r"controller `no_tau` at t = 0 s: control\(\) returned a dict without `tau`"):
        armlab.run(sc, NoTau())
    # A dict of the torque alone is the torque: the same run as returning the array.
    alone = armlab.run(sc, DictCommand()).summary
    pd = armlab.run(sc, PDGravity()).summary
    assert alone["rms_error_m"] == pd["rms_error_m"] and alone["peak_torque_nm"] == pd["peak_torque_nm"]


def test_objects_that_are_not_controllers_are_refused():
    sc = armlab.load_scenario(set=SHORT)
    with pytest.raises(TypeError, match="control"):
        armlab.run(sc, 3.5)

    class NoName:
        def control(self, obs):
            return np.zeros(2)

    with pytest.raises(TypeError, match="name"):
        armlab.run(sc, NoName())

    class Taken(PDGravity):
        name = "ct"

    with pytest.raises(ValueError, match="already registered"):
        armlab.run(sc, Taken())


def test_the_model_checks_its_arguments(paper):
    m = paper.nominal_model()
    with pytest.raises(ValueError, match=r"q: expected an array of shape \(2,\)"):
        m.D([1.0, 2.0, 3.0])
    # and gives the paper arm's numbers: D is symmetric positive definite, J at q = 0 is [[0,0],[l1+l2, l2]].
    D = m.D([0.3, 0.9])
    assert np.allclose(D, D.T) and np.all(np.linalg.eigvalsh(D) > 0)
    l1, l2 = m.lengths_m
    np.testing.assert_allclose(m.J([0.0, 0.0]), [[0.0, 0.0], [l1 + l2, l2]], atol=1e-15)
