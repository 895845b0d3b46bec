"""Parallel efficiency of a sweep: the same points run one at a time and
through ``granrs.sweep``.

    python benchmarks/sweep_efficiency.py [--points 46] [--repeat 3] [--workers N] [--write] [--wait-idle S]

The default is the 46-point mass-ratio sweep of the built-in reference scene
(``chains.0.mass_ratio`` 0.1:1.0:46). Three timings of the same points:

- serial: ``granrs.simulate(point)`` and its summary, one point after the
  other on one thread (what a plain Python loop does);
- core: ``_core.simulate_many`` over all points (rayon, no Python work per
  point): the ceiling the sweep can reach;
- sweep: ``granrs.sweep(scene, {key: values}, workers=W)``.

With ``--write`` the serial loop also writes each point's tables (as
``Result.write``) and the sweep gets an ``out`` folder, so both do the same
I/O. Each timing is the best of ``--repeat`` runs (the runs alternate), which
keeps the numbers stable on a machine shared with other work; the load
average at the start is printed so that a noisy measurement can be seen as
such. The serial loop's wall time includes the core's wait for a finished run
(it polls every 50 ms), so its CPU time is also given: serial CPU / sweep
wall / cores is the efficiency against perfectly busy serial work.
speedup = serial / sweep, efficiency = speedup / cores (``--cores``, default
all of the machine's). ``--wait-idle S`` waits before each timing until the
machine has been idle for a second (at most S seconds).

Measured (2-core AMD EPYC machine, idle, best of 3, ``--wait-idle 90``,
core built after the watcher stopped polling at 50 ms): serial loop 5.26 s
wall (5.28 s CPU); sweep 2.66 s with 2 worker threads (speedup 2.01,
efficiency 1.00) and 2.75 s with the default 3 (1.92, 0.96); with
``--write``, 3.04 s / 2.95 s (efficiency 0.93 / 0.94). The core's own
simulate_many over all 46 points takes 2.57 s: the sweep's per-point Python
work (summary, Parquet) costs 3-15% on top. (With the earlier core, whose
watcher woke every 50 ms, the serial loop took 7.06 s wall for 6.23 s CPU
and the sweep 3.41 s with 3 threads: efficiency 1.04, 0.92 against the
serial CPU time.)

``--scale`` measures instead what a sweep at cluster scale costs against
its points' core time (the sum of their ``wall_seconds``), all in one run,
on a 20-granule dimer on a wall (t_end = 20, splitting at dt = 0.01):

- ``--scale-points`` (4000) points in memory on 1 and on 2 worker threads,
  and into a folder with the summaries only (1 worker): wall / core time,
  the 1 -> 2 speedup, the folder's files;
- ``--cli-points`` (100000) points through ``granrs sweep --out``: wall /
  (core time / cores), files, the command's peak RSS; then the same sweep
  killed (SIGKILL) half way and run again: points missing or twice;
- ``--dask-points`` (10000) points on a dask LocalCluster of 1 and of 2
  worker processes (one thread each): the speedup.

``--skip-cli`` and ``--skip-dask`` leave those parts out.

Measured with ``--scale --wait-idle 15`` on the idle 2-core machine
(2026-12-22, after the sweep typed its swept values once per grid): 4000
points in memory, 1 worker, 1.76 s for 1.27 s of core time (1.39x; 0.32 ms
a point), 2 workers 2.54x faster (the 1-worker sweep runs first and pays
the process's warm-up: run alone after a warm-up it is 1.31-1.35x); into a
folder, 1.44x core, 35 files; ``granrs sweep --out`` of 10^5 points 17.4 s
for 24.5 s of core time (1.42x core time / 2 cores), 35 files, peak RSS
394 MB; killed with 16 of 32 chunks written and run again: 0 points lost,
0 twice; dask LocalCluster, 10^4 points: 1 worker 3.38 s, 2 workers 1.93 s
(1.76x). Run again after a point's statistics moved into its summary and
the chunk's columns were dropped rather than selected (same day, idle):
1 worker 1.36x (0.23 ms a point), 2 workers 1.78x faster, folder 1.43x,
``granrs sweep --out`` 1.39x, LocalCluster 2.12x - the 1 -> 2 speedups
scatter by +-0.4 between runs. What is left above the core time is the core's own work around
each point (parse 7 us, compile 2 us, setup and tables 13 us, summary
11 us against ~250 us of stepping, measured by a timed loop over
``Scene::from_value``, ``compile``, ``run`` and ``metrics::summarize``) and
~3% of Python per chunk.

Run again (2026-12-22, ``--scale --wait-idle 20``, load average 1.3 at
the start) after chunks were given at least ~0.3 s of estimated work each
(4000 points: 4 chunks, not 32) and the summary's index stopped copying
keys: 4000 points in memory, 1 worker 1.32 s for 1.00 s of core time
(1.32x; 1.29x in two runs before it), 2 workers 1.96x faster; into a
folder 1.30x, 7 files; ``granrs sweep --out`` of 10^5 points 16.3 s for
23.9 s of core time (1.36x core time / 2 cores), 35 files, peak RSS
396 MB; killed with 16 chunks written and run again: 0 lost, 0 twice;
LocalCluster 1.53x (2.05x in an earlier run of the day: it scatters).
With mimalloc as the extension's allocator the same run gave 1 worker
1.22x, folder 1.22x, CLI 1.30x - but the extension then segfaulted now
and then in pytest (2 runs of about 6, in a `_core` call at collection,
pyarrow loaded: mimalloc's known clash with pyarrow's own copy), so it is
not used. Run again (2026-12-22, later, ``--scale --wait-idle 20``, load
1.5 at the start): 1 worker 1.30x (0.24 ms a point), 2 workers 1.97x
faster, folder 1.27x, 7 files; ``granrs sweep --out`` 1.36x, 35 files, peak
RSS 412 MB; killed and run again: 0 lost, 0 twice; LocalCluster 1.70x. The
1-worker sweep is the process's first: in one process the first 4000-point
sweep ran at 1.26-1.30x and the next ones over the same grid at
1.20-1.22x (a 2-point sweep before the first took off about a third of the
difference). ``cargo run --release --example sweep_overhead`` splits a
point's work around its steps in the core (edit 1.1 us, parse 4.5,
compile 1.6, the run's setup and tables 8-10, summary 8).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import granrs
from granrs import _core


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _timed(fn):  # type: ignore[no-untyped-def]
    wall, cpu = time.perf_counter(), _cpu()
    fn()
    return time.perf_counter() - wall, _cpu() - cpu


def _busy_fraction(seconds: float = 1.0) -> float | None:
    """Fraction of the machine's CPU time spent busy over ``seconds``
    (Linux /proc/stat), None where that cannot be read."""

    def sample() -> tuple[int, int] | None:
        try:
            fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        except (OSError, ValueError):
            return None
        idle = fields[3] + (fields[4] if len(fields) > 4 else 0)
        return idle, sum(fields)

    a = sample()
    time.sleep(seconds)
    b = sample()
    if a is None or b is None or b[1] == a[1]:
        return None
    return 1.0 - (b[0] - a[0]) / (b[1] - a[1])


def _wait_until_idle(limit: float, busy: float = 0.1) -> float | None:
    """Wait (up to ``limit`` seconds) until other work leaves the machine
    idle; returns the last busy fraction seen."""
    deadline = time.monotonic() + limit
    seen = _busy_fraction()
    while seen is not None and seen > busy and time.monotonic() < deadline:
        seen = _busy_fraction()
    return seen


#: The scene of ``--scale``: a 20-granule dimer on a wall, splitting at dt = 0.01.
WALL_DIMER = {
    "t_end": 20.0,
    "boundary": {"kind": "wall"},
    "chains": [{"kind": "dimer", "granules": 20, "mass_ratio": 0.5, "velocity": 1.0}],
    "solver": {"method": "splitting", "dt": 0.01},
}


def _grid(points: int) -> dict[str, list[float]]:
    """``points`` points (rounded to a multiple of 100): mass ratio x velocity."""
    ratios = max(1, points // 100)
    return {
        "chains.0.mass_ratio": np.linspace(0.1, 1.0, ratios).tolist(),
        "chains.0.velocity": np.linspace(0.5, 1.5, 100 if points >= 100 else 1).tolist(),
    }


def _files(root: Path) -> int:
    return sum(1 for p in root.rglob("*") if p.is_file())


def _core_seconds(table) -> float:  # type: ignore[no-untyped-def]
    return float(table["wall_seconds"].sum())


def _cli(scene_path: Path, grid: dict[str, list[float]], out: Path, extra: list[str]) -> subprocess.Popen:  # type: ignore[type-arg]
    sets = []
    for key, values in grid.items():
        sets += ["--set", f"{key}={values[0]}:{values[-1]}:{len(values)}"]
    return subprocess.Popen(
        [sys.executable, "-m", "granrs", "sweep", str(scene_path), *sets, "--out", str(out), "-q", *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def scale(args: argparse.Namespace) -> int:
    import polars as pl

    scene = granrs.Scene.from_dict(WALL_DIMER)
    cores = args.cores or os.cpu_count() or 1
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"scale: {cores} cores, load average {load:.2f} at start")
    report: dict[str, object] = {"cores": cores, "load_average_start": load}
    scratch = Path(tempfile.mkdtemp(prefix="granrs-scale-"))
    try:
        grid = _grid(args.scale_points)
        n = len(grid["chains.0.mass_ratio"]) * len(grid["chains.0.velocity"])
        timed = {}
        for name, kwargs in (
            ("memory_1", {"workers": 1}),
            ("memory_2", {"workers": 2}),
            ("folder_1", {"workers": 1, "out": scratch / "folder"}),
        ):
            if args.wait_idle > 0:
                _wait_until_idle(args.wait_idle)
            t = time.perf_counter()
            table = granrs.sweep(scene, grid, **kwargs)
            timed[name] = (time.perf_counter() - t, _core_seconds(table))
            assert table["error"].null_count() == n, table["error"].drop_nulls()[:3]
        files = _files(scratch / "folder")
        m1, m2, f1 = timed["memory_1"], timed["memory_2"], timed["folder_1"]
        report.update(
            points=n,
            memory_1_seconds=m1[0],
            memory_1_core_seconds=m1[1],
            memory_1_over_core=m1[0] / m1[1],
            memory_2_seconds=m2[0],
            speedup_1_to_2=m1[0] / m2[0],
            folder_1_seconds=f1[0],
            folder_1_over_core=f1[0] / f1[1],
            folder_files=files,
        )
        print(
            f"{n} points in memory, 1 worker: {m1[0]:.2f} s for {m1[1]:.2f} s of core time "
            f"({m1[0] / m1[1]:.2f}x; {1e3 * m1[1] / n:.3f} ms a point in the core)"
        )
        print(f"{n} points in memory, 2 workers: {m2[0]:.2f} s: {m1[0] / m2[0]:.2f}x faster than 1")
        print(
            f"{n} points into a folder (summaries only), 1 worker: {f1[0]:.2f} s ({f1[0] / f1[1]:.2f}x core), {files} files"
        )

        if not args.skip_cli:
            scene_path = scratch / "scene.toml"
            scene.write_toml(scene_path)
            grid = _grid(args.cli_points)
            n = len(grid["chains.0.mass_ratio"]) * len(grid["chains.0.velocity"])
            out = scratch / "cli"
            if args.wait_idle > 0:
                _wait_until_idle(args.wait_idle)
            t = time.perf_counter()
            proc = _cli(scene_path, grid, out, [])
            _, err = proc.communicate()
            wall = time.perf_counter() - t
            rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
            assert proc.returncode == 0, err
            table = pl.read_parquet(out / "summary.parquet")
            core = _core_seconds(table)
            files = _files(out)
            report.update(
                cli_points=n,
                cli_seconds=wall,
                cli_core_seconds=core,
                cli_over_core_per_core=wall / (core / cores),
                cli_files=files,
                cli_peak_rss_mb=rss,
            )
            print(
                f"granrs sweep --out, {n} points: {wall:.1f} s for {core:.1f} s of core time: "
                f"{wall / (core / cores):.2f}x (core time / {cores} cores); {files} files; peak RSS {rss:.0f} MB"
            )
            killed = scratch / "killed"
            proc = _cli(scene_path, grid, killed, [])
            chunks = int(json.loads((out / "sweep.json").read_text())["chunk_size"])
            half = (n // chunks) // 2
            while proc.poll() is None and len(list((killed / "summary").glob("chunk-*.parquet"))) < half:
                time.sleep(0.05)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            before = len(list((killed / "summary").glob("chunk-*.parquet")))
            proc = _cli(scene_path, grid, killed, [])
            _, err = proc.communicate()
            assert proc.returncode == 0, err
            points = granrs.load(killed).table["point"]
            lost = n - points.n_unique()
            twice = points.len() - points.n_unique()
            report.update(killed_chunks_before=before, killed_lost=lost, killed_twice=twice)
            print(f"killed with {before} chunks written, run again: {lost} points lost, {twice} twice")

        if not args.skip_dask:
            from distributed import Client, LocalCluster

            grid = _grid(args.dask_points)
            n = len(grid["chains.0.mass_ratio"]) * len(grid["chains.0.velocity"])
            walls = {}
            for workers in (1, 2):
                with (
                    LocalCluster(
                        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
                    ) as cluster,
                    Client(cluster) as client,
                ):
                    client.run(lambda: None)
                    if args.wait_idle > 0:
                        _wait_until_idle(args.wait_idle)
                    t = time.perf_counter()
                    table = granrs.sweep(scene, grid, client=client)
                    walls[workers] = time.perf_counter() - t
                    assert table["error"].null_count() == n
            report.update(dask_points=n, dask_1_seconds=walls[1], dask_2_seconds=walls[2])
            print(
                f"dask LocalCluster, {n} points: 1 worker {walls[1]:.2f} s, 2 workers {walls[2]:.2f} s: "
                f"{walls[1] / walls[2]:.2f}x"
            )
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", default="reference", help="built-in scene name or TOML file (default: reference)")
    parser.add_argument("--key", default="chains.0.mass_ratio", help="swept key (default: chains.0.mass_ratio)")
    parser.add_argument("--start", type=float, default=0.1)
    parser.add_argument("--stop", type=float, default=1.0)
    parser.add_argument("--points", type=int, default=46)
    parser.add_argument("--repeat", type=int, default=3, help="timings per variant; the best is kept (default 3)")
    parser.add_argument("--workers", type=int, default=None, help="sweep worker threads (default: the sweep's default)")
    parser.add_argument("--write", action="store_true", help="write every point's tables in both variants")
    parser.add_argument("--cores", type=int, default=None, help="cores the efficiency is relative to (default: all)")
    parser.add_argument(
        "--wait-idle",
        type=float,
        default=0.0,
        metavar="S",
        help="before each timing, wait up to S seconds for the machine to be idle (shared machines)",
    )
    parser.add_argument("--json", metavar="PATH", help="also write the numbers as JSON")
    parser.add_argument("--scale", action="store_true", help="measure sweeps at scale instead (see the doc)")
    parser.add_argument("--scale-points", type=int, default=4000)
    parser.add_argument("--cli-points", type=int, default=100_000)
    parser.add_argument("--dask-points", type=int, default=10_000)
    parser.add_argument("--skip-cli", action="store_true")
    parser.add_argument("--skip-dask", action="store_true")
    args = parser.parse_args(argv)
    if args.scale:
        return scale(args)

    scene = granrs.Scene.builtin(args.scene) if not Path(args.scene).exists() else granrs.Scene.from_toml(args.scene)
    values = np.linspace(args.start, args.stop, args.points)
    points = [scene.with_values({args.key: float(v)}) for v in values]
    jsons = [p.to_json() for p in points]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{args.points} points of {args.key} = {args.start}:{args.stop}:{args.points} on scene {scene.name!r}; "
        f"{os.cpu_count()} cores, {args.workers or 'default'} workers; load average {load:.2f} at start"
        + ("; writing tables" if args.write else "")
    )

    scratch = Path(tempfile.mkdtemp(prefix="granrs-bench-"))

    def serial() -> None:
        for i, p in enumerate(points):
            result = granrs.simulate(p, progress=False)
            result.summary  # noqa: B018 - the sweep computes it too
            if args.write:
                result.write(scratch / "serial" / str(i), overwrite=True)

    def core() -> None:
        _core.simulate_many(jsons)

    def swept() -> None:
        out = None
        if args.write:
            out = scratch / "sweep"
            shutil.rmtree(out, ignore_errors=True)  # no skipping of finished points
        table = granrs.sweep(scene, {args.key: values}, out=out, workers=args.workers)
        failed = table["error"].drop_nulls().to_list()
        if failed:
            raise SystemExit(f"sweep points failed: {failed[:3]}")

    timings: dict[str, list[tuple[float, float]]] = {"serial": [], "core": [], "sweep": []}
    busy: list[float | None] = []
    try:
        for _ in range(max(1, args.repeat)):
            for name, fn in (("serial", serial), ("sweep", swept), ("core", core)):
                if args.wait_idle > 0:
                    busy.append(_wait_until_idle(args.wait_idle))
                timings[name].append(_timed(fn))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    best = {name: min(runs) for name, runs in timings.items()}
    cores = args.cores or os.cpu_count() or 1
    speedup = best["serial"][0] / best["sweep"][0]
    core_speedup = best["serial"][0] / best["core"][0]
    report = {
        "points": args.points,
        "workers": args.workers,
        "write": bool(args.write),
        "load_average_start": load,
        "serial_seconds": best["serial"][0],
        "serial_cpu_seconds": best["serial"][1],
        "sweep_seconds": best["sweep"][0],
        "sweep_cpu_seconds": best["sweep"][1],
        "core_many_seconds": best["core"][0],
        "speedup": speedup,
        "cores": cores,
        "efficiency": speedup / cores,
        "efficiency_vs_serial_cpu": best["serial"][1] / best["sweep"][0] / cores,
        "core_speedup": core_speedup,
        "core_efficiency": core_speedup / cores,
        "all_wall_seconds": {k: [w for w, _ in v] for k, v in timings.items()},
        "busy_before_timings": busy,
    }
    print(f"serial (one point at a time): {best['serial'][0]:7.2f} s wall, {best['serial'][1]:6.2f} s CPU")
    print(
        f"sweep ({args.workers or 'default'} workers):     {best['sweep'][0]:7.2f} s wall, {best['sweep'][1]:6.2f} s CPU"
    )
    print(f"core simulate_many (rayon):   {best['core'][0]:7.2f} s wall (ceiling)")
    print(
        f"speedup {speedup:.2f}, efficiency {speedup / cores:.2f} on {cores} cores (core alone: {core_speedup:.2f}, "
        f"{core_speedup / cores:.2f}); best of {max(1, args.repeat)}"
    )
    print(
        f"against the serial loop's CPU time (leaves out its idle waits): efficiency "
        f"{best['serial'][1] / best['sweep'][0] / cores:.2f}"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
