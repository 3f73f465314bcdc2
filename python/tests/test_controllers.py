"""Python controllers in armlab's Rust loop: the paper's computed torque rewritten in Python gives
the built-in ct's summary, and a Python PD goes through robustness and margins as a built-in does."""

import numpy as np
import pytest

import armlab
from conftest import SHORT, CartesianCT, IntegralCT, PDGravity, same_run

# Summary keys that are numbers of the run.
NUMBERS = ["rms_error_m", "rms_error_late_m", "max_error_m", "final_error_m", "converge_time_s", "rms_v", "rms_phi", "peak_torque_nm"]


def test_python_ct_reproduces_builtin_ct_on_the_paper_scenario(paper):
    kp, kd = paper.gains()
    py = armlab.run(paper, CartesianCT(kp, kd))
    ct = armlab.run(paper, "ct")
    a, b = py.summary, ct.summary
    assert a["controller"] == "py_ct" and b["controller"] == "ct"
    # The key's old name, `scheme`, still reads (as a key and as an attribute), with a warning,
    # but is not one of the record's keys.
    assert "scheme" not in a and a.controller == "py_ct"
    with pytest.warns(DeprecationWarning, match="'scheme' is now 'controller'"):
        assert a["scheme"] == "py_ct"
    with pytest.warns(DeprecationWarning):
        assert b.scheme == "ct"
    with pytest.raises(AttributeError):
        a.no_such_field
    assert not a["diverged"] and a["steps"] == b["steps"] == 8000
    for k in ["rms_error_m", "rms_error_late_m", "max_error_m", "final_error_m", "converge_time_s", "peak_torque_nm"]:
        assert (a[k] is None and b[k] is None) or a[k] == pytest.approx(b[k], rel=1e-9, abs=0), k
    # ct never gets within the convergence threshold on the wrong model (None in both).
    assert a["converge_time_s"] is None
    # ct learns nothing: no v, no Φ, in either.
    assert a["rms_phi"] == b["rms_phi"] == 0.0
    # The same torques at every instant, to rounding, and so the same path.
    np.testing.assert_allclose(py.tau, ct.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(py.x, ct.x, rtol=0, atol=1e-12)
    # The paper's ct on a 10% wrong model leaves a steady error: the tracking is not exact.
    assert 1e-4 < a["rms_error_late_m"] < 1e-2


def test_python_ct_in_compare_is_batched_and_equals_its_lone_run(paper):
    kp, kd = paper.gains()
    ctl = CartesianCT(kp, kd)
    rows = armlab.compare(paper, ["ct", ctl, "u"])
    assert [r["controller"] for r in rows] == ["ct", "py_ct", "u"]
    same_run(rows[1], armlab.run(paper, ctl).summary)
    for k in ["rms_error_m", "rms_error_late_m", "final_error_m"]:
        assert rows[1][k] == pytest.approx(rows[0][k], rel=1e-9), k
    # The NN scheme u beats ct on the wrong model, as in the paper.
    assert rows[2]["rms_error_late_m"] < rows[0]["rms_error_late_m"]


def test_every_run_of_a_multi_run_command_gets_its_own_copy(paper):
    pd = PDGravity()
    sc = armlab.load_scenario(set=SHORT)
    armlab.compare(sc, [pd])
    assert not hasattr(pd, "calls"), "compare ran the caller's object instead of a copy"
    run = armlab.run(sc, pd)
    assert not hasattr(pd, "calls"), "run ran the caller's object instead of a copy"
    assert run.controller is not pd and run.controller.calls == 400  # one call per instant at T = 10 ms
    assert pd.params == {"kp": 3000.0, "kd": 300.0}


def test_python_pd_through_robustness(short_suite):
    pd = PDGravity()
    rows = armlab.robustness(short_suite, ["ct", pd], set=SHORT)
    assert [r["effect"] for r in rows] == ["coulomb_0p5", "viscous"]
    for row in rows:
        ct, mine = row["runs"]
        assert (ct["controller"], mine["controller"]) == ("ct", "pd")
        assert not mine["diverged"] and mine["steps"] == ct["steps"]
        # Stiff Cartesian PD (about 30 rad/s on this arm) follows within a few millimetres.
        assert mine["rms_error_late_m"] < 5e-3, row
        # Each run equals the same scenario run alone (batched worlds change nothing).
        sc = armlab.load_scenario(short_suite / f"{row['effect']}.toml", set=SHORT)
        same_run(mine, armlab.run(sc, pd).summary)


def test_python_pd_through_margins(short_suite):
    pd = PDGravity()
    rows = armlab.margins(short_suite, [pd], set=SHORT)
    assert [(r["controller"], r["scenario"]) for r in rows] == [("pd", "coulomb_0p5"), ("pd", "viscous")]
    for r in rows:
        assert r["rate_own"] == 3000.0
        # The keys' old names still read, with a warning: the margin's and its probes'.
        with pytest.warns(DeprecationWarning):
            assert (r.eta_own, r["eta_high"], r.scheme) == (r.rate_own, r.rate_high, r.controller)
        with pytest.warns(DeprecationWarning):
            assert r.probes[0]["eta"] == r.probes[0].rate
        probes = r["probes"]
        rates = [p["rate"] for p in probes]
        assert rates[0] == 100.0 and max(rates) == 10000.0
        for p in probes:
            assert p["works"] == (not p["diverged"] and p["rms_error_late_m"] < r["ct_rms_error_late_m"])
        # Stiffer is better for a PD on this arm: the softest gain does not beat ct, a stiff one does.
        grid = sorted((p for p in probes), key=lambda p: p["rate"])
        assert not grid[0]["works"] and r["converges_anywhere"]
        assert r["rate_low"] is not None and r["rate_low"] > 100.0
        # A probe is the run with controller.pd.kp set to its rate, exactly.
        p = grid[len(grid) // 2]
        sc = armlab.load_scenario(
            armlab.scenarios_dir() / "robustness" / f"{r['scenario']}.toml",
            set={**SHORT, "controller.pd.kp": p["rate"]},
        )
        direct = armlab.run(sc, pd).summary
        assert direct["rms_error_late_m"] == p["rms_error_late_m"]


def test_margins_refuses_a_controller_without_a_rate(short_suite, paper):
    kp, kd = paper.gains()
    with pytest.raises(ValueError, match="no learning rate"):
        armlab.margins(short_suite, [CartesianCT(kp, kd)], set=SHORT)


def test_a_learning_python_controller_reports_its_command_as_a_builtin_does(paper):
    kp, kd = paper.gains()
    run = armlab.run(paper, IntegralCT(kp, kd, paper.control_period_s))
    ctl = run.controller
    assert len(ctl.trace) == len(run.t) == 800
    # U, F, Φ, v and τ of every instant are what the controller returned, bit for bit.
    for k in ["tau", "u", "f", "phi", "v"]:
        np.testing.assert_array_equal(getattr(run, k), np.array([c[k] for c in ctl.trace]), err_msg=k)
    # The summary's RMS ‖Φ‖ and ‖v‖ are taken over them as for a built-in.
    s = run.summary
    assert s["rms_phi"] == pytest.approx(np.sqrt(np.mean(np.sum(run.phi**2, axis=1))), rel=1e-12)
    assert s["rms_v"] == pytest.approx(np.sqrt(np.mean(np.sum(run.v**2, axis=1))), rel=1e-12)
    assert s["rms_phi"] > 0.1
    # What it learns removes most of the steady error the 10% wrong model leaves ct with.
    ct = armlab.run(paper, "ct").summary
    assert s["rms_error_late_m"] < ct["rms_error_late_m"] / 10
    assert not s["diverged"]


def test_a_parameter_norm_past_the_bound_stops_the_run_as_a_divergence(paper):
    kp, kd = paper.gains()
    run = armlab.run(paper, IntegralCT(kp, kd, paper.control_period_s, l1_after=1.0))
    assert run.summary["diverged"] and run.t[-1] == 1.0 and len(run.controller.trace) == 101
    assert run.events == [{"t": 1.0, "kind": "diverged", "detail": "adapted parameters Σ|w| = 2.000e6 passed 1e6"}]


def test_python_pd_through_tune(short_suite):
    pd = PDGravity()
    margins = armlab.margins(short_suite, [pd], set=SHORT)
    [choice] = armlab.tune(short_suite, [pd], set=SHORT, objective="worst", min_margin=2.0)
    assert choice["controller"] == "pd" and choice["by"] == "worst"
    assert choice["feasible"] and choice["min_margin"] >= 2.0 and not choice["excluded"]
    # The chosen gain is a point of the scan, and the objective is the worst late-error ratio to
    # ct there, recomputed from the margins rows.
    ratios = []
    for r in margins:
        [probe] = [p for p in r["probes"] if p["rate"] == choice["rate"]]
        assert probe["works"]
        ratios.append(probe["rms_error_late_m"] / r["ct_rms_error_late_m"])
    assert choice["objective"] == pytest.approx(max(ratios), rel=1e-12)
    assert choice["objective"] < 1.0  # it beats ct everywhere at the chosen gain
    [by_regret] = armlab.tune(short_suite, [pd], set=SHORT, objective="regret")
    assert by_regret["by"] == "regret" and by_regret["objective"] >= 1.0
    with pytest.raises(ValueError, match="objective: expected worst, median or regret"):
        armlab.tune(short_suite, [pd], set=SHORT, objective="best")
    with pytest.raises(ValueError, match="min_margin: expected a positive factor"):
        armlab.tune(short_suite, [pd], set=SHORT, min_margin=0.0)


def test_a_sweep_file_names_a_python_controller_and_sets_its_params(tmp_path):
    paper = (armlab.scenarios_dir() / "paper.toml").as_posix()
    file = tmp_path / "pd_sweep.toml"
    file.write_text(
        f'base = "{paper}"\n'
        'controllers = ["ct", "pd"]\n'
        'set = ["timing.duration_s=2.0"]\n'
        "[[axes]]\n"
        'key = "controller.pd.kp"\n'
        "values = [1000.0, 3000.0]\n"
    )
    pd = PDGravity()
    out = armlab.sweep(file, [pd])
    assert out["axes"] == ["controller.pd.kp"] and out["total_cases"] == 4
    cases = {(r["case"]["controller"], r["case"]["values"][0][1]): r["summary"] for r in out["results"]}
    assert set(cases) == {("ct", "1000.0"), ("ct", "3000.0"), ("pd", "1000.0"), ("pd", "3000.0")}
    # Each PD case is the lone run with that gain set; ct does not read pd's table.
    for kp in (1000.0, 3000.0):
        sc = armlab.load_scenario(set={"timing.duration_s": 2.0, "controller.pd.kp": kp})
        same_run(cases[("pd", str(kp))], armlab.run(sc, pd).summary)
    same_run(cases[("ct", "1000.0")], cases[("ct", "3000.0")])
    # A stiffer PD follows more closely.
    assert cases[("pd", "3000.0")]["rms_error_late_m"] < cases[("pd", "1000.0")]["rms_error_late_m"]
    # Without the controller, the file names one armlab does not know.
    with pytest.raises(ValueError, match="pd"):
        armlab.sweep(file)
