"""Sweeps in batches: the core builds each point's scene and summary, so a
row of the sweep table is the summary a single run's Result gives; a sweep
over ``boundary.kind`` drops the keys a kind does not take; a chunked
sweep folder resumes where it stopped and reads back lazily.

Small scenes only (10-granule dimers, t_end <= 60), seconds in all.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import polars as pl
import pytest

import granrs
from scenes import chain_scene, membrane_scene

#: Fields that measure the machine, not the physics.
TIMING = {"wall_seconds", "kernel_seconds"}


def same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def breathing() -> dict[str, Any]:
    """A membrane point with a breather: every breather metric measured."""
    scene = membrane_scene()
    scene["t_end"] = 60.0
    scene["output"]["every"] = 2
    return scene


def free_end() -> dict[str, Any]:
    scene = chain_scene("free")
    del scene["chains"][0]["boundary_stiffness"]
    return scene


@pytest.mark.parametrize(
    "scene",
    [chain_scene(), free_end(), breathing(), membrane_scene(chains=2)],
    ids=["wall", "free", "membrane-breather", "two-chains"],
)
def test_a_row_is_the_summary_of_a_single_run(scene: dict[str, Any]) -> None:
    values = {"chains.0.mass_ratio": [0.4, 0.7]}
    table = granrs.sweep(scene, values)
    assert table["status"].to_list() == ["ok", "ok"]
    for i, ratio in enumerate(values["chains.0.mass_ratio"]):
        summary = granrs.simulate(granrs.Scene(scene).with_values({"chains.0.mass_ratio": ratio})).summary
        row = table.row(i, named=True)
        wrong = {k: (v, row.get(k)) for k, v in summary.items() if k not in TIMING and not same(v, row.get(k))}
        assert wrong == {}
    if scene["t_end"] == 60.0:
        # the breather metrics were measured, not left null
        assert table["breather_frequency"].is_not_null().any()
        assert table["breather_lifetime"].is_not_null().all()


def test_a_kind_sweep_drops_what_a_kind_does_not_take_and_says_so() -> None:
    scene = membrane_scene()
    table = granrs.sweep(scene, {"boundary.kind": ["membrane", "wall", "free"]})
    assert table["status"].to_list() == ["ok", "ok", "ok"]
    dropped = table["dropped"].to_list()
    assert dropped[0] is None
    assert "boundary.density" in dropped[1] and "chains.0.at" in dropped[1]
    assert "chains.0.boundary_stiffness" in dropped[2]
    wall = granrs.Scene(scene).on_boundary({"kind": "wall"})
    assert same(table["reflected_fraction"][1], granrs.simulate(wall).summary["reflected_fraction"])


def test_a_chunked_folder_resumes_and_reads_back(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    scene = chain_scene()
    scene["t_end"] = 20.0
    values = {"chains.0.mass_ratio": [0.3, 0.5, 0.7, -1.0], "chains.0.velocity": [1.0, 2.0]}
    table = granrs.sweep(scene, values, out=out, tables=["energy"], points_per_chunk=3)
    parts = sorted(p.name for p in (out / "summary").iterdir())
    assert parts == [f"chunk-{c:06d}.parquet" for c in range(3)]
    assert sorted(p.name for p in (out / "tables" / "energy").iterdir()) == parts[:2]  # chunk 2: refused
    # a chunk lost (a killed sweep): only it runs again, and no point twice
    (out / "summary" / parts[1]).unlink()
    stamps = {p: (out / "summary" / p).stat().st_mtime_ns for p in (parts[0], parts[2])}
    again = granrs.sweep(scene, values, out=out, tables=["energy"], points_per_chunk=5)  # chunking is the folder's
    assert {p: (out / "summary" / p).stat().st_mtime_ns for p in stamps} == stamps
    assert again.drop("wall_seconds").equals(table.drop("wall_seconds"))
    res = granrs.load(out)
    assert isinstance(res.scan(), pl.LazyFrame)
    assert res.table["point"].to_list() == list(range(8))
    assert res.finished == [0, 1, 2, 3, 4, 5]
    energy = res.tables("energy")
    assert energy.columns[:4] == ["point", "chains.0.mass_ratio", "chains.0.velocity", "t"]
    assert energy.group_by("point").len().height == 6
    point = res[5]
    assert point.scene == granrs.Scene(scene).with_values({"chains.0.mass_ratio": 0.7, "chains.0.velocity": 2.0})
    assert point.summary["e_in"] == table["e_in"][5]
    assert point.energy is not None and point.energy["total"][0] == pytest.approx(table["e_in"][5])
    with pytest.raises(KeyError):
        res[6]  # refused
    meta = json.loads(granrs.folder.table_metadata(out / "summary" / parts[0])["sweep"])
    assert meta["keys"] == list(values)
    # another grid in the same folder starts again
    other = granrs.sweep(scene, {"chains.0.mass_ratio": [0.4]}, out=out)
    assert other.height == 1 and granrs.load(out).table.height == 1
