"""The three-link arm (task (x, y, φ)) from Python: the same API, arrays of three. Computed
torque written in Python reproduces the built-in ct, a Python PD goes through the three-link
robustness suite, a learning controller's Φ and v reach the log, and a picture has three links."""

import numpy as np
import pytest

import armlab
from conftest import SHORT, CartesianCT, IntegralCT, PDGravity, same_run
from test_log import column, read


def test_the_scenario_and_its_model_have_three_links(three_link):
    assert three_link.links == 3 and 3 in armlab.SUPPORTED_LINKS
    m = three_link.nominal_model()
    assert m.n == 3 and m.lengths_m.shape == (3,)
    kp, kd = three_link.gains()
    assert kp.shape == kd.shape == (3, 3)
    q = np.array([0.3, 0.5, -0.4])
    x = m.X(q)
    # X = (x, y, φ) with φ = q1 + q2 + q3, the last link's absolute angle.
    assert x.shape == (3,) and x[2] == pytest.approx(q.sum(), abs=1e-15)
    assert m.D(q).shape == (3, 3) and np.allclose(m.D(q), m.D(q).T)
    # J's last row is ∂φ/∂q = (1, 1, 1).
    np.testing.assert_allclose(m.J(q)[2], [1.0, 1.0, 1.0], atol=1e-15)
    with pytest.raises(ValueError, match=r"q: expected an array of shape \(3,\), got shape \(2,\)"):
        m.D(np.zeros(2))


def test_python_ct_reproduces_builtin_ct_on_three_links(three_link):
    kp, kd = three_link.gains()
    py = armlab.run(three_link, CartesianCT(kp, kd))
    ct = armlab.run(three_link, "ct")
    assert py.tau.shape == (800, 3) and py.summary["steps"] == ct.summary["steps"] == 8000
    for k in ["rms_error_m", "rms_error_late_m", "max_error_m", "final_error_m", "peak_torque_nm"]:
        assert py.summary[k] == pytest.approx(ct.summary[k], rel=1e-9, abs=0), k
    np.testing.assert_allclose(py.tau, ct.tau, rtol=1e-9, atol=1e-9)
    # Batched beside the built-ins in compare: the same run, and the NN scheme u beats ct 10×.
    rows = armlab.compare(three_link, ["ct", CartesianCT(kp, kd), "u"])
    assert [r["controller"] for r in rows] == ["ct", "py_ct", "u"]
    same_run(rows[1], py.summary)
    assert rows[2]["rms_error_late_m"] < rows[0]["rms_error_late_m"] / 10


def test_python_pd_through_the_three_link_suite(short_suite_three_link):
    # The two-link PD's gains (k_P 3000, k_D 300) diverge within 0.03 s here: through Jᵀ they
    # act on the light wrist, and at T = 10 ms k_D T/I is far past the discrete-time limit
    # (k_D = 30 already diverges; 20 does not).
    soft = {**SHORT, "controller.pd.kp": 100.0, "controller.pd.kd": 20.0}
    pd = PDGravity()
    rows = armlab.robustness(short_suite_three_link, ["ct", pd], set=soft)
    assert [r["effect"] for r in rows] == ["coulomb_0p5_3l", "viscous_3l"]
    for row in rows:
        ct, mine = row["runs"]
        assert (ct["controller"], mine["controller"]) == ("ct", "pd") and not mine["diverged"]
        file = row["effect"].removesuffix("_3l") + ".toml"
        sc = armlab.load_scenario(short_suite_three_link / file, set=soft)
        assert sc.links == 3
        same_run(mine, armlab.run(sc, pd).summary)
    margins = armlab.margins(short_suite_three_link, [pd], set=soft)
    assert [(r["controller"], r["rate_own"]) for r in margins] == [("pd", 100.0), ("pd", 100.0)]
    for r in margins:
        # With k_D = 20 a stiffer PD beats ct tenfold (k_P about 2000-3000), and the scan finds
        # where the discrete loop gives out: between 3000 and 5000, everything above diverges.
        assert r["rms_error_late_best_m"] < r["ct_rms_error_late_m"] / 10, r["scenario"]
        assert 3000.0 < r["rate_high"] < 5000.0, r["scenario"]
        stiff = [p for p in r["probes"] if p["rate"] >= 5000.0]
        assert stiff and all(p["diverged"] for p in stiff), r["scenario"]


def test_a_learning_controller_on_three_links_is_logged(tmp_path, three_link):
    ctl = IntegralCT(*three_link.gains(), three_link.control_period_s)
    path = tmp_path / "three.mcap"
    run = armlab.run(three_link, ctl, out=path)
    assert run.phi.shape == (800, 3) and np.abs(run.phi[:, 2]).max() > 0
    ctl_msgs = read(path)["/controller"]
    for field in ["phi", "v", "u", "f"]:
        np.testing.assert_array_equal(getattr(run, field), column(ctl_msgs, field), err_msg=field)
        np.testing.assert_array_equal(getattr(run, field), [c[field] for c in run.controller.trace], err_msg=field)
    ct = armlab.run(three_link, "ct").summary
    assert run.summary["rms_error_late_m"] < ct["rms_error_late_m"] / 10


def test_the_picture_of_a_three_link_arm_draws_the_wrist(three_link):
    def picture(q):
        h, w, rgb = armlab._native.draw_arm(three_link, np.array(q), 0.0, 320, 240)
        assert (h, w, len(rgb)) == (240, 320, 240 * 320 * 3)
        return np.frombuffer(rgb, dtype=np.uint8).reshape(h, w, 3)

    a, b = picture([0.3, 0.5, -0.4]), picture([0.3, 0.5, 0.8])
    # The same shoulder and elbow, the wrist turned by 1.2 rad: only the third link moves, so
    # the pictures differ, but in a small part of the frame (one 0.5 m link of a 3.15 m view).
    changed = (np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 60).mean()
    assert 0.001 < changed < 0.05, changed
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        armlab._native.draw_arm(three_link, np.zeros(2), 0.0)
