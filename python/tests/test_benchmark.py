"""armlab.benchmark: a protocol from Python, with Python controllers as entries on the same
leaderboard as the built-ins, scored exactly as the command line scores them."""

import json
from pathlib import Path

import pytest

import armlab
from conftest import CartesianCT, PDGravity

# The tests' small protocol (two 2 s scenarios, five seeds, coarse margin searches), shared with
# the Rust tests (tests/benchmark.rs).
OWN = "own"  # the variant of a run at the entry's own rates, the one that is scored
TINY = Path(__file__).resolve().parents[2] / "tests" / "data" / "benchmark" / "tiny.toml"


@pytest.fixture(scope="module")
def gains():
    return armlab.load_scenario().gains()


@pytest.fixture(scope="module")
def whole(gains):
    """The tiny protocol with ct (always first), u (by name) and a Python Cartesian computed
    torque and PD-plus-gravity as entries."""
    kp, kd = gains
    return armlab.benchmark(TINY, [CartesianCT(kp, kd), PDGravity()], entries=["u"])


def test_python_entries_are_on_the_board_beside_the_builtins(whole):
    assert isinstance(whole, armlab.BenchmarkResults)
    names = [e["name"] for e in whole.meta["entries"]]
    assert names == ["ct", "py_ct", "pd", "u"]
    assert sorted(r.entry for r in whole.board) == sorted(names)
    assert [r.rank for r in whole.board] == [1, 2, 3, 4]
    # Every entry ran every scenario × seed at its own rates: 2 scenarios × 5 seeds; an entry with
    # a rate ran each scenario once more at ten times it (seed 1), for the η-insensitivity check.
    for name in names:
        own = [r for r in whole.runs if r["entry"] == name and r["variant"] == OWN]
        more = [r for r in whole.runs if r["entry"] == name and r["variant"] != OWN]
        assert len(own) == 10, name
        assert len(more) == (2 if name in ("pd", "u") else 0), name
    assert whole.meta["hash"] and whole.meta["build"]["armlab"] == armlab.__version__


def test_a_python_computed_torque_scores_as_the_builtin_ct(whole):
    ct, py = whole.row("ct"), whole.row("py_ct")
    # The same law in NumPy: its every run's late error equals ct's to rounding.
    ratios = [r["ratio_to_ct"] for r in whole.runs if r["entry"] == "py_ct" and r["variant"] == OWN]
    assert len(ratios) == 10 and all(abs(x - 1) < 1e-6 for x in ratios), ratios
    assert py.primary["value"] == pytest.approx(ct.primary["value"], abs=1e-6)
    assert tuple(py.converged) == tuple(ct.converged) == (10, 10)
    # ct's P(improvement over itself) is ½ by definition; a copy of ct that differs by rounding
    # is no improvement either (scores within 1e-9 tie).
    assert ct.p_improvement_over_ct["value"] == 0.5
    assert py.p_improvement_over_ct["value"] == 0.5
    # Not a learning controller: no step margin. A margin's runs "work" when they beat ct by more
    # than rounding, so ct has no delay margin and its copy fails as it is on every scenario.
    assert py.step_margin is None and ct.step_margin is None
    assert ct.delay_margin is None
    assert py.delay_margin["median"] == 0 and py.delay_margin["fails_as_is"] == py.delay_margin["searches"] == 2
    # Nor an effect margin: with the effect at its base magnitude the copy already fails (ties).
    assert ct.effects == {}
    assert sorted(py.effects) == ["noise_rad", "payload_kg"]
    assert all(m["value"] is None for bases in py.effects.values() for m in bases.values())


def test_the_learning_entries_beat_ct_where_they_converge(whole):
    ct, u = whole.row("ct"), whole.row("u")
    # On the paper scenario u learns the 10% model error away and beats ct on every seed; with
    # one period of control delay (s/delay) u diverges on every seed and scores 0.
    paper = lambda name: [r for r in whole.runs if r["entry"] == name and r["variant"] == OWN and r["scenario"] == "s/paper"]
    delay = lambda name: [r for r in whole.runs if r["entry"] == name and r["variant"] == OWN and r["scenario"] == "s/delay"]
    assert all(a["score"] > b["score"] for a, b in zip(sorted(paper("u"), key=lambda r: r["seed"]), sorted(paper("ct"), key=lambda r: r["seed"])))
    assert all(r["diverged"] and r["score"] == 0 for r in delay("u"))
    assert tuple(u.converged) == (5, 10)
    # So P(u > ct) is 1 on one stratum and 0 on the other: ½, and the ranking by mean score
    # still puts u first (0.999 and 0 against ct's 0.27 and 0.43).
    assert u.p_improvement_over_ct["value"] == 0.5
    assert u.rank == 1 and u.primary["value"] > ct.primary["value"]
    assert u.step_margin is not None and u.step_margin["searches"] >= 1
    # The Python PD's rate (k_P) gets a step margin as a built-in's rate does.
    pd = whole.row("pd")
    assert pd.step_margin is not None and pd.step_margin["searches"] >= 1
    for r in whole.board:
        assert r.primary["lo"] <= r.primary["value"] <= r.primary["hi"], r.entry


def test_shards_from_python_merge_to_the_whole(whole, gains, tmp_path):
    kp, kd = gains
    dirs = []
    for i in range(2):
        d = tmp_path / f"shard{i}"
        part = armlab.benchmark(TINY, [CartesianCT(kp, kd), PDGravity()], entries=["u"], shard=(i, 2), out_dir=d)
        assert isinstance(part, armlab.BenchmarkShard) and tuple(part.shard) == (i, 2)
        assert (d / f"benchmark-shard-{i}-of-2.json").is_file()
        dirs.append(d)
    merged = armlab.benchmark_merge(dirs, out_dir=tmp_path / "merged")
    assert merged.board == whole.board
    assert merged.runs == whole.runs
    for f in ["results.json", "leaderboard.md", "leaderboard.html"]:
        assert (tmp_path / "merged" / f).stat().st_size > 0, f
    saved = json.loads((tmp_path / "merged" / "results.json").read_text())
    assert [r["entry"] for r in saved["board"]] == [r.entry for r in whole.board]
    assert "py_ct" in (tmp_path / "merged" / "leaderboard.md").read_text()


def test_the_callers_controller_is_not_touched(gains):
    pd = PDGravity()
    before = dict(pd.params)
    armlab.benchmark(TINY, [pd], quick=True)
    assert not hasattr(pd, "calls"), "the benchmark ran the caller's object instead of a copy"
    assert pd.params == before


def test_bad_benchmark_input_is_refused_by_name(tmp_path, gains):
    with pytest.raises(armlab.ScenarioError, match="nothing.toml"):
        armlab.benchmark(tmp_path / "nothing.toml")
    with pytest.raises(armlab.ScenarioError, match="already on the leaderboard"):
        armlab.benchmark(TINY, ["ct"], quick=True)
    with pytest.raises(armlab.ScenarioError, match="shard 2/2"):
        armlab.benchmark(TINY, quick=True, shard=(2, 2))
    with pytest.raises(ValueError, match="shard"):
        armlab.benchmark(TINY, quick=True, shard=(1, 2, 3))
    with pytest.raises(armlab.ScenarioError, match="no benchmark-shard"):
        armlab.benchmark_merge([tmp_path])

    class Raises(armlab.Controller):
        name = "raises"

        def control(self, obs):
            raise ZeroDivisionError("the user's bug")

    with pytest.raises(armlab.ControllerError, match="raises"):
        armlab.benchmark(TINY, [Raises()], quick=True)
    # Nothing was written for a refused or failed benchmark.
    assert list(tmp_path.iterdir()) == []


def test_the_shipped_protocol_is_embedded():
    v1 = armlab.benchmarks_dir() / "v1.toml"
    assert v1.is_file() and (armlab.benchmarks_dir() / "v1" / "reference.json").is_file()
    assert (armlab.scenarios_dir() / "robustness").is_dir()
    assert armlab.scenarios_dir().parent == armlab.benchmarks_dir().parent
