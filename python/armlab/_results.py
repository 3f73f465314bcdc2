"""armlab's results as typed records: each a ``dict`` (so ``dict(r)``, ``r["key"]``,
``json.dumps`` and comparisons work as they did) whose keys are also attributes
(``r.rms_error_late_m``). The keys and units are those of the command line's ``--json``.

Keys renamed since (``scheme`` → ``controller``, ``eta…`` → ``rate…``) are still read under
their old names, as ``r["scheme"]`` or ``r.scheme``, with a ``DeprecationWarning``."""

from __future__ import annotations

import warnings
from typing import Any, Callable, Dict, List, Optional, Tuple, Type, TypeVar

R = TypeVar("R", bound="Record")


class Record(dict):
    """A result: a dict whose keys are also read as attributes."""

    __slots__ = ()

    #: Old key → its new name, read with a ``DeprecationWarning`` (``r["old"]`` and ``r.old``).
    _renamed: Dict[str, str] = {}

    def __missing__(self, key: Any) -> Any:
        new = self._renamed.get(key) if isinstance(key, str) else None
        if new is None or not dict.__contains__(self, new):
            raise KeyError(key)
        warnings.warn(
            f"{type(self).__name__}: the key {key!r} is now {new!r}",
            DeprecationWarning,
            stacklevel=2,
        )
        return dict.__getitem__(self, new)

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"{type(self).__name__} has no field {name!r}") from None

    def __dir__(self) -> List[str]:
        return sorted(set(super().__dir__()) | set(self.keys()))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({dict.__repr__(self)})"

    #: How the values of some keys are wrapped: key → record class (a list of them for a list).
    _nested: Dict[str, Callable[[Any], Any]] = {}

    @classmethod
    def of(cls: Type[R], data: Any) -> R:
        """``data`` (the library's result as plain values) as this record, nested records too."""
        out = cls(data)
        for key, wrap in cls._nested.items():
            if key in out and out[key] is not None:
                dict.__setitem__(out, key, wrap(out[key]))
        return out


def _list_of(cls: Type[Record]) -> Callable[[Any], list]:
    return lambda items: [cls.of(x) for x in items]


class Summary(Record):
    """One run's summary (``compare --json``'s rows). NaN is None."""

    __slots__ = ()
    scenario: str
    controller: str
    rms_error_m: Optional[float]
    rms_error_late_m: Optional[float]
    max_error_m: Optional[float]
    final_error_m: Optional[float]
    converge_time_s: Optional[float]
    rms_v: Optional[float]
    rms_phi: Optional[float]
    peak_torque_nm: Optional[float]
    diverged: bool
    steps: int
    wall_s: Optional[float]
    steps_per_s: Optional[float]
    _renamed = {"scheme": "controller"}


class RobustnessRow(Record):
    """One effect of the robustness matrix: its name and every controller's summary on it."""

    __slots__ = ()
    effect: str
    runs: List[Summary]
    _nested = {"runs": _list_of(Summary)}


class Probe(Record):
    """One run of a margins scan."""

    __slots__ = ()
    rate: float
    rms_error_late_m: Optional[float]
    diverged: bool
    works: bool
    _renamed = {"eta": "rate"}


class Margin(Record):
    """One controller on one scenario of a margins scan (``margins --json``'s rows)."""

    __slots__ = ()
    controller: str
    scenario: str
    rate_own: float
    baseline: str
    ct_rms_error_late_m: Optional[float]
    rate_low: Optional[float]
    rate_high: Optional[float]
    rate_best: Optional[float]
    rms_error_late_best_m: Optional[float]
    margin: Optional[float]
    rms_error_late_own_m: Optional[float]
    regret: Optional[float]
    converges_anywhere: bool
    intervals: List[Tuple[float, float]]
    open_above: bool
    probes: List[Probe]
    _nested = {"probes": _list_of(Probe)}
    _renamed = {
        "scheme": "controller",
        "eta_own": "rate_own",
        "eta_low": "rate_low",
        "eta_high": "rate_high",
        "eta_best": "rate_best",
    }


class Choice(Record):
    """One controller's tuned rate (``tune --json``'s rows); ``grid_best`` only when the base's
    rate is kept."""

    __slots__ = ()
    controller: str
    rate: float
    by: str
    objective: Optional[float]
    min_margin: float
    tightest: str
    feasible: bool
    kept_base: bool
    excluded: List[str]
    _renamed = {"scheme": "controller", "eta": "rate"}


class SweepCase(Record):
    """A case of a sweep: its index, controller and axis values (as TOML text; read them as
    ``case["values"]``, since ``values`` is also a dict's method)."""

    __slots__ = ()
    index: int
    controller: str
    _renamed = {"scheme": "controller"}


class CaseResult(Record):
    """A case of a sweep and its summary."""

    __slots__ = ()
    case: SweepCase
    summary: Summary
    _nested = {"case": SweepCase.of, "summary": Summary.of}


class SweepOutput(Record):
    """A sweep's results (``sweep --json``)."""

    __slots__ = ()
    name: str
    fingerprint: str
    shard: Tuple[int, int]
    total_cases: int
    axes: List[str]
    results: List[CaseResult]
    _nested = {"results": _list_of(CaseResult)}


class BoardRow(Record):
    """An entry's row of a benchmark's leaderboard (``benchmark --json``'s ``board``): its place,
    its primary score with the 95% interval (``primary["value"]``, ``primary["lo"]``,
    ``primary["hi"]``), the aggregates, the per-suite means, P(improvement over ct), the runs
    that converged, the worst floor-regret and ratio to ct with where, and its margins."""

    __slots__ = ()
    rank: int
    entry: str
    primary: Dict[str, Any]
    aggregates: Dict[str, Any]
    suites: Dict[str, float]
    p_improvement_over_ct: Dict[str, Any]
    converged: Tuple[int, int]
    worst_regret: Dict[str, Any]
    worst_ratio_to_ct: Dict[str, Any]
    median_converge_s: Optional[float]
    peak_torque_nm: Optional[float]
    step_margin: Optional[Dict[str, Any]]
    rate_insensitive: Optional[Tuple[int, int]]
    delay_margin: Optional[Dict[str, Any]]
    effects: Dict[str, Dict[str, Dict[str, Any]]]
    _renamed = {"eta_insensitive": "rate_insensitive"}


class BenchmarkResults(Record):
    """A benchmark's merged, scored results (``benchmark --json``): ``meta`` (the protocol, its
    hash, the build, the entries, scenarios, seeds and reference values), ``board`` (best
    first), ``improvement`` (P(entry i > entry j)), ``profiles``, ``heatmap``, and every scored
    run and margin search. ``row(name)`` is an entry's row of the board."""

    __slots__ = ()
    meta: Dict[str, Any]
    board: List[BoardRow]
    improvement: List[List[Dict[str, Any]]]
    profiles: List[Dict[str, Any]]
    heatmap: List[List[float]]
    runs: List[Dict[str, Any]]
    margins: List[Dict[str, Any]]
    _nested = {"board": _list_of(BoardRow)}

    def row(self, entry: str) -> BoardRow:
        """The board's row of the entry named ``entry``."""
        for r in self["board"]:
            if r["entry"] == entry:
                return r
        names = ", ".join(r["entry"] for r in self["board"])
        raise KeyError(f"no entry {entry!r} on the board (it has {names})")


class BenchmarkShard(Record):
    """One shard of a benchmark (``benchmark --shard``'s JSON): ``meta``, ``shard`` ([i, n]), its
    runs and margin searches; merge shards with ``armlab.benchmark_merge``."""

    __slots__ = ()
    meta: Dict[str, Any]
    shard: Tuple[int, int]
    runs: List[Dict[str, Any]]
    margins: List[Dict[str, Any]]
