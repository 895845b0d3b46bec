"""Parameter sweeps: a grid over scene keys, run in parallel - on local
worker threads (each point in the Rust core, GIL released) or on a dask
cluster - with every finished point written at once."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import polars as pl

from . import _core
from ._core import RunError, SceneError
from .folder import ResultFolder, clean_leftovers
from .result import Result, granrs_version, json_safe, write_json
from .scene import Scene, SceneLike, as_scene, error_key

__all__ = [
    "sweep",
    "sweep_points",
    "sweep_tables",
    "run_point",
    "PointOutcome",
    "rows_to_frame",
    "check_sweep",
    "SweepResult",
]

#: Columns that come before the swept parameters in every sweep table.
POINT_COLUMN = "point"
ERROR_COLUMN = "error"
#: How each point ended: ``"ok"``, ``"refused"`` or ``"failed"`` (the
#: column before ``error``; :class:`PointOutcome`).
STATUS_COLUMN = "status"
#: The sweep's description in its output folder: swept keys and values.
SWEEP_FILE = "sweep.json"
#: summary.parquet is rewritten at most this often (seconds) while a sweep
#: runs, and always at its end.
TABLE_INTERVAL = 1.0


def _plain(value: Any) -> Any:
    """A numpy scalar or array as the matching Python value."""
    tolist = getattr(value, "tolist", None)
    return tolist() if callable(tolist) else value


def sweep_points(params: Mapping[str, Iterable[Any]]) -> list[dict[str, Any]]:
    """The grid (cartesian product, last key fastest) as ``{key: value}``
    dicts, in point-index order."""
    keys = list(params)
    columns: list[list[Any]] = []
    for key in keys:
        raw = params[key]
        if isinstance(raw, (str, bytes)):
            raise ValueError(f"sweep values of {key!r} must be a sequence of values, not a string")
        values = _plain(raw)
        values = [_plain(v) for v in (values if isinstance(values, list) else list(values))]
        if not values:
            raise ValueError(f"sweep key {key!r} has no values")
        columns.append(values)
    return [dict(zip(keys, combo)) for combo in itertools.product(*columns)]


def _polars_column(name: str, values: Sequence[Any]) -> pl.Series:
    present = [v for v in values if v is not None]
    if not present:
        # Unmeasurable everywhere (e.g. no breather): numbers are what the
        # column would hold, and a typed column concatenates with later sweeps.
        return pl.Series(name, values, dtype=pl.Float64)
    if all(isinstance(v, bool) for v in present):
        return pl.Series(name, values, dtype=pl.Boolean)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pl.Series(name, values, dtype=pl.Int64)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pl.Series(name, [None if v is None else float(v) for v in values], dtype=pl.Float64)
    if all(isinstance(v, str) for v in present):
        return pl.Series(name, values, dtype=pl.Utf8)
    if all(isinstance(v, list) for v in present):
        try:
            if all(isinstance(x, (int, float)) and not isinstance(x, bool) for v in present for x in v):
                if all(isinstance(x, int) for v in present for x in v):
                    return pl.Series(name, values, dtype=pl.List(pl.Int64))
                return pl.Series(
                    name, [None if v is None else [float(x) for x in v] for v in values], dtype=pl.List(pl.Float64)
                )
            return pl.Series(name, values, strict=False)
        except (TypeError, ValueError, pl.exceptions.PolarsError):
            pass
    # Mixed kinds: keep the information as JSON text rather than fail the sweep.
    return pl.Series(name, [None if v is None else json.dumps(json_safe(v)) for v in values], dtype=pl.Utf8)


def rows_to_frame(rows: Sequence[Mapping[str, Any]], first: Sequence[str] = ()) -> pl.DataFrame:
    """One DataFrame from rows with differing keys (missing -> null); the
    ``first`` columns lead, the status and error columns end. A row without
    a status (a table written before the column existed) gets the one its
    error says."""
    names: list[str] = list(first)
    for row in rows:
        names.extend(k for k in row if k not in names)
    for tail in (STATUS_COLUMN, ERROR_COLUMN):
        if tail in names:
            names.remove(tail)
        names.append(tail)
    if not rows:
        return pl.DataFrame(
            {n: pl.Series(n, [], dtype=pl.Utf8) if n in (STATUS_COLUMN, ERROR_COLUMN) else [] for n in names}
        )
    rows = [row if row.get(STATUS_COLUMN) is not None else {**row, STATUS_COLUMN: _status_of(row)} for row in rows]
    frame = pl.DataFrame([_polars_column(n, [json_safe(row.get(n)) for row in rows]) for n in names])
    return frame.with_columns(pl.col(STATUS_COLUMN).cast(pl.Utf8), pl.col(ERROR_COLUMN).cast(pl.Utf8))


def _status_of(row: Mapping[str, Any]) -> str:
    """The status of a row that has only an error text (an older table)."""
    error = row.get(ERROR_COLUMN)
    if error is None:
        return "ok"
    return "refused" if str(error).startswith("refused") else "failed"


def _point_signature(scene: Scene, values: Mapping[str, Any], measure: Any = None) -> dict[str, Any]:
    digest = hashlib.sha256(scene.to_json().encode("utf-8")).hexdigest()
    signature = {"values": json_safe(dict(values)), "scene_sha256": digest}
    if measure is not None:
        # A point measured by another function is not finished for this one.
        signature["measure"] = (
            f"{getattr(measure, '__module__', '?')}.{getattr(measure, '__qualname__', repr(measure))}"
        )
    return signature


def _finished(point_dir: Path, signature: Mapping[str, Any]) -> dict[str, Any] | None:
    """The stored summary of a finished point, or None if the point must run
    (no summary.json, or it belongs to another scene / other values)."""
    summary_path = point_dir / "summary.json"
    if not summary_path.is_file():
        return None
    try:
        stored_sig = json.loads((point_dir / "point.json").read_text(encoding="utf-8"))
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if stored_sig != json_safe(dict(signature)) or not isinstance(summary, dict):
        return None
    return summary


def _write_table(rows: dict[int, dict[str, Any]], keys: Sequence[str], out: Path | None) -> pl.DataFrame:
    frame = rows_to_frame([rows[i] for i in sorted(rows)], first=[POINT_COLUMN, *keys])
    if out is not None:
        tmp = out / ".summary.parquet.tmp"
        frame.write_parquet(tmp)
        os.replace(tmp, out / "summary.parquet")
    return frame


def _row(head: Mapping[str, Any], summary: Mapping[str, Any]) -> dict[str, Any]:
    row = dict(head)
    for key, value in summary.items():
        # The swept value wins over a summary field of the same name (t_end);
        # the version that wrote a stored point would make a re-read table
        # differ from the table of the run.
        if key not in row and key != ERROR_COLUMN and key != "granrs_version":
            row[key] = value
    row[STATUS_COLUMN] = "ok"
    row[ERROR_COLUMN] = None
    return row


@dataclass(frozen=True)
class PointOutcome:
    """How one sweep point ended (:func:`run_point`).

    ``status`` is ``"ok"`` (``summary`` holds the point's summary),
    ``"refused"`` (the scene was refused: ``key`` is the dotted key the
    SceneError named, when known) or ``"failed"`` (the run stopped, or
    building or writing its result raised: ``reason`` is the RunError's
    short name, when it was one). ``message`` is the error's text and
    ``exception`` its class name. Plain data, so that it pickles back from
    a dask worker.
    """

    status: Literal["ok", "refused", "failed"]
    summary: dict[str, Any] | None = None
    message: str | None = None
    exception: str | None = None
    key: str | None = None
    reason: str | None = None
    t: float | None = field(default=None, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def error(self) -> str | None:
        """The sweep table's ``error`` text: None when the point ran, else
        ``"refused: <message>"`` or ``"failed: <message>"``."""
        return None if self.status == "ok" else f"{self.status}: {self.message}"

    @classmethod
    def success(cls, summary: dict[str, Any]) -> PointOutcome:
        return cls("ok", summary=summary)

    @classmethod
    def refusal(cls, err: BaseException) -> PointOutcome:
        return cls("refused", message=str(err), exception=type(err).__name__, key=error_key(err))

    @classmethod
    def failure(cls, err: BaseException | str, *, name_type: bool = False) -> PointOutcome:
        """A failed point. ``name_type``: the message starts with the
        exception's class name (an error of Python code, not the core's)."""
        if isinstance(err, str):
            return cls("failed", message=err)
        text = f"{type(err).__name__}: {err}" if name_type else str(err)
        if isinstance(err, RunError):
            t = getattr(err, "t", None)
            return cls(
                "failed",
                message=text,
                exception=type(err).__name__,
                reason=getattr(err, "reason", None),
                t=float(t) if isinstance(t, (int, float)) else None,
            )
        return cls("failed", message=text, exception=type(err).__name__)

    def row(self, head: Mapping[str, Any]) -> dict[str, Any]:
        """The point's row of the sweep table."""
        if self.status == "ok" and self.summary is not None:
            return _row(head, self.summary)
        return {**head, STATUS_COLUMN: self.status, ERROR_COLUMN: self.error}


#: ``measure`` of :func:`sweep`: more summary fields from a point's result.
Measure = Callable[[Result], Mapping[str, Any]]


def run_point(
    scene: Scene | str,
    point_dir: str | os.PathLike[str] | None = None,
    signature: Mapping[str, Any] | None = None,
    measure: Measure | None = None,
    tables: Sequence[str] | None = None,
) -> PointOutcome:
    """Run one sweep point; never raises for a bad point.

    ``scene`` is a Scene or its JSON text. Returns a :class:`PointOutcome`:
    status ``"ok"`` with the point's summary (a JSON-safe dict, see
    :func:`granrs.metrics.summarize`, with the fields ``measure(result)``
    adds), or ``"refused"`` / ``"failed"`` with the error. With ``point_dir``, the point's tables
    (``tables``: all recorded ones when None), ``scene.toml``,
    ``point.json`` (``signature``) and ``summary.json`` are written there
    first, as one atomic result folder (:mod:`granrs.folder`) - by whoever
    runs this function: a local worker thread or a dask worker (which then
    needs the same file system).
    """
    try:
        point_scene = scene if isinstance(scene, Scene) else Scene.from_json(scene)
    except SceneError as err:
        return PointOutcome.refusal(err)
    outcome = _core.simulate_many([_one_thread(point_scene)], False)[0]
    if isinstance(outcome, SceneError):
        return PointOutcome.refusal(outcome)
    if isinstance(outcome, BaseException):
        return PointOutcome.failure(outcome)
    raw_tables, stats = outcome
    try:
        result = Result(raw_tables, stats, point_scene)
        if measure is not None:
            extra = measure(result)
            if not isinstance(extra, Mapping):
                raise TypeError(f"measure returned {type(extra).__name__}, not a mapping of summary fields")
            for key, value in extra.items():
                result.annotate(str(key), value)  # summary.json gets the measured fields too
        summary = json_safe(result.summary)
        if point_dir is not None:
            # The point's folder appears complete or not at all; one of an
            # earlier sweep with other values is replaced.
            with ResultFolder(point_dir, overwrite=True, metadata=result.provenance()) as folder:
                folder.write_json("point.json", dict(signature or {}))
                result.write_into(folder, tables=tables)
    except Exception as err:  # noqa: BLE001 - a point that fails is a row, never the end of the sweep
        return PointOutcome.failure(err, name_type=True)
    return PointOutcome.success(summary)


def _one_thread(scene: Scene) -> str:
    """The scene's JSON for the core, on one thread unless the scene sets
    ``solver.threads``: a sweep's points already fill the cores. The scene a
    point records stays the one the user wrote."""
    data = json.loads(scene.to_json())
    data.setdefault("solver", {}).setdefault("threads", 1)
    return json.dumps(data)


def default_workers() -> int:
    """Worker threads of a local sweep: one per core, plus one. The core's
    pool (rayon, one thread per core) computes at most one point per core;
    the extra thread keeps a point queued there while a finished point's
    summary and tables are built and written in Python, so that no core
    waits for that (measured: no loss, and 1-3% faster with tables
    written, on 2 cores - benchmarks/sweep_efficiency.py)."""
    return _cpu_count() + 1


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes:02d}:{secs:02d}"


class _Progress:
    """A one-line progress bar with an ETA on stderr.

    The ETA is the mean wall time per point finished in this call (skipped
    points excluded) times the points still to run. On a terminal the line
    is redrawn in place; otherwise a line is printed at every tenth of the
    work, so logs stay short.
    """

    def __init__(self, enabled: bool, total: int, skipped: int, refused: int = 0, stream: Any = None) -> None:
        self.enabled = enabled and total > 0
        self.total = total
        self.skipped = skipped
        self.refused = refused
        self.done = skipped + refused
        self.failed = refused
        self.start = time.monotonic()
        self.stream = stream if stream is not None else sys.stderr
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False
        self._last_step = -1
        self._drawn = False

    def update(self, failed: bool = False) -> None:
        self.done += 1
        self.failed += int(failed)
        self.draw()

    def line(self) -> str:
        ran = self.done - self.skipped - self.refused
        todo = self.total - self.done
        elapsed = time.monotonic() - self.start
        eta = elapsed * todo / ran if ran > 0 else math.nan
        frac = self.done / self.total
        bar = "#" * int(round(30 * frac))
        extra = []
        if self.skipped:
            extra.append(f"{self.skipped} done before")
        if self.failed:
            extra.append(f"{self.failed} failed")
        note = f" ({', '.join(extra)})" if extra else ""
        return (
            f"granrs sweep [{bar:<30}] {self.done}/{self.total} points{note}  "
            f"elapsed {_clock(elapsed)}  ETA {_clock(eta if todo else 0.0)}"
        )

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line() + " ")
            self._drawn = True
        else:
            step = (10 * self.done) // self.total
            if not force and step == self._last_step:
                return
            self._last_step = step
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()


def sweep(
    scene: SceneLike,
    params: Mapping[str, Iterable[Any]],
    out: str | os.PathLike[str] | None = None,
    progress: bool = False,
    chunk_size: int | None = None,
    *,
    workers: int | None = None,
    client: Any = None,
    measure: Measure | None = None,
    tables: Sequence[str] | None = None,
    strict: bool = False,
) -> pl.DataFrame:
    """Run every point of the grid over ``params`` (``{dotted key: values}``).

    Returns one row per point: ``point`` (the index), one column per swept
    key (named by the key), the summary fields (see
    :func:`granrs.metrics.summarize`), ``status`` (``"ok"``,
    ``"refused"`` or ``"failed"``) and ``error`` - null when the point
    ran, else ``"refused: <message>"`` or ``"failed: <message>"`` (a bad
    point never raises).

    Locally, ``workers`` worker threads (default :func:`default_workers`:
    one per core plus one; ``chunk_size`` is the old name of this argument)
    each run one point at a time in the Rust core, GIL released, on the
    core's pool of one thread per core. With ``client`` (a
    ``dask.distributed.Client``), every point is a dask task instead
    (:func:`run_point` on a worker), and ``workers`` is ignored.

    With ``out``, each point is written as soon as it finishes (by the
    thread or dask worker that ran it): its tables as
    ``out/points/<index>/<table>.parquet`` (read them all back with
    :func:`sweep_tables`), ``scene.toml``, ``point.json`` and
    ``summary.json``; ``out/summary.parquet`` is rewritten as points finish
    (at most once a second, and at the end). A later call with the same scene and values reads finished
    points back (those with ``summary.json`` written for the same scene)
    instead of running them; failed points leave no summary.json, so they
    run again.

    ``measure(result) -> {name: value}`` adds fields of your own to each
    point's row (and summary.json), computed where the point ran, e.g. a
    number reduced from the granules table; it must be picklable for dask.
    ``tables`` names the tables written per point (default: all recorded;
    ``[]``: none, only summary.json, scene.toml and point.json).

    Every point's scene is validated before any point runs. A swept key
    refused at every point (misspelt, or not a key of this scene) raises
    SceneError naming it, once; with ``strict=True`` so does a value
    refused at every point that has it (see :func:`check_sweep`). Other
    refused points are rows with their error.

    ``progress=True`` draws a progress bar with an ETA on stderr. Ctrl-C
    stops starting new points, waits for those running (the core cannot
    stop a point run from a worker thread), writes the table and re-raises.
    """
    base = as_scene(scene)
    points = sweep_points(params)
    keys = list(params)
    prepared = _prepare(base, points)
    check_sweep(base, params, values=strict, _prepared=(points, prepared))
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        _open_sweep_folder(out_dir, base, keys, points)

    rows: dict[int, dict[str, Any]] = {}
    pending: list[tuple[int, Scene, dict[str, Any]]] = []
    for index, (values, point_scene) in enumerate(zip(points, prepared)):
        head: dict[str, Any] = {POINT_COLUMN: index, **values}
        if isinstance(point_scene, SceneError):
            # Same wording as the core's refusals from simulate_many.
            rows[index] = PointOutcome.refusal(point_scene).row(head)
            continue
        signature = _point_signature(point_scene, values, measure)
        if out_dir is not None:
            stored = _finished(out_dir / "points" / str(index), signature)
            if stored is not None:
                rows[index] = _row(head, stored)
                continue
        pending.append((index, point_scene, signature))

    refused = sum(1 for row in rows.values() if row.get(STATUS_COLUMN) == "refused")
    bar = _Progress(bool(progress), len(points), len(rows) - refused, refused)

    last_table = [0.0]

    def finished(index: int, outcome: PointOutcome) -> None:
        rows[index] = outcome.row({POINT_COLUMN: index, **points[index]})
        # the point itself is on disk already; the table follows at most
        # every TABLE_INTERVAL seconds (rebuilding it is O(points))
        if out_dir is not None and time.monotonic() - last_table[0] >= TABLE_INTERVAL:
            _write_table(rows, keys, out_dir)
            last_table[0] = time.monotonic()
        bar.update(failed=not outcome.ok)

    def point_dir(index: int) -> str | None:
        return None if out_dir is None else str(out_dir / "points" / str(index))

    bar.draw(force=True)
    try:
        if not pending:
            pass
        elif client is not None:
            _run_dask(client, pending, point_dir, finished, measure, tables)
        else:
            n = workers if workers is not None else chunk_size
            n = n if n is not None and n > 0 else default_workers()
            _run_threads(min(n, len(pending)), pending, point_dir, finished, measure, tables)
    except KeyboardInterrupt:
        bar.close()
        _write_table(rows, keys, out_dir)
        raise
    bar.close()
    return _write_table(rows, keys, out_dir)


def _prepare(base: Scene, points: Sequence[Mapping[str, Any]]) -> list[Scene | SceneError]:
    """Each point's scene, or its refusal."""
    out: list[Scene | SceneError] = []
    for values in points:
        try:
            out.append(base.with_values(values))
        except SceneError as err:
            out.append(err)
    return out


def _names(err: SceneError, key: str) -> bool:
    named = error_key(err)
    return named is not None and (named == key or named.startswith(key + "."))


def check_sweep(
    base: SceneLike,
    params: Mapping[str, Iterable[Any]],
    values: bool = True,
    *,
    _prepared: tuple[list[dict[str, Any]], list[Scene | SceneError]] | None = None,
) -> None:
    """Refuse a sweep that cannot be what was meant, before any point runs.

    Raises SceneError (its ``key`` the first swept key at fault) when a
    swept key is refused at every point, each refusal naming that key (a
    misspelt key, an index past the end of a list); and with ``values``,
    when a value of a swept key is refused at every point that has it
    (``chains.0.mass_ratio = -2``, a string for a number). Each problem is
    named once, however many points it spoils. Points refused only in some
    combinations are left to the sweep, as rows with their error.
    """
    if _prepared is None:
        points = sweep_points(params)
        prepared = _prepare(as_scene(base), points)
    else:
        points, prepared = _prepared
    if not points:
        return
    problems: list[tuple[str, str]] = []
    errors = [p for p in prepared if isinstance(p, SceneError)]
    for key in points[0] if points else {}:
        if len(errors) == len(prepared) and all(_names(e, key) for e in errors):
            messages = list(dict.fromkeys(str(e) for e in errors))
            problems.append((key, messages[0] if len(messages) == 1 else "; ".join(messages[:3])))
            continue
        if not values:
            continue
        by_value: dict[str, list[Scene | SceneError]] = {}
        shown: dict[str, Any] = {}
        for point, outcome in zip(points, prepared):
            ident = json.dumps(json_safe(point[key]), sort_keys=True)
            by_value.setdefault(ident, []).append(outcome)
            shown.setdefault(ident, point[key])
        for ident, outcomes in by_value.items():
            if all(isinstance(o, SceneError) for o in outcomes):
                first = outcomes[0]
                problems.append((key, f"value {shown[ident]!r} is refused at every point: {first}"))
    if problems:
        lines = [f"--set {key}: {message}" if not message.startswith(key) else message for key, message in problems]
        err = SceneError("sweep refused before any point ran:\n  " + "\n  ".join(lines))
        err.key = problems[0][0]  # type: ignore[attr-defined]
        raise err


def _open_sweep_folder(root: Path, base: Scene, keys: Sequence[str], points: Sequence[Mapping[str, Any]]) -> None:
    """Create (or reopen) a sweep folder: checked writable, leftovers of
    killed points removed, the base scene and the grid recorded."""
    if (root / "summary.json").is_file() and not (root / SWEEP_FILE).is_file():
        raise FileExistsError(f"{root} holds the result of a run, not a sweep; choose another folder")
    (root / "points").mkdir(parents=True, exist_ok=True)
    clean_leftovers(root / "points")
    grid: dict[str, list[Any]] = {}
    for key in keys:
        seen: dict[str, Any] = {}
        for point in points:
            seen.setdefault(json.dumps(json_safe(point[key]), sort_keys=True), json_safe(point[key]))
        grid[key] = list(seen.values())
    write_json(
        root / SWEEP_FILE,
        {"keys": list(keys), "values": grid, "points": len(points), "granrs_version": granrs_version()},
    )
    tmp = root / ".scene.toml.tmp"
    tmp.write_text(base.to_toml(), encoding="utf-8")
    os.replace(tmp, root / "scene.toml")


def _outcome_of(future: Any) -> PointOutcome:
    try:
        outcome = future.result()
    except Exception as err:  # noqa: BLE001 - e.g. a dask worker that died
        return PointOutcome.failure(err, name_type=True)
    if not isinstance(outcome, PointOutcome):
        return PointOutcome.failure(f"a worker returned {type(outcome).__name__}, not a point outcome")
    return outcome


def _run_threads(
    workers: int,
    pending: Sequence[tuple[int, Scene, dict[str, Any]]],
    point_dir: Any,
    finished: Any,
    measure: Measure | None,
    tables: Sequence[str] | None,
) -> None:
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="granrs-sweep")
    futures = {pool.submit(run_point, s, point_dir(i), sig, measure, tables): i for i, s, sig in pending}
    waiting = set(futures)
    try:
        while waiting:
            done, waiting = wait(waiting, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=futures.__getitem__):
                finished(futures[future], _outcome_of(future))
    except KeyboardInterrupt:
        for future in waiting:
            future.cancel()
        running = [f for f in waiting if not f.cancelled()]
        if running:
            print(
                f"\ngranrs sweep: interrupted; waiting for the {len(running)} running point(s) to finish",
                file=sys.stderr,
                flush=True,
            )
        pool.shutdown(wait=True)
        for future in running:
            finished(futures[future], _outcome_of(future))
        raise
    pool.shutdown(wait=True)


def _run_dask(
    client: Any,
    pending: Sequence[tuple[int, Scene, dict[str, Any]]],
    point_dir: Any,
    finished: Any,
    measure: Measure | None,
    tables: Sequence[str] | None,
) -> None:
    try:
        from distributed import as_completed
    except ImportError as err:  # pragma: no cover - a client without distributed is unlikely
        raise ImportError("sweep(client=...) needs dask.distributed (pip install 'dask[distributed]')") from err
    futures = {
        client.submit(run_point, s.to_json(), point_dir(i), sig, measure, tables, pure=False): i
        for i, s, sig in pending
    }
    try:
        for future in as_completed(list(futures)):
            finished(futures[future], _outcome_of(future))
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise


def sweep_tables(
    out: str | os.PathLike[str],
    table: str = "energy",
    lazy: bool = False,
) -> pl.DataFrame | pl.LazyFrame:
    """One table (``energy``, ``interface``, ``granules``, ``field``) of every
    finished point of the sweep written to ``out``, concatenated: the
    point's rows with ``point`` and the swept parameters as leading columns
    (from ``out/summary.parquet``; a swept key named like a column of the
    table, e.g. ``boundary``, is called ``swept.<key>``). Points that failed
    or did not record the table are left out. ``lazy=True`` returns a LazyFrame (nothing is read
    until it is collected)."""
    root = Path(out)
    summary = pl.read_parquet(root / "summary.parquet")
    keys = [k for k in _swept_keys(root) if k in summary.columns]
    frames: list[pl.LazyFrame] = []
    for row in summary.filter(pl.col(ERROR_COLUMN).is_null()).iter_rows(named=True):
        path = root / "points" / str(row[POINT_COLUMN]) / f"{table}.parquet"
        if not path.is_file():
            continue
        scan = pl.scan_parquet(path)
        columns = scan.collect_schema().names()
        leading = [pl.lit(row[POINT_COLUMN], dtype=pl.Int64).alias(POINT_COLUMN)]
        # a swept key named like a column of the table (e.g. "boundary") is "swept.<key>"
        leading += [pl.lit(row[k], dtype=summary.schema[k]).alias(f"swept.{k}" if k in columns else k) for k in keys]
        frames.append(scan.select([*leading, pl.all()]))
    if not frames:
        raise FileNotFoundError(f"no finished point of {root} recorded the {table!r} table")
    combined = pl.concat(frames, how="vertical_relaxed")
    return combined if lazy else combined.collect()


def _swept_keys(root: Path) -> list[str]:
    """The swept keys recorded in ``root/sweep.json`` (empty if absent)."""
    try:
        keys = json.loads((root / SWEEP_FILE).read_text(encoding="utf-8")).get("keys", [])
    except (OSError, ValueError, AttributeError):
        return []
    return [k for k in keys if isinstance(k, str)]


class SweepResult:
    """A sweep folder read back as one object (:func:`granrs.load`).

    ``table`` has one row per point, as :func:`sweep` returned it; the
    finished points read back as :class:`~granrs.Result` by index
    (``res[3]``, ``res.results()``), and :meth:`tables` concatenates one
    table of every finished point.
    """

    def __init__(
        self, path: Path, table: pl.DataFrame, keys: list[str], scene: Scene | None, info: dict[str, Any]
    ) -> None:
        self.path = path
        self.table = table
        self.keys = keys
        self.scene = scene
        self.info = info

    @classmethod
    def read(cls, directory: str | os.PathLike[str]) -> SweepResult:
        root = Path(directory)
        try:
            info = json.loads((root / SWEEP_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise FileNotFoundError(f"{root}: no readable {SWEEP_FILE}, so not a sweep folder") from err
        keys = [k for k in info.get("keys", []) if isinstance(k, str)]
        scene = None
        if (root / "scene.toml").is_file():
            try:
                scene = Scene.from_toml(root / "scene.toml")
            except SceneError:
                scene = None
        return cls(root, cls._table(root, keys), keys, scene, info)

    @staticmethod
    def _table(root: Path, keys: list[str]) -> pl.DataFrame:
        """summary.parquet, with the rows of points finished after it was
        last written (a killed sweep) taken from their folders."""
        table = pl.read_parquet(root / "summary.parquet") if (root / "summary.parquet").is_file() else None
        known = set() if table is None else set(table.filter(pl.col(ERROR_COLUMN).is_null())[POINT_COLUMN].to_list())
        extra: dict[int, dict[str, Any]] = {}
        for point in (root / "points").iterdir() if (root / "points").is_dir() else []:
            if not point.name.isdigit() or int(point.name) in known:
                continue
            try:
                summary = json.loads((point / "summary.json").read_text(encoding="utf-8"))
                signature = json.loads((point / "point.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            head = {POINT_COLUMN: int(point.name), **dict(signature.get("values", {}))}
            extra[int(point.name)] = _row(head, summary)
        if not extra:
            return table if table is not None else rows_to_frame([], first=[POINT_COLUMN, *keys])
        rows = {} if table is None else {r[POINT_COLUMN]: r for r in table.iter_rows(named=True)}
        rows.update(extra)
        return rows_to_frame([rows[i] for i in sorted(rows)], first=[POINT_COLUMN, *keys])

    @property
    def finished(self) -> list[int]:
        """Indices of the points with a complete result folder."""
        points = self.path / "points"
        if not points.is_dir():
            return []
        return sorted(int(p.name) for p in points.iterdir() if p.name.isdigit() and (p / "summary.json").is_file())

    def point(self, index: int) -> Result:
        """The result of point ``index`` (KeyError if it did not finish)."""
        folder = self.path / "points" / str(int(index))
        if not (folder / "summary.json").is_file():
            raise KeyError(f"point {index} of {self.path} has no result")
        return Result.read(folder)

    __getitem__ = point

    def results(self) -> dict[int, Result]:
        """Every finished point's result by index (tables read lazily)."""
        return {i: self.point(i) for i in self.finished}

    def tables(self, table: str = "energy", lazy: bool = False) -> pl.DataFrame | pl.LazyFrame:
        """One table of every finished point, concatenated (see
        :func:`sweep_tables`)."""
        return sweep_tables(self.path, table, lazy=lazy)

    def __len__(self) -> int:
        return self.table.height

    def __repr__(self) -> str:
        failed = (
            self.table.filter(pl.col(ERROR_COLUMN).is_not_null()).height if ERROR_COLUMN in self.table.columns else 0
        )
        return f"SweepResult({str(self.path)!r}, keys={self.keys}, points={len(self)}, failed={failed})"
