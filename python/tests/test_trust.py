"""Issue 28, as a hostile user found it: what hung, deadlocked or aborted the interpreter, what
was silently accepted, what changed the user's object, and the wrong results. The hangs, the
fork and the panics are tried in real child processes, each with a deadline, so that a
regression fails here instead of hanging the suite."""

import copy
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import types

import numpy as np
import pytest

import armlab
from armlab.gym import ArmEnv, ArmVectorEnv
from conftest import SHORT, PDGravity

TESTS = os.path.dirname(os.path.abspath(__file__))


def child(code: str, timeout: float = 90.0) -> str:
    """Run `code` in a fresh Python (with the tests' folder on its path); its output. A child
    still running at `timeout` is killed and the test fails: the hang this file guards against."""
    prelude = f"import sys; sys.path.insert(0, {TESTS!r})\n"
    p = subprocess.Popen(
        [sys.executable, "-c", prelude + textwrap.dedent(code)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        # The whole session: a forked grandchild that hangs holds the pipe open too.
        os.killpg(p.pid, signal.SIGKILL)
        out, _ = p.communicate()
        raise AssertionError(f"the child did not end within {timeout} s (a hang):\n{out}")
    assert p.returncode == 0, f"exit {p.returncode}:\n{out}"
    return out


# --- 1. A panic inside armlab, and the rate ranges that caused one -------------------------------


@pytest.mark.parametrize("where", ["call", "pool", "step"])
def test_a_panic_on_any_thread_is_an_armlab_error_and_the_next_call_works(where):
    out = child(
        f"""
        import armlab
        try:
            armlab._native._panic_for_tests({where!r})
        except armlab.ArmlabError as e:
            print("raised:", e)
        # Nothing is left waiting, and the pool still runs work.
        rows = armlab.compare(armlab.load_scenario(set={{"timing.duration_s": 0.5}}), ["ct", "u"])
        print("then:", [r["controller"] for r in rows])
        """
    )
    assert "raised: armlab failed inside (a panic: asked to panic" in out, out
    assert "this is a bug in armlab" in out and "then: ['ct', 'u']" in out, out


BAD_RANGES = [(1.0, float("inf")), (1e-300, 1e300), (5e-324, 1.0), (float("nan"), 1.0), (0.0, 1.0), (2.0, 1.0)]


@pytest.mark.parametrize("lo,hi", BAD_RANGES)
def test_a_rate_range_that_is_not_finite_ordered_and_bounded_is_refused_at_once(lo, hi, short_suite):
    # `rate = ("kp", "k_P", 1.0, inf)` made margins panic ("capacity overflow") and hang for
    # good, Ctrl-C included. The registry's rule refuses it before anything runs.
    pd = PDGravity()
    pd.rate = ("kp", "k_P", lo, hi)
    for call in (armlab.margins, armlab.tune):
        with pytest.raises(armlab.ControllerError, match=r"controller `pd`: rate range: expected") as e:
            call(short_suite, [pd], set=SHORT)
        assert e.value.controller == "pd"


def test_margins_with_an_infinite_rate_returns_in_a_child_process(short_suite):
    # The reproducer of the hang, in a real process with a deadline.
    out = child(
        f"""
        import armlab
        from conftest import PDGravity
        pd = PDGravity()
        pd.rate = ("kp", "k_P", 1.0, float("inf"))
        try:
            armlab.margins({str(short_suite)!r}, [pd], set={{"timing.duration_s": 1.0}})
        except armlab.ControllerError as e:
            print("refused:", e)
        """,
        timeout=60,
    )
    assert "refused: controller `pd`: rate range" in out, out


# --- 2. Re-entrant calls --------------------------------------------------------------------------


def test_a_call_from_inside_a_run_is_refused_at_once_not_a_deadlock():
    # (cores + 1) Python controllers, each calling armlab.compare from control(), never
    # returned: every pool thread waited for the others. The inner call is refused at once.
    out = child(
        """
        import os, armlab, numpy as np
        from conftest import PDGravity
        sc = armlab.load_scenario(set={"timing.duration_s": 0.5})

        class Nested(PDGravity):
            def control(self, obs):
                armlab.compare(sc, ["ct"])
                return super().control(obs)

        ctls = []
        for i in range((os.cpu_count() or 2) + 1):
            c = Nested()
            c.name = f"nested{i}"
            ctls.append(c)
        for call in (lambda: armlab.compare(sc, ctls), lambda: armlab.run(sc, ctls[0])):
            try:
                call()
            except armlab.ControllerError as e:
                print("refused:", type(e.__cause__).__name__, e.__cause__)
        """,
        timeout=60,
    )
    assert out.count("refused: ArmlabError armlab.compare was called from inside a run") == 2, out


# --- 3. os.fork -----------------------------------------------------------------------------------


def test_a_forked_child_and_a_fork_pool_run_armlab():
    # The pool's threads do not exist in a forked child: its compare hung, and so did a
    # multiprocessing fork pool whose workers called armlab. The child now builds its own pool.
    out = child(
        """
        import os, multiprocessing, armlab
        sc = armlab.load_scenario(set={"timing.duration_s": 0.5})
        parent = armlab.compare(sc, ["ct", "u"])   # the parent's pool exists now
        late = lambda rows: [r["rms_error_late_m"] for r in rows]
        pid = os.fork()
        if pid == 0:
            rows = armlab.compare(sc, ["ct", "u"])
            os._exit(0 if late(rows) == late(parent) else 3)
        _, status = os.waitpid(pid, 0)
        print("fork child exit", os.waitstatus_to_exitcode(status))

        def work(name):
            return armlab.compare(armlab.load_scenario(set={"timing.duration_s": 0.5}), [name])[0]["rms_error_late_m"]

        with multiprocessing.get_context("fork").Pool(2) as pool:
            got = pool.map(work, ["ct", "u", "tau"])
        print("fork pool same:", got[:2] == late(parent))
        """,
        timeout=120,
    )
    assert "fork child exit 0" in out and "fork pool same: True" in out, out


def test_a_scenario_pickles_for_the_spawn_start_method(paper):
    import pickle

    sc = armlab.load_scenario(armlab.scenarios_dir() / "three_link.toml", set=SHORT)
    back = pickle.loads(pickle.dumps(sc))
    assert back.to_toml() == sc.to_toml() and back.file == sc.file and back.links == 3
    assert copy.deepcopy(paper) is paper and copy.copy(paper.nominal_model()) is not None


# --- 4. Allocations reachable from Python ---------------------------------------------------------


def test_huge_pictures_and_vector_envs_are_refused_not_allocated(paper):
    # draw_arm(sc, q, t, 200000, 200000) aborted the interpreter asking for 120 GB.
    with pytest.raises(ValueError, match="picture size: expected a width and height of 16 to 4096 pixels"):
        armlab._native.draw_arm(paper, np.zeros(2), 0.0, 200000, 200000)
    with pytest.raises(ValueError, match="num_envs: expected a whole number from 1 to 65536, got 1000000000"):
        ArmVectorEnv(10**9)
    with pytest.raises(ValueError, match="run: 100000000 control instants would not fit in memory"):
        huge = {"timing.duration_s": 1e6, "limits.max_physics_steps": 1e9, "limits.max_solver_iterations": 4e9}
        armlab.run(armlab.load_scenario(set=huge), "ct")


# --- 5. A Python controller's command is checked as a built-in's ----------------------------------


class Returns(PDGravity):
    """PD whose command, from t = `at` on, is `make(tau)`."""

    name = "returns"

    def __init__(self, make, at=0.0):
        self.make, self.at = make, at

    def control(self, obs):
        tau = super().control(obs)
        return self.make(tau) if obs.t >= self.at else tau


@pytest.mark.parametrize(
    "make,says",
    [
        (lambda tau: ["1", "2"], r"expected real numbers \(integers or floats\), got strings"),
        (lambda tau: tau + 1j, r"expected real numbers \(integers or floats\), got complex numbers"),
        (lambda tau: [True, False], "got booleans"),
        (lambda tau: (x for x in tau), r"expected real numbers \(integers or floats\), got generator"),
        (lambda tau: {"tau": tau, "v": ["a", "b"]}, r'control\(\)\["v"\]: expected real numbers'),
        (lambda tau: {"tau": tau, "param_l1": "big"}, r'control\(\)\["param_l1"\]: expected a number'),
    ],
    ids=["strings", "complex", "booleans", "generator", "string-v", "string-l1"],
)
def test_a_command_of_the_wrong_kind_is_refused_naming_the_controller(make, says):
    with pytest.raises(armlab.ControllerError, match=r"controller `returns` at t = 0 s: control\(\)") as e:
        armlab.run(armlab.load_scenario(set=SHORT), Returns(make))
    assert e.value.controller == "returns" and e.value.t == 0.0
    assert e.match(says)


@pytest.mark.parametrize("part", ["u", "f", "phi", "v"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_part_of_a_command_diverges_the_run_as_a_builtins_does(part, bad):
    # `v: [nan, nan]` was logged as NaN with diverged = False and rms_v = None.
    run = armlab.run(armlab.load_scenario(set=SHORT), Returns(lambda tau: {"tau": tau, part: [bad, 0.0]}, at=1.0))
    s = run.summary
    assert s["diverged"] and run.t[-1] == 1.0
    assert run.events[-1]["detail"] == "the command (τ, U, F, Φ or v) is not finite"
    assert all(s[k] is not None and math.isfinite(s[k]) for k in ["rms_v", "rms_phi", "rms_error_m"]), s


def test_strided_float32_int_and_list_commands_are_read_as_numbers():
    sc = armlab.load_scenario(set=SHORT)
    plain = armlab.run(sc, PDGravity()).summary
    same = lambda make: armlab.run(sc, Returns(make)).summary["rms_error_m"]
    assert same(lambda tau: np.repeat(tau, 2)[::2]) == plain["rms_error_m"]  # strided
    assert same(lambda tau: tau.tolist()) == plain["rms_error_m"]  # a list
    assert same(lambda tau: types.MappingProxyType({"tau": tau})) == plain["rms_error_m"]  # a read-only mapping
    # float32 and int torques are read as their values.
    assert same(lambda tau: tau.astype(np.float32)) != plain["rms_error_m"]
    assert not armlab.run(sc, Returns(lambda tau: np.round(tau).astype(np.int64))).summary["diverged"]


class Params(PDGravity):
    name = "params"

    def __init__(self, **extra):
        self.params = {"kp": 3000.0, "kd": 300.0, **extra}

    def reset(self):
        super().reset()
        self.seen = dict(self.params)


def test_params_keep_their_values_and_types_and_a_too_big_integer_is_named():
    sc = armlab.load_scenario(set=SHORT)
    run = armlab.run(sc, Params(nan=math.nan, inf=math.inf, n=np.int64(3), flag=np.bool_(True), x=np.float32(0.5)))
    seen = run.controller.seen
    # NaN and ∞ stayed floats (they were None); np.int64 stayed an int (it was 3.0).
    assert math.isnan(seen["nan"]) and seen["inf"] == math.inf
    assert type(seen["n"]) is int and seen["n"] == 3 and seen["flag"] is True and seen["x"] == 0.5
    with pytest.raises(armlab.ControllerError, match=r"controller `params`: controller\.params\.k: the integer 1180591620717411303424 does not fit in 64 bits"):
        armlab.run(sc, Params(k=2**70))


# --- 6. A Python controller's table is checked as a built-in's ------------------------------------


def test_a_params_typo_is_refused_as_a_rust_table_refuses_one():
    # set={"controller.pd.kq": 2} was accepted, and params became {'kp': 1.0, 'kq': 2}.
    sc = armlab.load_scenario(set={**SHORT, "controller.pd.kq": 2})
    with pytest.raises(armlab.ScenarioError, match=r"key `controller\.pd\.kq`: expected one of the keys of the controller's defaults \(kd, kp\), got the unknown key `kq`"):
        armlab.run(sc, PDGravity())
    sc = armlab.load_scenario(set={**SHORT, "controller.pd.kpp": 2})
    with pytest.raises(armlab.ScenarioError, match=r"did you mean `kp`\?"):
        armlab.compare(sc, [PDGravity()])
    sc = armlab.load_scenario(set={**SHORT, "controller.pd.kp": "stiff"})
    with pytest.raises(armlab.ScenarioError, match=r"key `controller\.pd\.kp`: expected a number \(as its default, 3000.0\), got a string"):
        armlab.run(sc, PDGravity())
    # An integer where the default is a float is that float.
    run = armlab.run(armlab.load_scenario(set={**SHORT, "controller.params.kp": 5000}), Params())
    assert run.controller.seen["kp"] == 5000.0 and type(run.controller.seen["kp"]) is float


def test_a_rate_key_that_params_lacks_is_refused(short_suite):
    pd = PDGravity()
    pd.rate = ("kq", "k_Q", 100.0, 10000.0)
    with pytest.raises(armlab.ControllerError, match=r"controller `pd`: rate: its key `kq` must be a number of params \(params has kd, kp\)"):
        armlab.margins(short_suite, [pd], set=SHORT)


def raising(attr):
    class Broken(PDGravity):
        pass

    setattr(Broken, attr, property(lambda self: 1 / 0))
    if attr == "name":
        return Broken()
    b = Broken()
    return b


@pytest.mark.parametrize("attr", ["description", "params", "rate", "phi_unit"])
def test_a_property_that_raises_is_an_error_not_a_default(attr):
    with pytest.raises(armlab.ControllerError, match=rf"controller `pd`: reading its `{attr}` raised ZeroDivisionError") as e:
        armlab.run(armlab.load_scenario(set=SHORT), raising(attr))
    assert isinstance(e.value.__cause__, ZeroDivisionError)


def test_a_name_that_raises_is_reported_as_raising_not_missing():
    with pytest.raises(armlab.ControllerError, match=r"reading its `name` raised ZeroDivisionError"):
        armlab.run(armlab.load_scenario(set=SHORT), raising("name"))


# --- 7. Empty selections --------------------------------------------------------------------------


def test_an_empty_list_of_controllers_is_refused_not_every_builtin(short_suite):
    sc = armlab.load_scenario(set=SHORT)
    for call in (
        lambda: armlab.compare(sc, []),
        lambda: armlab.robustness(short_suite, controllers=[], set=SHORT),
        lambda: armlab.margins(short_suite, controllers=[], set=SHORT),
        lambda: armlab.tune(short_suite, controllers=[], set=SHORT),
    ):
        with pytest.raises(ValueError, match="controllers: an empty list names no controller"):
            call()


# --- 8. Messages ----------------------------------------------------------------------------------


class Holds(PDGravity):
    name = "holds"

    def __init__(self, thing):
        self.thing = thing


def test_a_controller_holding_a_scenario_model_or_an_uncopyable_value(paper):
    sc = armlab.load_scenario(set=SHORT)
    # A scenario and a model copy as themselves: a controller may hold them.
    rows = armlab.compare(sc, [Holds((sc, sc.nominal_model())), "ct"])
    assert [r["controller"] for r in rows] == ["holds", "ct"]
    with pytest.raises(armlab.ControllerError, match=r"controller `holds`: copy\.deepcopy\(controller\) .* raised TypeError: cannot pickle '_thread\.lock'"):
        armlab.compare(sc, [Holds(threading.Lock())])


def test_vector_env_arguments_and_seeds_are_checked_by_name():
    for args, says in [
        ((-1,), "num_envs: expected a whole number from 1 to 65536, got -1"),
        ((2.7,), "num_envs: expected a whole number from 1 to 65536, got 2.7"),
        ((True,), "num_envs: expected a whole number"),
    ]:
        with pytest.raises(ValueError, match=says):
            ArmVectorEnv(*args)
    with pytest.raises(ValueError, match="threads: expected a whole number from 0 to 1024, got -1"):
        ArmVectorEnv(2, threads=-1)
    with pytest.raises(ValueError, match="render_mode: expected None or 'rgb_array', got 'human'"):
        ArmVectorEnv(2, render_mode="human")
    # Any seed Gymnasium takes: a big one too (it raised OverflowError from the native layer).
    obs, _ = ArmEnv().reset(seed=2**64)
    assert obs.shape == (10,)
    venv = ArmVectorEnv(2)
    venv.reset(seed=2**70)
    venv.reset(seed=[3, None])
    with pytest.raises(ValueError, match="seed: expected an int, None or a list of 2 seeds"):
        venv.reset(seed=[1, 2, 3])


def test_a_bad_kd_is_named_as_kd():
    with pytest.raises(armlab.ScenarioError, match=r"key `controller\.kd\[0\]`: expected a positive gain"):
        armlab.load_scenario(set={"controller.kd": [-20, 20]})


def test_a_huge_set_value_is_not_repeated_whole():
    with pytest.raises(armlab.ScenarioError) as e:
        armlab.load_scenario(set={"arm.q0_rad": [0.1] * 100_000})
    assert len(str(e.value)) < 600 and "more characters" in str(e.value)


# --- 9. The same object twice ---------------------------------------------------------------------


def test_the_same_controller_object_twice_is_two_runs_as_a_name_twice_is():
    sc = armlab.load_scenario(set=SHORT)
    pd = PDGravity()
    rows = armlab.compare(sc, [pd, "ct", pd, "ct"])
    assert [r["controller"] for r in rows] == ["pd", "ct", "pd", "ct"]
    assert rows[0]["rms_error_m"] == rows[2]["rms_error_m"]
    # Two different objects with one name are still refused.
    with pytest.raises(ValueError, match="already registered"):
        armlab.compare(sc, [PDGravity(), PDGravity()])


# --- 10. A Gym episode terminates on the step that diverged ---------------------------------------


def test_an_episode_terminates_on_the_step_whose_observation_shows_the_divergence():
    # The step whose observation showed |q̇| = 1709 rad/s returned terminated = False; the
    # next one terminated and repeated the reward.
    env = ArmEnv()
    obs, _ = env.reset(seed=0)
    for k in range(500):
        obs, r, term, trunc, info = env.step(np.array([3000.0, -3000.0]))
        rate = np.abs(obs[2:4]).max()
        if term:
            assert "diverged" in info and rate > 100.0, (k, rate, info)
            break
        assert rate <= 100.0, f"step {k}: |q̇| = {rate} rad/s and not terminated"
    else:
        raise AssertionError("never diverged")


# --- 11. tune when every run diverges -------------------------------------------------------------


class Wild(PDGravity):
    """A PD that pushes far too hard: every run diverges, whatever its gain."""

    name = "wild"
    params = {"kp": 5.0, "kd": 300.0}
    rate = ("kp", "k_P", 1.0, 10.0)

    def control(self, obs):
        return np.array([1e4, -1e4]) * self.params["kp"]


def test_tune_when_every_run_diverges_reports_the_base_rate_not_the_top_of_the_grid(short_suite):
    [c] = armlab.tune(short_suite, [Wild()], set={"timing.duration_s": 1.0})
    assert c["kept_base"] and not c["feasible"]
    assert c["rate"] == 5.0, "the base's own rate, not the top of the grid (10)"
    assert "grid_best" not in c and c["objective"] is None or not math.isfinite(c["objective"])


# --- 12. armlab never mutates the user's object ---------------------------------------------------


def test_no_call_changes_the_users_controller(short_suite):
    # After run(load_scenario(set={"controller.cartpd.kp": 5000}), pd), pd.params stayed 5000
    # and every later call treated it as the default.
    pd = PDGravity()
    before = copy.deepcopy(vars(pd))
    sc = armlab.load_scenario(set=SHORT)
    first = armlab.compare(sc, [pd])[0]["rms_error_late_m"]
    stiff = armlab.load_scenario(set={**SHORT, "controller.pd.kp": 5000.0})
    assert armlab.run(stiff, pd).controller.params["kp"] == 5000.0
    armlab.robustness(short_suite, [pd], set=SHORT)
    armlab.margins(short_suite, [pd], set=SHORT)
    armlab.tune(short_suite, [pd], set=SHORT)
    assert vars(pd) == before and PDGravity.params == {"kp": 3000.0, "kd": 300.0}
    assert armlab.compare(sc, [pd])[0]["rms_error_late_m"] == first


# --- 13. --with fragments are whole tables ----------------------------------------------------------


def test_a_with_fragment_sets_a_whole_trajectory(tmp_path, short_suite):
    frag = tmp_path / "circle.toml"
    frag.write_text('[trajectory]\nkind = "circle"\ncenter_m = [1.0, 0.5]\nradius_m = 0.3\nperiod_s = 4.0\n')
    rows = armlab.robustness(short_suite, ["ct"], with_=frag, set=SHORT)
    assert len(rows) == 2 and not rows[0]["runs"][0]["diverged"]
    frag.write_text('[trajectory]\nkind = "circle"\ncenter_m = [1.0, 0.5]\nradius_m = -0.3\nperiod_s = 4.0\n')
    with pytest.raises(armlab.ScenarioError, match=rf"{frag}:4:1: key `trajectory\.radius_m`"):
        armlab.robustness(short_suite, ["ct"], with_=frag, set=SHORT)


# --- New-user friction ----------------------------------------------------------------------------


def test_import_armlab_alone_lets_gymnasium_make_the_env():
    out = child(
        """
        import armlab, gymnasium
        env = gymnasium.make("armlab/Arm-v0")
        print(type(env.unwrapped).__name__, env.observation_space.shape)
        """
    )
    assert "ArmEnv (10,)" in out, out
