"""SIGKILL during runs and sweeps: the folder invariants hold whenever the
process dies.

Under NAME a reader finds no folder, the previous complete result
untouched, or the new complete result - never files of two runs, never a
partial file; the next run removes (or ignores) what the killed one left.
The kill moments are found by watching the partial folder, not by sleeping,
and every check holds whichever moment the kill lands on.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import polars as pl
import pyarrow.parquet as pq
import pytest

import granrs
from granrs.folder import table_metadata
from scenes import chain_scene

#: Generous bound on waiting for a moment that comes in well under a second;
#: only reached if the run is broken, then the test fails with a message.
PATIENCE = 120.0


def write_scene(path: Path, **changes: object) -> Path:
    scene = granrs.Scene(chain_scene(granules=True)).with_values(changes)
    scene.write_toml(path)
    return path


def start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "granrs", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def partials(parent: Path, name: str) -> list[Path]:
    return [p for p in parent.iterdir() if p.name.startswith(f".{name}.partial-")]


def kill_when(proc: subprocess.Popen[str], moment: Callable[[], bool]) -> bool:
    """SIGKILL ``proc`` as soon as ``moment()`` holds; False if it ended first."""
    deadline = time.monotonic() + PATIENCE
    while not moment():
        if proc.poll() is not None:
            return False
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("the moment to kill never came")
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=PATIENCE)
    return True


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.iterdir()}


def assert_one_complete_run(folder: Path) -> dict[str, object]:
    """Every file of ``folder`` whole and of the same run; returns its summary."""
    summary = json.loads((folder / "summary.json").read_text())
    scene = granrs.Scene.from_toml(folder / "scene.toml")
    tables = sorted(folder.glob("*.parquet"))
    assert [p.name for p in tables] == ["energy.parquet", "granules.parquet", "interface.parquet"]
    for table in tables:
        pq.read_table(table)  # whole, not torn
        meta = table_metadata(table)
        assert granrs.Scene.from_toml_str(meta["scene"]) == scene
        assert json.loads(meta["summary"])["steps"] == summary["steps"]
    assert not [p for p in folder.iterdir() if p.name.startswith(".") or ".part-" in p.name]
    assert summary["t_end"] == scene.get("t_end")
    return summary


@pytest.mark.parametrize("when", ["started", "writing"])
def test_a_run_killed_leaves_the_previous_result_untouched(tmp_path: Path, when: str) -> None:
    first = write_scene(tmp_path / "a.toml", t_end=30.0)
    second = write_scene(tmp_path / "b.toml", t_end=1000.0, **{"output.every": 1, "chains.0.granules": 20})
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "granrs", "run", str(first), "--out", str(out), "-q", "--no-plots"])
    assert done.returncode == 0
    before = snapshot(out)

    proc = start("run", str(second), "--out", str(out), "-q", "--overwrite")

    def moment() -> bool:
        found = partials(tmp_path, "out")
        if when == "started":
            return bool(found)
        return any((p / "energy.parquet").exists() for p in found)

    killed = kill_when(proc, moment)
    if killed:
        assert snapshot(out) == before
        assert assert_one_complete_run(out)["t_end"] == 30.0
        assert partials(tmp_path, "out")  # what the killed run left, hidden
    else:
        assert assert_one_complete_run(out)["t_end"] == 1000.0

    # the next run removes the leftovers and replaces the result whole
    again = subprocess.run(
        [sys.executable, "-m", "granrs", "run", str(first), "--out", str(out), "-q", "--no-plots", "--overwrite"]
    )
    assert again.returncode == 0
    assert assert_one_complete_run(out)["t_end"] == 30.0
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_run_killed_in_a_fresh_folder_leaves_no_folder_and_resumes(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "b.toml", t_end=1000.0, **{"output.every": 1, "chains.0.granules": 20})
    out = tmp_path / "out"
    proc = start("run", str(scene), "--out", str(out), "-q", "--no-plots")
    killed = kill_when(proc, lambda: any((p / "energy.parquet").exists() for p in partials(tmp_path, "out")))
    if not killed:
        pytest.skip("the run finished before it could be killed")
    assert not out.exists()
    # the killed run's scene was saved in its partial folder: --resume finishes it
    resumed = subprocess.run(
        [sys.executable, "-m", "granrs", "run", "--resume", str(out), "-q", "--no-plots"],
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert assert_one_complete_run(out)["t_end"] == 1000.0
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    nothing = subprocess.run(
        [sys.executable, "-m", "granrs", "run", "--resume", str(out)], capture_output=True, text=True
    )
    assert nothing.returncode == 64 and "no interrupted run" in nothing.stderr


def test_a_sweep_killed_half_way_keeps_every_finished_chunk(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "s.toml", t_end=400.0)
    out = tmp_path / "sweep"
    # one point a chunk: the default would hold these cheap points in one
    args = ["sweep", str(scene), "--set", "chains.0.mass_ratio=0.2:0.9:6", "--out", str(out), "--workers", "1", "-q"]
    args += ["--points-per-chunk", "1"]

    def finished() -> list[Path]:
        parts = out / "summary"
        return [p for p in parts.iterdir() if not p.name.startswith(".")] if parts.is_dir() else []

    proc = start(*args)
    assert kill_when(proc, lambda: len(finished()) >= 2), "the sweep ended before it could be killed"
    # every visible part is a complete chunk
    kept = {}
    for part in finished():
        assert pl.read_parquet(part)["status"].to_list() == ["ok"]
        kept[part.name] = part.read_bytes()
    assert 2 <= len(kept) < 6

    proc = subprocess.run([sys.executable, "-m", "granrs", *args], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name, data in kept.items():
        assert (out / "summary" / name).read_bytes() == data  # not run again
    assert len(finished()) == 6
    assert [p.name for p in (out / "summary").iterdir() if p.name.startswith(".")] == []
    table = granrs.load(out).table
    # no point lost or run twice
    assert table["point"].to_list() == list(range(6)) and table["error"].null_count() == 6


def test_a_run_killed_after_a_checkpoint_resumes_to_the_uninterrupted_tables(tmp_path: Path) -> None:
    """--resume continues from the last checkpoint (not from t = 0), and
    the finished tables equal those of a run that was never killed: the
    checkpoint holds the scheme's own stored state, so bitwise."""
    changes = {"output.every": 1, "chains.0.granules": 20, "output.checkpoint_every": 20000}
    scene = write_scene(tmp_path / "c.toml", t_end=1000.0, **changes)
    whole = tmp_path / "whole"
    done = subprocess.run([sys.executable, "-m", "granrs", "run", str(scene), "--out", str(whole), "-q", "--no-plots"])
    assert done.returncode == 0
    out = tmp_path / "out"
    proc = start("run", str(scene), "--out", str(out), "-q", "--no-plots")
    killed = kill_when(proc, lambda: any((p / "checkpoint.json").exists() for p in partials(tmp_path, "out")))
    if not killed:
        pytest.skip("the run finished before it could be killed")
    resumed = subprocess.run(
        [sys.executable, "-m", "granrs", "run", "--resume", str(out), "--no-plots"], capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr
    assert "from its last checkpoint" in resumed.stderr
    a, b = granrs.load(whole), granrs.load(out)
    for name in ("energy", "interface", "granules"):
        assert a.table(name).equals(b.table(name)), name
    for key in ("transmitted_fraction", "energy_error", "flux_error", "steps"):
        assert a.summary[key] == b.summary[key], key
