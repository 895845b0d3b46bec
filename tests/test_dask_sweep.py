"""Sweeps on a dask cluster: the same table as the local run.

A LocalCluster of 2 worker processes (one thread each) runs the chunks of a
small grid - a 10-granule dimer on a wall and on an 8 x 8-mode membrane,
three mass ratios and one refused point - through ``granrs.sweep(...,
client=client)``. Skipped when dask.distributed is not installed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import polars as pl
import pytest
from polars.testing import assert_frame_equal

import granrs
from scenes import membrane_scene

distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")

#: Columns that measure the machine, not the physics.
TIMING_COLUMNS = ["wall_seconds"]


def small_scene() -> dict[str, Any]:
    scene = membrane_scene()
    scene.update(t_end=20.0, name="dask-small")
    return scene


GRID = {"boundary.foundation": [0.001, 0.01], "chains.0.mass_ratio": [0.3, 0.6, 1.0, -1.0]}


@pytest.fixture(scope="module")
def client():  # type: ignore[no-untyped-def]
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    )
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def comparable(table: pl.DataFrame) -> pl.DataFrame:
    return table.drop([c for c in TIMING_COLUMNS if c in table.columns]).sort("point")


def test_dask_sweep_gives_the_local_table(client, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    local = granrs.sweep(small_scene(), GRID)
    remote = granrs.sweep(small_scene(), GRID, client=client, out=tmp_path / "dask", tables=True)
    assert remote.height == local.height == 8
    assert_frame_equal(comparable(remote), comparable(local))
    # the refused points are rows with the same message, the others ran
    errors = remote["error"].to_list()
    assert [e is None for e in errors] == [True, True, True, False] * 2
    assert all(e.startswith("refused") and "mass_ratio" in e for e in errors if e is not None)
    assert remote["status"].to_list() == ["ok", "ok", "ok", "refused"] * 2

    # the workers wrote each chunk's tables; summary.parquet is the table
    out = tmp_path / "dask"
    on_disk = pl.read_parquet(out / "summary.parquet")
    assert_frame_equal(comparable(on_disk), comparable(remote))
    res = granrs.load(out)
    for table in ("energy", "interface"):
        ran = res.tables(table)["point"].unique().sort().to_list()
        assert ran == remote.filter(pl.col("error").is_null())["point"].to_list()
    assert res[4].summary["e_in"] > 0

    # a re-run on the cluster skips every finished chunk
    parts = sorted((out / "summary").glob("chunk-*.parquet"))
    stamps = {p: p.stat().st_mtime_ns for p in parts}
    again = granrs.sweep(small_scene(), GRID, client=client, out=out, tables=True)
    assert {p: p.stat().st_mtime_ns for p in parts} == stamps
    assert_frame_equal(comparable(again), comparable(remote))


def test_a_point_that_fails_on_a_worker_is_a_row(client) -> None:  # type: ignore[no-untyped-def]
    table = granrs.sweep(small_scene(), {"solver.max_energy_error": [0.1, 1e-14]}, client=client)
    errors = table["error"].to_list()
    assert errors[0] is None
    assert errors[1].startswith("failed") and "max_energy_error" in errors[1]
    assert table["status"].to_list() == ["ok", "failed"]


def test_run_point_outcome_pickles_back_from_a_worker(client) -> None:  # type: ignore[no-untyped-def]
    from granrs.sweep import PointOutcome, run_point

    scene = granrs.Scene.from_dict(small_scene())
    bad = small_scene()
    bad.setdefault("solver", {})["max_energy_error"] = 1e-14
    ok, failed = client.gather(
        [
            client.submit(run_point, scene.to_json(), pure=False),
            client.submit(run_point, granrs.Scene.from_dict(bad).to_json(), pure=False),
        ]
    )
    assert isinstance(ok, PointOutcome) and ok.ok and ok.summary is not None and ok.summary["e_in"] > 0
    assert isinstance(failed, PointOutcome) and failed.status == "failed" and failed.exception == "RunError"
    assert failed.reason == "energy_bound" and failed.error is not None and failed.error.startswith("failed: ")
