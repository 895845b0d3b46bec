"""Local sweeps: chunks written as they finish, progress with an ETA, the
Parquet dataset of all points, measured fields and the tables kept.

Small scenes only (a 10-granule dimer on a wall, t_end = 20), seconds in all.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import polars as pl
import pytest

import granrs
from scenes import chain_scene
from granrs.sweep import default_workers, sweep_tables


def small_scene() -> dict[str, Any]:
    scene = chain_scene(granules=True)
    scene.update(t_end=20.0, name="sweep-small")
    return scene


def test_each_chunk_is_on_disk_as_soon_as_it_finished(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    seen: list[list[str]] = []

    def measure(result: granrs.Result) -> dict[str, Any]:
        # runs before its own chunk is written
        seen.append(sorted(p.name for p in (out / "summary").glob("chunk-*.parquet")))
        return {}

    values = {"chains.0.mass_ratio": [0.2, 0.4, 0.6, 0.8]}
    granrs.sweep(small_scene(), values, out=out, workers=1, measure=measure, points_per_chunk=1)
    # the chunks run in order: each saw every earlier chunk written
    names = [f"chunk-{c:06d}.parquet" for c in range(4)]
    assert seen == [names[:0], names[:1], names[:2], names[:3]]


def test_progress_bar_with_eta(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    granrs.sweep(small_scene(), {"chains.0.mass_ratio": [0.3, 0.6, -1.0]}, out=tmp_path / "sw", progress=True)
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("granrs sweep")]
    # the refused point counts at once; no ETA before a point has run
    assert lines[0].startswith("granrs sweep [") and "1/3 points (1 failed)" in lines[0] and "ETA --:--" in lines[0]
    assert "3/3 points" in lines[-1] and "1 failed" in lines[-1] and "ETA 00:00" in lines[-1]
    # a re-run says how many points were done before
    granrs.sweep(small_scene(), {"chains.0.mass_ratio": [0.3, 0.6, -1.0]}, out=tmp_path / "sw", progress=True)
    assert "2 done before" in capsys.readouterr().err


def test_sweep_tables_is_the_dataset_of_all_points(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    values = {"chains.0.mass_ratio": [0.3, 0.6], "chains.0.velocity": [1.0, 2.0]}
    table = granrs.sweep(small_scene(), values, out=out, tables=True)
    assert json.loads((out / "sweep.json").read_text())["keys"] == ["chains.0.mass_ratio", "chains.0.velocity"]
    energy = sweep_tables(out, "energy")
    assert energy.columns[:4] == ["point", "chains.0.mass_ratio", "chains.0.velocity", "t"]
    assert energy["point"].unique().sort().to_list() == [0, 1, 2, 3]
    # the total energy of each point is its e_in
    e0 = energy.group_by("point").agg(pl.col("total").first()).sort("point")["total"].to_list()
    assert e0 == pytest.approx(table["e_in"].to_list())
    lazy = sweep_tables(out, "granules", lazy=True)
    assert isinstance(lazy, pl.LazyFrame)
    assert lazy.filter(pl.col("point") == 3).select(pl.len()).collect().item() > 0


def test_measure_adds_fields_and_tables_chooses_what_is_written(tmp_path: Path) -> None:
    out = tmp_path / "sw"

    def max_force(result: granrs.Result) -> dict[str, Any]:
        return {"max_force": float(result.granules["force"].max())}

    values = {"chains.0.mass_ratio": [0.3, 0.6]}
    table = granrs.sweep(small_scene(), values, out=out, measure=max_force, tables=["energy"])
    assert table["max_force"].is_not_null().all()
    assert sorted(p.name for p in (out / "tables").iterdir()) == ["energy"]
    assert granrs.load(out)[1].summary["max_force"] == table["max_force"][1]
    # finished points are read back with the measured field ...
    part = next((out / "summary").glob("chunk-*.parquet"))
    stamp = part.stat().st_mtime_ns
    again = granrs.sweep(small_scene(), values, out=out, measure=max_force, tables=["energy"])
    assert part.stat().st_mtime_ns == stamp
    assert again["max_force"].to_list() == table["max_force"].to_list()

    # ... but not for another measure, nor when the measure fails
    def broken(result: granrs.Result) -> dict[str, Any]:
        raise ValueError("no such column")

    failed = granrs.sweep(small_scene(), values, out=out, measure=broken)
    assert all(e.startswith("failed: ValueError: no such column") for e in failed["error"].to_list())


def test_default_workers_is_one_per_core() -> None:
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert default_workers() == cores


def test_a_misspelt_swept_key_is_refused_before_any_point_runs(tmp_path: Path) -> None:
    from granrs.sweep import check_sweep

    with pytest.raises(granrs.SceneError) as caught:
        granrs.sweep(small_scene(), {"chains.0.mass_ration": [0.2, 0.4, 0.6]}, out=tmp_path / "sw")
    assert str(caught.value).count("mass_ration") == 2  # the key and the core's message, once
    assert caught.value.key == "chains.0.mass_ration"
    assert not (tmp_path / "sw").exists()
    # a value refused wherever it appears: a row by default, refused up front when strict
    values = {"chains.0.mass_ratio": [0.5, -2.0], "chains.0.velocity": [1.0, 2.0]}
    table = granrs.sweep(small_scene(), values)
    assert [e is None for e in table["error"].to_list()] == [True, True, False, False]
    with pytest.raises(granrs.SceneError, match="value -2.0 is refused at every point"):
        granrs.sweep(small_scene(), values, strict=True)
    with pytest.raises(granrs.SceneError, match="value -2.0"):
        check_sweep(small_scene(), values)
    check_sweep(small_scene(), {"chains.0.mass_ratio": [0.5, 0.6]})


def test_run_point_returns_a_typed_outcome() -> None:
    from granrs.sweep import PointOutcome, run_point

    ok = run_point(granrs.Scene.from_dict(small_scene()))
    assert isinstance(ok, PointOutcome) and ok.ok and ok.error is None
    assert ok.summary is not None and ok.summary["e_in"] > 0

    bad = small_scene()
    bad["chains"][0]["mass_ratio"] = -1.0
    refused = run_point(json.dumps(bad))
    assert refused.status == "refused" and not refused.ok and refused.summary is None
    assert refused.key == "chains.0.mass_ratio" and refused.exception == "SceneError"
    assert refused.error == f"refused: {refused.message}"

    bad = small_scene()
    bad.setdefault("solver", {})["max_energy_error"] = 1e-14
    failed = run_point(granrs.Scene.from_dict(bad))
    assert failed.status == "failed" and failed.exception == "RunError" and failed.reason == "energy_bound"
    assert failed.error is not None and failed.error.startswith("failed: ") and "max_energy_error" in failed.error

    # its row in the sweep table: status and error, no summary fields
    row = refused.row({"point": 3})
    assert row == {"point": 3, "status": "refused", "error": refused.error}
    assert ok.row({"point": 0})["status"] == "ok" and ok.row({"point": 0})["error"] is None


def test_a_table_without_a_status_column_reads_back_with_one() -> None:
    from granrs.sweep import rows_to_frame

    frame = rows_to_frame(
        [{"point": 0, "error": None}, {"point": 1, "error": "refused: x"}, {"point": 2, "error": "failed: y"}],
        first=["point"],
    )
    assert frame.columns == ["point", "status", "error"]
    assert frame["status"].to_list() == ["ok", "refused", "failed"]
