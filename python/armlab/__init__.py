"""armlab from Python: the Rust testbed's scenarios, runs and suites, Python controllers in its
control loop on a rapier2d arm, and Gymnasium environments (``armlab.gym``).

>>> import armlab
>>> sc = armlab.load_scenario()                    # the paper scenario
>>> rows = armlab.compare(sc, ["ct", "u"])         # the rows of `armlab compare --json`
>>> run = armlab.run(sc, "tau")                    # NumPy arrays, one row per control instant

A controller of your own is any object with ``control(self, obs) -> N joint torques`` and a
``name``; see ``Controller`` for the optional parts.
"""

from __future__ import annotations

import hashlib
import operator
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

from . import _native
from ._errors import ArmlabError, ControllerError, LogError, ScenarioError
from ._results import (
    BenchmarkResults,
    BenchmarkShard,
    BoardRow,
    Choice,
    Margin,
    Probe,
    Record,
    RobustnessRow,
    Summary,
    SweepOutput,
)
from ._native import LINKS, SUPPORTED_LINKS, Model, Obs, Run, Scenario

__all__ = [
    "LINKS",
    "SUPPORTED_LINKS",
    "ArmlabError",
    "BenchmarkResults",
    "BenchmarkShard",
    "BoardRow",
    "Choice",
    "ControllerError",
    "Margin",
    "Probe",
    "Record",
    "RobustnessRow",
    "Summary",
    "SweepOutput",
    "LogError",
    "ScenarioError",
    "Controller",
    "Model",
    "Obs",
    "Run",
    "Scenario",
    "benchmark",
    "benchmark_merge",
    "benchmarks_dir",
    "builtin_controllers",
    "compare",
    "load_scenario",
    "margins",
    "robustness",
    "run",
    "scenarios_dir",
    "sweep",
    "tune",
]

__version__ = _native.VERSION

PathLike = Union[str, "os.PathLike[str]"]
Overrides = Union[None, Mapping[str, Any], Sequence[str]]
ControllerLike = Union[str, Any]


class Controller:
    """A base class for controllers (optional: any object with the same attributes works).

    - ``name``: letters, digits, ``_`` and ``-``; it must not be a built-in's;
    - ``control(obs)``: N joint torques in N·m, held over the control period, or a dict with
      ``tau`` and any of ``u``, ``f``, ``phi``, ``v`` (arrays of N), ``singular`` (bool) and
      ``param_l1`` (Σ|w|), logged and checked as a built-in's command is;
    - ``reset()``: called before each run's first instant;
    - ``description``: one line for tables and legends;
    - ``phi_unit``: the unit of the Φ it returns (N·m when not given);
    - ``params``: a dict, the controller's own scenario table ``[controller.NAME]`` with its
      defaults; before each run armlab sets ``self.params`` to the table in effect on that run's
      scenario (so ``set={"controller.NAME.kp": 100}`` or a margins scan reaches it);
    - ``rate = (key, symbol, lo, hi)``: a key of ``params`` that ``margins`` scans over
      [lo, hi], as it scans a learning rate.

    armlab never changes your object: every run gets its own ``copy.deepcopy`` of it (so runs
    that share a rapier world never share state), and ``run`` hands its copy back as
    ``Run.controller``, with the state it ended the run in.
    """

    name: str = "python"
    description: Optional[str] = None
    phi_unit: Optional[str] = None
    params: Optional[dict] = None
    rate: Optional[tuple] = None

    def reset(self) -> None:
        """Called before the first control instant of each run."""

    def control(self, obs: Obs):  # pragma: no cover - the subclass's
        raise NotImplementedError


def _value(v: Any) -> str:
    """A Python value as the TOML text of a ``--set`` value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if hasattr(v, "tolist"):
        return _value(v.tolist())
    raise TypeError(f"cannot write {v!r} as a scenario value")


def _overrides(set: Overrides) -> list:
    """``set`` (a dict of dotted keys, or ``"key=value"`` strings) as ``--set`` strings."""
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [f"{k}={_value(v)}" for k, v in set.items()]
    if isinstance(set, str):
        return [set]
    return [str(s) for s in set]


def _controllers(controllers: Optional[Iterable[ControllerLike]]) -> Optional[list]:
    """``controllers`` as a list: None stays None (every built-in), one name or controller is a
    list of one, an empty list is refused by the native module."""
    if controllers is None:
        return None
    if isinstance(controllers, str) or hasattr(controllers, "control"):
        return [controllers]
    return list(controllers)


_DATA: Optional[Path] = None


def _data_dir() -> Path:
    """The repository's ``scenarios/`` and ``benchmarks/`` folders, as embedded in the package,
    written once side by side (so that a protocol's ``../scenarios/...`` resolves) to a folder
    under the temporary directory, named by their contents."""
    global _DATA
    if _DATA is not None:
        return _DATA
    files = [("scenarios/" + rel, text) for rel, text in _native.scenario_files()]
    files += [("benchmarks/" + rel, text) for rel, text in _native.benchmark_files()]
    digest = hashlib.sha256(json.dumps(files).encode()).hexdigest()[:16]
    root = Path(tempfile.gettempdir()) / f"armlab-data-{digest}"
    if not (root / ".complete").exists():
        tmp = Path(tempfile.mkdtemp(prefix="armlab-data-"))
        for rel, text in files:
            p = tmp / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text, encoding="utf-8")
        (tmp / ".complete").write_text("")
        try:
            os.replace(tmp, root)
        except OSError:
            # Another process wrote it first: theirs is the same.
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
    _DATA = root
    return root


def scenarios_dir() -> Path:
    """The repository's ``scenarios/`` folder, as embedded in the package (written once to a
    folder under the temporary directory, named by its contents): the suites
    (``scenarios_dir() / "robustness"``) and every example scenario, with their ``base =``
    chains."""
    return _data_dir() / "scenarios"


def benchmarks_dir() -> Path:
    """The repository's ``benchmarks/`` folder, as embedded in the package, beside
    ``scenarios_dir()``: the protocols (``benchmarks_dir() / "v1.toml"``) and their reference
    values."""
    return _data_dir() / "benchmarks"


def load_scenario(path: Optional[PathLike] = None, set: Overrides = None) -> Scenario:
    """The paper scenario when ``path`` is None, else the file (with its ``base =`` chain).

    ``set`` is a dict ``{"timing.duration_s": 5.0}`` or a list ``["timing.duration_s=5"]``, as
    ``--set``. Bad input raises ``ValueError`` with the command line's message (file:line:col,
    key, what was expected).
    """
    return _native.load_scenario(None if path is None else os.fspath(path), _overrides(set))


def run(scenario: Scenario, controller: ControllerLike = "tau", out: Optional[PathLike] = None) -> Run:
    """One run of ``controller`` (a built-in's name or a Python controller) on ``scenario``.

    ``out`` is an MCAP log path. The ``Run`` has NumPy arrays ``t``, ``q``, ``qd``, ``x``,
    ``xd``, ``x_des``, ``xd_des``, ``xdd_des``, ``error``, ``tau``, ``phi``, ``v``, ``u`` and
    ``f`` (one row per control instant), ``extra`` (the controller's named signals of its own,
    name → array, NaN where an instant did not set one), ``events`` (a list of dicts), ``summary`` (a dict
    with the keys and units of ``compare --json``) and, for a Python controller, ``controller``:
    the copy of it that ran (yours is never changed).
    """
    return _native.run(scenario, controller, None if out is None else os.fspath(out))


def compare(scenario: Scenario, controllers: Optional[Iterable[ControllerLike]] = None) -> List[Summary]:
    """Every controller (names and/or Python controllers; None: every built-in) on one scenario,
    in parallel: the rows of ``compare --json``."""
    return [Summary.of(r) for r in _native.compare(scenario, _controllers(controllers))]


def robustness(
    suite: Optional[PathLike] = None,
    controllers: Optional[Iterable[ControllerLike]] = None,
    with_: Optional[PathLike] = None,
    set: Overrides = None,
) -> List[RobustnessRow]:
    """The robustness matrix (``robustness --json``): every controller on every scenario of the
    suite folder (None: the repository's ``scenarios/robustness``). ``with_`` is a file whose
    settings apply to every scenario first (``--with``), ``set`` overrides after it."""
    rows = _native.robustness(
        None if suite is None else os.fspath(suite),
        _controllers(controllers),
        _overrides(set),
        None if with_ is None else os.fspath(with_),
    )
    return [RobustnessRow.of(r) for r in rows]


def margins(
    suite: Optional[PathLike] = None,
    controllers: Optional[Iterable[ControllerLike]] = None,
    set: Overrides = None,
) -> List[Margin]:
    """The stability margins (``margins --json``) of every learning controller named (None: every
    built-in that learns) on the suite: the interval of its rate where it beats ``ct``."""
    rows = _native.margins(None if suite is None else os.fspath(suite), _controllers(controllers), _overrides(set))
    return [Margin.of(r) for r in rows]


def tune(
    suite: Optional[PathLike] = None,
    controllers: Optional[Iterable[ControllerLike]] = None,
    set: Overrides = None,
    objective: str = "worst",
    min_margin: float = 2.0,
) -> List[Choice]:
    """Robust tuning (``tune --json``): one rate per learning controller named (None: every
    built-in that learns) for the whole suite, from its margins scan. ``objective`` is what the
    choice minimises over the suite (``"worst"`` or ``"median"`` late-error ratio to ct, or the
    worst ``"regret"``); every chosen rate keeps ``min_margin`` to the stability edge in every
    scenario where one can."""
    rows = _native.tune(
        None if suite is None else os.fspath(suite),
        _controllers(controllers),
        _overrides(set),
        objective,
        float(min_margin),
    )
    return [Choice.of(r) for r in rows]


def sweep(file: PathLike, controllers: Optional[Iterable[ControllerLike]] = None) -> SweepOutput:
    """Every case of a sweep file (``sweep --json``: ``name``, ``fingerprint``, ``axes`` and
    ``results``, each a case with its axis values and its summary). The file's ``controllers`` may
    name the Python controllers given in ``controllers`` beside the built-ins, and its axes may
    set their ``params`` (``controller.NAME.KEY``)."""
    return SweepOutput.of(_native.sweep(os.fspath(file), _controllers(controllers)))


def benchmark(
    protocol: Optional[PathLike] = None,
    controllers: Optional[Iterable[ControllerLike]] = None,
    entries: Sequence[str] = (),
    quick: bool = False,
    shard: Optional[Tuple[int, int]] = None,
    out_dir: Optional[PathLike] = None,
) -> Union[BenchmarkResults, BenchmarkShard]:
    """A benchmark protocol (None: ``armlab-v1``, ``benchmarks_dir() / "v1.toml"``) exactly as
    ``armlab benchmark`` runs it, with each Python controller of ``controllers`` (and each
    ``NAME`` or ``NAME@FILE`` of ``entries``) as an entry beside the protocol's own: the scored
    results and leaderboard (``benchmark --json``). ``quick`` runs the protocol's quick subset;
    ``shard=(i, n)`` runs one part of n and returns it for ``benchmark_merge``. With ``out_dir``
    the files the command writes are written there too (results.json, leaderboard.md,
    leaderboard.html; a shard's JSON)."""
    path = benchmarks_dir() / "v1.toml" if protocol is None else Path(os.fspath(protocol))
    if shard is not None:
        if isinstance(shard, (str, bytes)) or len(shard) != 2:
            raise ValueError(f"shard: expected a pair (i, n), not {shard!r}")
        shard = (operator.index(shard[0]), operator.index(shard[1]))
    if isinstance(entries, str):
        entries = [entries]
    r = _native.benchmark(
        os.fspath(path),
        _controllers(controllers),
        [str(e) for e in entries],
        bool(quick),
        shard,
        None if out_dir is None else os.fspath(out_dir),
    )
    return BenchmarkShard.of(r) if shard is not None else BenchmarkResults.of(r)


def benchmark_merge(paths: Iterable[PathLike], out_dir: Optional[PathLike] = None) -> BenchmarkResults:
    """Merge benchmark shards (their files, or folders holding one each, as ``benchmark(...,
    shard=(i, n), out_dir=...)`` or ``armlab benchmark --shard`` wrote them) into the whole
    results (``benchmark-merge``); shards of other protocols, builds or entries are refused."""
    if isinstance(paths, (str, bytes, os.PathLike)):
        paths = [paths]
    r = _native.benchmark_merge([os.fspath(p) for p in paths], None if out_dir is None else os.fspath(out_dir))
    return BenchmarkResults.of(r)


def builtin_controllers() -> list:
    """The names of the built-in controllers, in the order armlab's tables list them."""
    return list(_native.builtin_controllers())


def _register_gym() -> None:
    """Register ``armlab/Arm-v0`` with Gymnasium on ``import armlab`` (Gymnasium 1.x loads no
    plugins), so that ``gymnasium.make("armlab/Arm-v0")`` works after it; the environments'
    module itself is imported only when one is made."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - a dependency of the package
        return
    if "armlab/Arm-v0" not in gymnasium.registry:
        gymnasium.register(
            id="armlab/Arm-v0",
            entry_point="armlab.gym:ArmEnv",
            vector_entry_point="armlab.gym:ArmVectorEnv",
        )


_register_gym()
