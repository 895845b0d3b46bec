"""The ``granrs`` command line.

Exit codes (the same for every subcommand):

====  ================================================================
0     success
1     a run failed (non-finite value, energy bound exceeded, ...); a
      sweep in which every point failed
2     refused scene: invalid scene or key, unreadable scene file, unknown
      built-in, malformed or misspelt ``--set`` (a sweep refuses every such
      problem before any point runs)
3     partial sweep: some points ran, some failed or were refused
64    usage error: bad arguments, or an ``--out`` that cannot be used
      (not empty without ``--overwrite``, not a folder, not writable);
      checked before anything runs
130   interrupted (Ctrl-C / SIGINT)
====  ================================================================
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn


EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_REFUSED = 2
EXIT_PARTIAL = 3
EXIT_USAGE = 64
EXIT_INTERRUPTED = 130

EXIT_CODES_HELP = (
    "exit codes: 0 success, 1 failed run, 2 refused scene or --set, 3 partial sweep (some points failed), "
    "64 usage error (arguments, unusable --out), 130 interrupted"
)

#: A range of ``--set`` has at most this many values: a typo in COUNT
#: must not become a grid that fills the memory.
MAX_RANGE_COUNT = 1_000_000


class _Refused(Exception):
    """A problem with the scene or a --set (exit code 2)."""


class _Usage(Exception):
    """A problem with the command line or the output folder (exit code 64)."""


class _Parser(argparse.ArgumentParser):
    """argparse with the usage-error exit code of sysexits (64), so that a
    typo on the command line is told apart from a refused scene (2)."""

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _error(message: str) -> None:
    print(f"granrs: error: {message}", file=sys.stderr)


def _load_scene(spec: str | None) -> Any:
    """The scene named on the command line: a TOML/JSON file, or a built-in
    name when no such file exists; the reference scene when omitted."""
    from .scene import Scene, builtin_scenes

    if spec is None:
        return Scene.reference()
    path = Path(spec)
    if not path.exists() and spec in builtin_scenes():
        return Scene.builtin(spec)
    try:
        if path.suffix.lower() == ".json":
            return Scene.from_json(path)
        return Scene.from_toml(path)
    except OSError as err:
        raise _Refused(f"cannot read scene file {spec}: {err.strerror or err}") from err


def _split_values(text: str) -> list[str]:
    """Split ``a,b,'c,d',[1,2]`` at the commas outside quotes and brackets."""
    parts: list[str] = []
    current: list[str] = []
    quote, depth = "", 0
    for char in text:
        if quote:
            current.append(char)
            if char == quote:
                quote = ""
        elif char in "'\"":
            quote = char
            current.append(char)
        elif char == "[":
            depth += 1
            current.append(char)
        elif char == "]":
            if depth == 0:
                raise ValueError(f"unmatched ']' in {text!r}")
            depth -= 1
            current.append(char)
        elif char == "," and depth == 0:
            parts.append("".join(current))
            current = []
        else:
            current.append(char)
    if quote:
        raise ValueError(f"unclosed quote {quote} in {text!r}")
    if depth:
        raise ValueError(f"unclosed '[' in {text!r}")
    parts.append("".join(current))
    return parts


def _parse_value(text: str) -> Any:
    """One ``--set`` value: a bool, an int, a float, a quoted string, a
    bare word (a string such as ``membrane``), or a bracketed list of
    these (``[64,64]``, ``[[0,1],[0.5,0]]``) for the keys that take one."""
    text = text.strip()
    if text.startswith("["):
        if not text.endswith("]"):
            raise ValueError(f"{text!r}: a list is [a,b,...]")
        inner = text[1:-1].strip()
        return [_parse_value(part) for part in _split_values(inner)] if inner else []
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if ":" in text:
        raise ValueError(
            f"{text!r} is neither a value nor a range: a range is START:STOP:COUNT "
            "(COUNT values from START to STOP, both included); quote a string that holds ':'"
        )
    return text


def parse_set(spec: str) -> tuple[str, list[Any]]:
    """The key and values of one ``--set``:

    * ``KEY=START:STOP:COUNT`` - COUNT floats from START to STOP, both ends
      included (``numpy.linspace``); a key that holds an integer takes the
      integral ones as ints;
    * ``KEY=a,b,c`` - a list, each value an int, float, bool, quoted string,
      bare word or bracketed list (``boundary.modes=[64,64],[128,128]``);
    * ``KEY=v`` - one value.

    Anything else with a ``:`` (``k=0.3:1``) is refused, never read as a
    string; so is a COUNT above a million.
    """
    import numpy as np

    key, sep, rhs = spec.partition("=")
    key, rhs = key.strip(), rhs.strip()
    if not sep or not key or not rhs:
        raise _Refused(f"--set {spec!r}: expected KEY=VALUE, KEY=a,b,c or KEY=START:STOP:COUNT")
    if rhs[0] not in "'\"" and rhs.count(":") == 2 and "," not in rhs:
        start, stop, count = (part.strip() for part in rhs.split(":"))
        try:
            lo, hi, n = float(start), float(stop), int(count)
        except ValueError as err:
            raise _Refused(f"--set {key}: {rhs!r} is not START:STOP:COUNT with numbers and an integer count") from err
        if n < 1:
            raise _Refused(f"--set {key}: COUNT must be at least 1, got {n}")
        if n > MAX_RANGE_COUNT:
            raise _Refused(f"--set {key}: COUNT {n} is more than {MAX_RANGE_COUNT} values")
        return key, [float(x) for x in np.linspace(lo, hi, n)]
    try:
        values = [_parse_value(part) for part in _split_values(rhs) if part.strip()]
    except ValueError as err:
        raise _Refused(f"--set {key}: {err}") from err
    if not values:
        raise _Refused(f"--set {key}: no values")
    return key, values


def parse_assignment(spec: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``run --set``: one value, parsed as by
    :func:`parse_set`."""
    key, values = parse_set(spec)
    rhs = spec.partition("=")[2].strip()
    one_list = rhs.startswith("[") and len(values) == 1
    if len(values) != 1 or (rhs[:1] not in "'\"[" and ("," in rhs or rhs.count(":") == 2)) and not one_list:
        raise _Refused(f"--set {key}: run takes one value (KEY=VALUE); lists and ranges are for granrs sweep")
    return key, values[0]


def _fmt(value: Any, spec: str = ".6g") -> str:
    if isinstance(value, bool) or value is None:
        return "n/a" if value is None else str(value)
    if isinstance(value, float):
        return format(value, spec)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v, spec) for v in value) + "]"
    return str(value)


def _print_summary(summary: dict[str, Any], out: Path, written: Sequence[str]) -> None:
    modes = summary.get("modes")
    considered = summary.get("modes_considered")
    merged = summary.get("modes_merged") or 0
    mode_text = _fmt(modes) + (f" kept of {_fmt(considered)}" if considered not in (None, modes) else "")
    if merged:
        mode_text += f" ({_fmt(merged)} degenerate modes folded in)"
    if summary.get("boundary_kind") == "response":
        boundary = "contact responses (no modes)"
    else:
        boundary = f"modes {mode_text}"
    method = f"method {_fmt(summary.get('method'))}, dt {_fmt(summary.get('dt'), '.6g')}"
    if summary.get("extrapolation"):
        method += f" and {_fmt(summary.get('dt_fine'), '.6g')}, extrapolated"
    errors = [
        f"{name} +- {summary[f'{name}_fraction_error']:.1e}"
        for name in ("transmitted", "reflected", "interface")
        if isinstance(summary.get(f"{name}_fraction_error"), float)
    ]
    # a modal run's estimate is its step's; its modes' truncation is not in it
    of_step = " of the step (not of the mode truncation)" if summary.get("boundary_kind") == "modal" else ""
    lines = [
        f"transmitted {_fmt(summary.get('transmitted_fraction'), '.4g')}   "
        f"reflected {_fmt(summary.get('reflected_fraction'), '.4g')}   "
        f"interface {_fmt(summary.get('interface_fraction'), '.4g')}   "
        f"(fractions of E_in = {_fmt(summary.get('e_in'))})",
        f"energy error {_fmt(summary.get('energy_error'), '.3g')} (max), "
        f"{_fmt(summary.get('energy_error_end'), '.3g')} (end); flux error {_fmt(summary.get('flux_error'), '.3g')}",
        *([f"estimated errors{of_step}: {', '.join(errors)}"] if errors else []),
        f"boundary {boundary}; steps {_fmt(summary.get('steps'))} " f"({method})",
        f"wall time {_fmt(summary.get('wall_seconds'), '.3g')} s",
        f"wrote {out}/: " + ", ".join(written),
    ]
    print("\n".join(lines))
    for warning in summary.get("warnings") or []:
        print(f"granrs: warning: {warning}", file=sys.stderr)


def _scene_with_sets(scene: Any, specs: Sequence[str] | None) -> Any:
    if not specs:
        return scene
    values: dict[str, Any] = {}
    for spec in specs:
        key, value = parse_assignment(spec)
        if key in values:
            raise _Refused(f"--set {key} given twice")
        values[key] = value
    return scene.with_values(values)


def _check_out_name(out: str) -> None:
    """A result folder's path goes into its files' metadata as UTF-8: a
    name that is not valid UTF-8 (undecodable bytes, kept by Python as
    surrogates) is a usage error before anything runs."""
    try:
        out.encode("utf-8")
    except UnicodeEncodeError as err:
        shown = out.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
        raise _Usage(f"--out {shown}: the name is not valid UTF-8") from err


def _open_out(out: str, overwrite: bool) -> Any:
    """The run's result folder, opened (partial folder created) before
    anything runs: a destination that cannot be written is a usage error
    now, not after the run."""
    from .folder import ResultFolder

    _check_out_name(out)
    try:
        folder = ResultFolder(out, overwrite=overwrite)
    except ValueError as err:
        raise _Usage(f"--out {out}: {err}") from err
    try:
        return folder.open()
    except OSError as err:
        reason = err.strerror or str(err)
        if isinstance(err, FileExistsError) and "not empty" in reason:
            reason = "exists and is not empty; add --overwrite to replace it"
        elif isinstance(err, FileExistsError) and "granrs" in reason:
            pass
        elif isinstance(err, NotADirectoryError) and Path(err.filename or "") == folder.target:
            reason = "exists and is not a folder"
        else:
            reason = f"cannot write there: {reason}"
        raise _Usage(f"--out {out}: {reason}") from err


def _resume_folder(target: str) -> Any:
    from .folder import ResultFolder, partial_folders

    candidates = [p for p in partial_folders(target) if not p.alive]
    if not candidates:
        raise _Usage(f"--resume {target}: no interrupted run of {target} to resume")
    # A checkpoint saves more work than a later start.
    chosen = next((p for p in candidates if p.has_checkpoint), candidates[0])
    try:
        return ResultFolder.open_partial(chosen.path)
    except (OSError, ValueError, RuntimeError) as err:
        raise _Usage(f"--resume {target}: {err}") from err


def _cmd_run(args: argparse.Namespace) -> int:
    from ._core import SceneError
    from .plots import write_figures
    from .scene import Scene
    from .solve import stream_into

    checkpoint = None
    if args.resume is not None:
        if args.scene is not None or args.set or args.out is not None or args.overwrite:
            raise _Usage("--resume DIR takes the scene, --set values and --out of the run it continues")
        folder = _resume_folder(args.resume)
        try:
            scene = Scene.from_toml(folder.file("scene.toml"))
        except (OSError, SceneError) as err:
            folder.abort()
            raise _Refused(f"--resume {args.resume}: the interrupted run left no readable scene.toml: {err}") from err
        checkpoint = folder.checkpoint()
        if checkpoint is None:
            # killed before its first checkpoint: the run starts again
            folder.discard_tables()
        if not args.quiet:
            where = "from its last checkpoint" if checkpoint is not None else "from t = 0 (no checkpoint)"
            print(f"granrs: resuming {folder.target} {where}", file=sys.stderr)
    else:
        scene = _scene_with_sets(_load_scene(args.scene), args.set)
        folder = _open_out(args.out if args.out is not None else "out", args.overwrite)
        # Saved first, so that --resume can run a killed run's scene again.
        folder.write_text("scene.toml", scene.to_toml())
    with folder:
        result = stream_into(
            folder, scene, None if checkpoint is None else checkpoint.blob, None if not args.quiet else False
        )
        check = None
        if args.check_accuracy:
            from .accuracy import check_accuracy

            check = check_accuracy(scene, result)
            result.annotate("accuracy_check", check)
        # scene.toml is in the folder already (written above, or by the run resumed)
        result.describe_into(folder, scene_toml=False)
        figures = [] if args.no_plots else write_figures(result, folder.work)
        written = [f"{name}.parquet" for name in folder.writers] + ["scene.toml", "summary.json"]
        written += [p.name for p in figures]
    out = Path(args.resume if args.resume is not None else args.out if args.out is not None else "out")
    if not args.quiet:
        _print_summary(result.summary, out, written)
        if check is not None:
            for what in ("step", "boundary"):
                part = check.get(what)
                if part is None:
                    continue
                if "kernel_error" in part:
                    print(
                        f"accuracy check ({what}): the exact response kernel's own error estimate {_fmt(part['kernel_error'], '.2e')}"
                    )
                    continue
                refined = ", ".join(f"{k} = {_fmt(v)}" for k, v in part["refined"].items())
                print(f"accuracy check ({what}: re-run with {refined}): change of each figure")
                for key, diff in part["difference"].items():
                    print(
                        f"  {key:24s} {_fmt(result.summary.get(key))} -> "
                        f"{_fmt(part['refined_values'].get(key))}   |change| {_fmt(diff, '.2e')}"
                    )
    return EXIT_OK


def _check_sweep_out(out: str) -> None:
    """A sweep folder is reopened, not replaced (finished points are kept):
    it only has to be a folder that can be written - checked without
    creating anything, so that a sweep refused later leaves no folder."""
    import tempfile

    _check_out_name(out)
    root = Path(os.path.abspath(out))
    if not root.name:
        raise _Usage(f"--out {out}: not usable as a result folder")
    if root.exists() and not root.is_dir():
        raise _Usage(f"--out {out}: exists and is not a folder")
    if (root / "summary.json").is_file() and not (root / "sweep.json").is_file():
        raise _Usage(f"--out {out}: holds the result of a run, not of a sweep; choose another folder")
    probe = root
    while not probe.exists():
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "is not a folder", str(probe))
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".granrs-probe-"):
            pass
    except OSError as err:
        raise _Usage(f"--out {out}: cannot write there: {err.strerror or err}") from err


def _table_text(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(lines)


#: Rows of the sweep table `granrs sweep` prints (all are in summary.parquet).
SWEEP_ROWS_SHOWN = 40


def _sweep_tables(spec: str | None) -> list[str] | bool | None:
    """``--tables``: none (default), ``all``, or names separated by commas."""
    if spec is None:
        return None
    if spec.strip() == "all":
        return True
    return [name.strip() for name in spec.split(",") if name.strip()]


def _dropped_notes(table: Any) -> list[str]:
    """One line per boundary kind of a sweep over ``boundary.kind`` that
    dropped keys it does not take."""
    if "dropped" not in table.columns or "boundary.kind" not in table.columns:
        return []
    notes = []
    for kind, dropped in table.select("boundary.kind", "dropped").unique(maintain_order=True).iter_rows():
        if dropped:
            notes.append(f"note: boundary.kind={kind} does not take {dropped}: dropped there")
    return notes


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .progress import default_progress
    from .sweep import sweep

    scene = _load_scene(args.scene)
    if not args.set:
        raise _Refused("sweep needs at least one --set KEY=START:STOP:COUNT or KEY=a,b,c")
    params: dict[str, list[Any]] = {}
    for spec in args.set:
        key, values = parse_set(spec)
        if key in params:
            raise _Refused(f"--set {key} given twice")
        params[key] = values
    _check_sweep_out(args.out)
    client = None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError as err:
            raise _Usage("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from err
        client = Client(args.scheduler)
    try:
        table = sweep(
            scene,
            params,
            out=args.out,
            progress=not args.quiet and default_progress(),
            workers=args.workers,
            client=client,
            strict=True,
            tables=_sweep_tables(args.tables),
            points_per_chunk=args.points_per_chunk,
        )
    finally:
        if client is not None:
            client.close()
    # (point, status, error) of every point that did not run
    failed = [
        (p, status, e)
        for p, status, e in zip(table["point"].to_list(), table["status"].to_list(), table["error"].to_list())
        if status != "ok"
    ]
    if not args.quiet:
        wanted = ["point", *params, "transmitted_fraction", "reflected_fraction", "energy_error", "error"]
        shown = [c for c in wanted if c in table.columns]
        rows = []
        for record in table.select(shown).head(SWEEP_ROWS_SHOWN).iter_rows():
            cells = [_fmt(v) for v in record]
            if record[-1] is not None:
                # Full messages go to stderr below; the table only flags the row.
                cells[-1] = str(record[-1])[:40]
            else:
                cells[-1] = ""
            rows.append(cells)
        print(_table_text(rows, shown))
        if table.height > SWEEP_ROWS_SHOWN:
            print(f"... {table.height - SWEEP_ROWS_SHOWN} more rows")
        for note in _dropped_notes(table):
            print(note)
        print(f"wrote {Path(args.out) / 'summary.parquet'} ({table.height} points, {len(failed)} failed)")
    for point, status, error in failed:
        # the error column reads "<status>: <message>"
        message = str(error).removeprefix(f"{status}: ")
        verb = "was refused" if status == "refused" else "failed"
        print(f"granrs: point {point} {verb}: {message}", file=sys.stderr)
    if not failed:
        return EXIT_OK
    if len(failed) < table.height:
        return EXIT_PARTIAL
    refused = all(status == "refused" for _, status, _ in failed)
    return EXIT_REFUSED if refused else EXIT_RUN_FAILED


def _cmd_scenes(args: argparse.Namespace) -> int:
    from .scene import builtin_descriptions

    descriptions = builtin_descriptions()
    width = max(len(name) for name in descriptions)
    for name, text in descriptions.items():
        print(f"{name:<{width}}  {text}".rstrip())
    return EXIT_OK


def _cmd_show(args: argparse.Namespace) -> int:
    from .scene import builtin_scenes

    scenes = builtin_scenes()
    if args.name not in scenes:
        raise _Refused(f"no built-in scene {args.name!r}; built-in scenes: {', '.join(sorted(scenes))}")
    text = scenes[args.name]
    sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return EXIT_OK


def _cmd_info(args: argparse.Namespace) -> int:
    scene = _scene_with_sets(_load_scene(args.scene), args.set)
    info = scene.info()
    tables = info.pop("tables", {})
    for key, value in info.items():
        print(f"{key:<20} {_fmt(value)}")
    for name, plan in tables.items():
        print(f"table {name:<14} {_fmt(plan['rows'])} rows, {_fmt(plan['bytes'])} bytes in memory")
    return EXIT_OK


#: What ``granrs plot --field`` draws, and the file it writes by default.
FIELD_FIGURES = {"snapshots": "field_snapshots.png", "movie": "field.gif"}

#: Frames of ``granrs plot --field movie`` unless --frames says otherwise.
MOVIE_FRAMES = 60


def _parse_times(text: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",") if part.strip()]
    except ValueError as err:
        raise _Usage(f"--times {text}: expected numbers separated by commas, e.g. 20,40,80") from err


def _cmd_plot(args: argparse.Namespace) -> int:
    from . import plots
    from .result import Result

    try:
        result = Result.read(args.result)
    except (OSError, ValueError) as err:
        raise _Usage(f"{args.result}: {err}") from err
    if args.field is None:
        if any(v is not None for v in (args.times, args.window, args.limit)) or args.frames != MOVIE_FRAMES:
            raise _Usage("--times, --window, --limit and --frames go with --field")
        out = Path(args.out) if args.out is not None else Path(args.result)
        written = plots.write_figures(result, out)
        if not written:
            raise _Usage(f"{args.result}: no energy or granules table to plot")
    else:
        if result.field is None:
            raise _Usage(
                f"{args.result}: the run recorded no field; run it again with --set output.field=true "
                "(and output.field_every, output.field_grid to choose the snapshots)"
            )
        out = Path(args.out) if args.out is not None else Path(args.result) / FIELD_FIGURES[args.field]
        try:
            if args.field == "snapshots":
                times = None if args.times is None else _parse_times(args.times)
                written = [plots.field_snapshots(result, out, times, window=args.window, limit=args.limit)]
            else:
                if args.times is not None:
                    raise _Usage("--times goes with --field snapshots; a movie spreads --frames over the run")
                written = [plots.field_movie(result, out, window=args.window, limit=args.limit, frames=args.frames)]
        except ValueError as err:
            raise _Usage(str(err)) from err
    if not args.quiet:
        print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="change one dotted scene key, e.g. chains.0.velocity=2 or boundary.foundation=0.01 (repeatable)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``granrs``."""
    from . import __version__

    parser = _Parser(
        prog="granrs",
        description="Granular chains striking flexible boundaries.",
        epilog=EXIT_CODES_HELP,
    )
    parser.add_argument("--version", action="version", version=f"granrs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def command(name: str, summary: str, description: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=summary, description=description, epilog=EXIT_CODES_HELP)

    run = command(
        "run",
        "run one scene, write tables, summary.json and plots",
        "Run one scene and write its tables (Parquet), scene.toml, summary.json and figures into --out. "
        "The folder appears complete or not at all: it is written beside --out and renamed into place "
        "at the end.",
    )
    run.add_argument(
        "scene", nargs="?", metavar="SCENE", help="scene file (.toml, .json) or built-in name (default: reference)"
    )
    _add_set(run)
    run.add_argument("--out", metavar="DIR", help="output folder (default: out); must be empty or absent")
    run.add_argument(
        "--overwrite", action="store_true", help="replace an existing result in --out (once the new one is complete)"
    )
    run.add_argument(
        "--resume",
        metavar="DIR",
        help="finish a killed run whose --out was DIR, with the scene it saved: from its last checkpoint "
        "(output.checkpoint_every), else from t = 0",
    )
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument(
        "--check-accuracy",
        action="store_true",
        help="re-run at half the step (adaptive: tolerance / 100) and report how much each summary figure moves",
    )
    run.add_argument("-q", "--quiet", action="store_true", help="print nothing on success, no progress bar")
    run.set_defaults(handler=_cmd_run)

    sw = command(
        "sweep",
        "parameter sweep over a grid of scene keys",
        "Run every point of the grid over the --set keys (the cartesian product), in parallel, in chunks of "
        "points. Each chunk is written as it finishes: its rows to DIR/summary/chunk-<c>.parquet and, with "
        "--tables, its points' tables to DIR/tables/<table>/chunk-<c>.parquet; DIR/summary.parquet holds one "
        "row per point at the end. Keys and values are checked before any point runs; sweeping boundary.kind "
        "drops, at each point, the keys its kind does not take. Run again with the same arguments to finish "
        "an interrupted sweep: finished chunks are kept.",
    )
    sw.add_argument("scene", metavar="SCENE", help="base scene file (.toml, .json) or built-in name")
    sw.add_argument(
        "--set",
        action="append",
        metavar="KEY=START:STOP:COUNT|KEY=a,b,c",
        help="a swept dotted key: COUNT values from START to STOP (both included), e.g. "
        "chains.0.mass_ratio=0.1:1.0:46, or a list, e.g. boundary.kind=membrane,wall (repeat for a grid)",
    )
    sw.add_argument(
        "--out", default="out", metavar="DIR", help="sweep folder (default: out); reopened if it holds this sweep"
    )
    sw.add_argument("--workers", type=int, metavar="N", help="points run at once (default: one per core)")
    sw.add_argument(
        "--tables",
        metavar="NAMES",
        help="tables kept for every point, e.g. energy,interface, or all (default: none, the summary only)",
    )
    sw.add_argument(
        "--points-per-chunk",
        type=int,
        metavar="N",
        help="points a chunk (default: the grid in at most 32 chunks, of at least ~0.3 s of estimated work each; at least 8 chunks per worker thread on a cluster)",
    )
    sw.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the points on the dask cluster at ADDRESS (e.g. tcp://host:8786); needs a shared --out folder",
    )
    sw.add_argument("-q", "--quiet", action="store_true", help="print only failures, no progress bar")
    sw.set_defaults(handler=_cmd_sweep)

    scenes = command(
        "scenes",
        "list the built-in scenes",
        "List the built-in scenes, each with what it is in one line; granrs show NAME prints one.",
    )
    scenes.set_defaults(handler=_cmd_scenes)

    show = command(
        "show",
        "print a built-in scene as TOML",
        "Print a built-in scene as TOML, e.g. to start a scene file of your own: granrs show reference > my.toml",
    )
    show.add_argument("name", metavar="NAME", help="a built-in scene (see: granrs scenes)")
    show.set_defaults(handler=_cmd_show)

    info = command(
        "info",
        "model facts of a scene (modes, dt, steps) without running it",
        "Compile a scene and print what it becomes - modes kept and considered, method, step, steps, "
        "records, unit scales - without running it.",
    )
    info.add_argument(
        "scene", nargs="?", metavar="SCENE", help="scene file (.toml, .json) or built-in name (default: reference)"
    )
    _add_set(info)
    info.set_defaults(handler=_cmd_info)

    plot = command(
        "plot",
        "figures of a result folder: energy and space-time, or the boundary field",
        "Draw figures of a result folder written by granrs run. Without --field: energy.png and "
        "spacetime.png again (e.g. after --no-plots). With --field: the boundary's deflection, recorded "
        "with output.field = true - 'snapshots' a grid of panels on one colour scale (a string: "
        "profiles), 'movie' an animated GIF.",
    )
    plot.add_argument("result", metavar="RESULT_DIR", help="a result folder (granrs run --out)")
    plot.add_argument("--field", choices=sorted(FIELD_FIGURES), help="draw the boundary field")
    plot.add_argument(
        "--out",
        metavar="FILE",
        help="file to write (default: RESULT_DIR/field_snapshots.png or RESULT_DIR/field.gif); "
        "without --field, the folder for energy.png and spacetime.png (default: RESULT_DIR)",
    )
    plot.add_argument(
        "--times",
        metavar="T1,T2,...",
        help="snapshot times to show (the nearest recorded; default: six spread over the run)",
    )
    plot.add_argument(
        "--window", type=float, metavar="R", help="show only the square of half-width R around the first contact"
    )
    plot.add_argument(
        "--limit",
        type=float,
        metavar="W",
        help="colour scale from -W to W (default: the largest |w| shown; beyond W the colours saturate)",
    )
    plot.add_argument(
        "--frames",
        type=int,
        default=MOVIE_FRAMES,
        metavar="N",
        help=f"frames of the movie: N recorded snapshots spread over the run (default {MOVIE_FRAMES})",
    )
    plot.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    plot.set_defaults(handler=_cmd_plot)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    from ._core import RunError, SceneError

    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:
        return int(exit_.code) if isinstance(exit_.code, int) else EXIT_USAGE
    try:
        return int(args.handler(args))
    except _Usage as err:
        _error(str(err))
        return EXIT_USAGE
    except (SceneError, _Refused) as err:
        _error(f"refused: {err}")
        return EXIT_REFUSED
    except RunError as err:
        _error(f"run failed: {err}")
        return EXIT_RUN_FAILED
    except KeyboardInterrupt:
        _error("interrupted")
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # Output piped into e.g. `head`: not an error of the run.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except Exception as err:  # noqa: BLE001 - the CLI reports, never dumps, unless asked
        _error(f"{type(err).__name__}: {err}")
        if os.environ.get("GRANRS_DEBUG"):
            traceback.print_exc()
        return EXIT_RUN_FAILED


if __name__ == "__main__":
    raise SystemExit(main())
