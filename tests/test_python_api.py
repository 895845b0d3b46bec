"""The Python layer of granrs: scenes, results, metrics, sweeps.

Small scenes only (a 10-granule chain, a membrane with 8 x 8 modes), so the
whole file runs in seconds.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest

import granrs
from scenes import chain_scene, membrane_scene
from granrs import RunError, Scene, SceneError
from granrs.metrics import (
    SUMMARY_KEYS,
    breather_metrics,
    dominant_frequency,
    energy_partition,
    primary_pulse_end,
    summarize,
)

ENERGY_COLUMNS = ["t", "chain_kinetic", "chain_potential", "interface_potential", "boundary", "total"]
INTERFACE_COLUMNS = [
    "t",
    "chain",
    "overlap",
    "force",
    "w_contact",
    "power",
    "w_velocity",
    "breather_energy",
    "last_velocity",
]
GRANULE_COLUMNS = ["t", "chain", "granule", "u", "v", "force"]
FIELD_COLUMNS = ["t", "x", "y", "w"]

CONTRACT_SUMMARY_KEYS = {
    "e_in",
    "e_boundary_end",
    "e_chains_end",
    "e_interface_end",
    "transmitted_fraction",
    "reflected_fraction",
    "energy_error",
    "energy_error_end",
    "flux_error",
    "steps",
    "modes",
    "wall_seconds",
    "method",
    "dt",
    "breather_peak_fraction",
    "breather_mean_fraction",
    "breather_lifetime",
    "breather_frequency",
}


# -- scenes ---------------------------------------------------------------


def test_scene_round_trip_through_toml_and_json(tmp_path: Path) -> None:
    scene = Scene.from_dict(chain_scene())
    text = scene.to_toml()
    tomllib.loads(text)
    assert Scene.from_toml_str(text) == scene
    assert Scene.from_json(scene.to_json()) == scene
    path = tmp_path / "scene.toml"
    scene.write_toml(path)
    assert Scene.from_toml(path) == scene
    assert granrs.simulate(path).summary["steps"] == granrs.simulate(scene).summary["steps"]
    (tmp_path / "scene.json").write_text(scene.to_json())
    assert Scene.from_json(tmp_path / "scene.json") == scene
    assert scene.to_dict() == json.loads(scene.to_json())


def test_scene_is_not_changed_through_its_dicts() -> None:
    scene = Scene.from_dict(chain_scene())
    d = scene.to_dict()
    d["chains"][0]["mass_ratio"] = 0.9
    assert scene.get("chains.0.mass_ratio") == 0.5


def test_get_and_with_values() -> None:
    scene = Scene.from_dict(chain_scene())
    assert scene.get("chains.0.mass_ratio") == 0.5
    assert scene.get("boundary.kind") == "wall"
    assert scene.get("t_end") == 30.0
    with pytest.raises(KeyError):
        scene.get("chains.0.no_such_key")
    assert scene.get("chains.3.velocity", None) is None

    other = scene.with_values({"chains.0.mass_ratio": 0.3, "t_end": 20.0, "output.every": 5})
    assert isinstance(other, Scene)
    assert other.get("chains.0.mass_ratio") == 0.3
    assert other.get("t_end") == 20.0
    assert other.get("output.every") == 5
    assert scene.get("chains.0.mass_ratio") == 0.5  # the original is untouched
    assert other != scene
    # numpy values (from linspace) are accepted; an integral float fits an int key
    third = scene.with_values({"chains.0.mass_ratio": np.float64(0.25), "chains.0.granules": np.float64(8.0)})
    assert third.get("chains.0.granules") == 8


def test_with_values_on_a_membrane_key() -> None:
    scene = Scene.from_dict(membrane_scene())
    other = scene.with_values({"boundary.foundation": 0.01, "boundary.modes": [6, 6]})
    assert other.get("boundary.foundation") == 0.01
    assert other.get("boundary.modes") == [6, 6]


def test_with_values_refusals_name_the_key() -> None:
    scene = Scene.from_dict(chain_scene())
    with pytest.raises(SceneError, match="mass_ratio"):
        scene.with_values({"chains.0.mass_ratio": -1.0})
    with pytest.raises(SceneError, match="chains.5"):
        scene.with_values({"chains.5.mass_ratio": 0.5})
    with pytest.raises(SceneError, match="bogus"):
        scene.with_values({"chains.0.bogus": 1.0})


def test_unknown_key_is_refused_naming_it() -> None:
    d = chain_scene()
    d["chains"][0]["bogus_key"] = 1.0
    with pytest.raises(SceneError, match="bogus_key"):
        Scene.from_dict(d)
    d = chain_scene()
    d["nonsense"] = 3
    with pytest.raises(SceneError, match="nonsense"):
        Scene.from_dict(d)


def test_negative_mass_is_refused_naming_the_key() -> None:
    d = chain_scene()
    d["chains"][0]["heavy_mass"] = -1.0
    with pytest.raises(SceneError, match="heavy_mass") as info:
        Scene.from_dict(d)
    assert isinstance(info.value, ValueError)


def test_malformed_toml_is_a_scene_error() -> None:
    with pytest.raises(SceneError):
        Scene.from_toml_str("t_end = = 3")


def test_builtin_scenes() -> None:
    scenes = granrs.builtin_scenes()
    assert "reference" in scenes
    for text in scenes.values():
        tomllib.loads(text)
    reference = Scene.reference()
    assert reference == Scene.builtin("reference")
    assert reference.get("chains.0.velocity") > 0
    with pytest.raises(SceneError, match="no_such_scene"):
        Scene.builtin("no_such_scene")


def test_info_reports_model_facts() -> None:
    info = Scene.from_dict(membrane_scene()).info()
    for key in ("modes", "modes_considered", "dt", "method", "steps"):
        assert key in info
    assert 0 < info["modes"] <= info["modes_considered"] <= 64


def test_version() -> None:
    assert isinstance(granrs.__version__, str) and granrs.__version__


# -- results --------------------------------------------------------------


def test_result_tables_have_the_contract_columns() -> None:
    res = granrs.simulate(chain_scene(granules=True), progress=False)
    assert res.energy is not None and res.energy.columns == ENERGY_COLUMNS
    assert res.interface is not None and res.interface.columns == INTERFACE_COLUMNS
    assert res.granules is not None and res.granules.columns == GRANULE_COLUMNS
    assert res.field is None  # a wall has no field
    assert set(res.tables) == {"energy", "interface", "granules"}
    assert res.energy is res.energy  # built once

    assert res.interface.schema["chain"] == pl.Int32
    assert res.granules.schema["chain"] == pl.Int32
    assert res.granules.schema["granule"] == pl.Int32
    for name in ("t", "force", "breather_energy", "last_velocity"):
        assert res.interface.schema[name] == pl.Float64
    assert all(res.energy.schema[c] == pl.Float64 for c in ENERGY_COLUMNS)

    # the last step is recorded; granules are 0-based, 10 of them per kept step
    assert res.energy["t"][-1] == pytest.approx(30.0)
    assert res.interface["t"][-1] == pytest.approx(30.0)
    assert sorted(res.granules["granule"].unique().to_list()) == list(range(10))
    assert res.granules.height == 10 * res.energy.height

    # energy is conserved to the reported error; the wall takes none
    e_in = res.summary["e_in"]
    assert e_in == pytest.approx(0.5)
    total = res.energy["total"].to_numpy()
    assert np.max(np.abs(total - total[0])) / e_in <= res.summary["energy_error"] * (1 + 1e-9) + 1e-15
    assert res.summary["transmitted_fraction"] == pytest.approx(0.0, abs=1e-12)
    assert res.summary["reflected_fraction"] + res.summary["interface_fraction"] == pytest.approx(1.0, abs=1e-3)


def test_only_the_tables_asked_for_are_present() -> None:
    res = granrs.simulate(chain_scene(energy=False, interface=True, granules=False), progress=False)
    assert res.energy is None and res.granules is None and res.field is None
    assert res.interface is not None
    assert set(res.tables) == {"interface"}
    # without the energy table the partition comes from the stats
    assert res.summary["reflected_fraction"] == pytest.approx(res.stats["reflected_fraction"])


def test_membrane_tables_per_chain_columns_and_field() -> None:
    res = granrs.simulate(membrane_scene(chains=2, field=True, field_grid=[8, 8], field_every=500), progress=False)
    energy = res.energy
    assert energy is not None
    assert energy.columns[:6] == ENERGY_COLUMNS
    for j in (0, 1):
        for stem in ("chain_kinetic", "chain_potential", "interface_potential"):
            assert f"{stem}_{j}" in energy.columns
    assert res.interface is not None and res.interface.columns == INTERFACE_COLUMNS
    assert sorted(res.interface["chain"].unique().to_list()) == [0, 1]
    assert res.field is not None and res.field.columns == FIELD_COLUMNS
    s = res.summary
    assert s["modes"] > 0
    assert len(s["e_in_per_chain"]) == 2
    assert s["e_in_per_chain"][1] == 0.0
    assert s["transmitted_fraction"] > 0.0
    # the partition adds up: chains + interfaces + boundary = input (to the energy error)
    parts = s["transmitted_fraction"] + s["reflected_fraction"] + s["interface_fraction"]
    assert parts == pytest.approx(1.0, abs=10 * s["energy_error_end"] + 1e-9)


def test_write_gives_parquet_and_a_nan_free_summary(tmp_path: Path) -> None:
    res = granrs.simulate(chain_scene(granules=True), progress=False)
    out = res.write(tmp_path / "run")
    for name, columns in (("energy", ENERGY_COLUMNS), ("interface", INTERFACE_COLUMNS), ("granules", GRANULE_COLUMNS)):
        table = pq.read_table(out / f"{name}.parquet")
        assert table.column_names == columns
        assert table.num_rows == res.tables[name].height
    assert not (out / "field.parquet").exists()

    def no_nan(token: str) -> float:
        raise AssertionError(f"summary.json holds {token}")

    summary = json.loads((out / "summary.json").read_text(), parse_constant=no_nan)
    assert CONTRACT_SUMMARY_KEYS <= set(summary)
    assert summary["steps"] == res.summary["steps"]
    assert Scene.from_toml(out / "scene.toml") == res.scene

    # a result folder is not written over unless asked; then the new one
    # replaces it whole, with no stale table of the old run
    later = granrs.simulate(chain_scene(granules=False), progress=False)
    with pytest.raises(FileExistsError):
        later.write(out)
    assert (out / "granules.parquet").exists()
    later.write(out, overwrite=True)
    assert not (out / "granules.parquet").exists()


def test_summary_has_every_contract_key() -> None:
    res = granrs.simulate(chain_scene(), progress=False)
    s = res.summary
    assert CONTRACT_SUMMARY_KEYS <= set(s)
    assert s["steps"] == 3000
    assert s["dt"] == pytest.approx(0.01)
    assert s["method"] == "iterative"
    assert s["breather_granules"] == 4
    assert s["breather_peak_fraction"] is not None and 0 < s["breather_peak_fraction"] <= 1.0 + 1e-6
    assert s["breather_t_primary"] is not None and 0 < s["breather_t_primary"] < 30.0


def test_plots_are_written(tmp_path: Path) -> None:
    from granrs.plots import write_figures

    res = granrs.simulate(chain_scene(granules=True), progress=False)
    paths = write_figures(res, tmp_path)
    assert sorted(p.name for p in paths) == ["energy.png", "spacetime.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    no_granules = granrs.simulate(chain_scene(), progress=False)
    assert [p.name for p in write_figures(no_granules, tmp_path)] == ["energy.png"]
    assert not (tmp_path / "spacetime.png").exists()


def test_simulate_refuses_a_bad_scene_before_running() -> None:
    d = chain_scene()
    d["chains"][0]["mass_ratio"] = 2.0
    with pytest.raises(SceneError, match="mass_ratio"):
        granrs.simulate(d)


def test_a_failed_run_raises_run_error() -> None:
    d = chain_scene()
    d["solver"]["max_energy_error"] = 1e-14
    with pytest.raises(RunError, match="max_energy_error"):
        granrs.simulate(d, progress=False)


def test_sweep_failed_points_are_rows_and_run_again(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    # a point a chunk (by default these two cheap points share one)
    table = granrs.sweep(chain_scene(), {"solver.max_energy_error": [0.1, 1e-14]}, out=out, points_per_chunk=1)
    errors = table["error"].to_list()
    assert errors[0] is None
    assert errors[1].startswith("failed") and "max_energy_error" in errors[1]
    assert table["status"].to_list() == ["ok", "failed"]
    assert granrs.load(out).finished == [0]
    assert pl.read_parquet(out / "summary.parquet")["error"].to_list() == errors
    # a chunk with a failed point is not finished: it runs again
    parts = sorted((out / "summary").glob("chunk-*.parquet"))
    stamps = [p.stat().st_mtime_ns for p in parts]
    granrs.sweep(chain_scene(), {"solver.max_energy_error": [0.1, 1e-14]}, out=out, points_per_chunk=1)
    assert [p.stat().st_mtime_ns == s for p, s in zip(parts, stamps)] == [True, False]


def test_error_classes() -> None:
    assert issubclass(SceneError, ValueError)
    assert issubclass(RunError, RuntimeError)


# -- metrics on synthetic frames with known answers -----------------------


def synthetic_interface(frequency: float = 0.37, e_in: float = 2.0) -> pl.DataFrame:
    """Chain 0: a primary force pulse on 0 <= t < 5, then a breather whose
    energy decays as 0.5 exp(-(t - 5)/20) and whose last granule oscillates
    at ``frequency``. Chain 1 carries a louder decoy that must be ignored."""
    t = np.arange(2000) * 0.1
    force = np.where(t < 5.0, np.clip(np.sin(np.pi * t / 5.0), 0.0, None), 0.0)
    energy = np.where(t <= 5.0, 1.0, 0.5 * np.exp(-(t - 5.0) / 20.0))
    velocity = np.sin(2 * np.pi * frequency * t)
    chain0 = pl.DataFrame(
        {
            "t": t,
            "chain": np.zeros(t.size, dtype=np.int32),
            "force": force,
            "breather_energy": energy,
            "last_velocity": velocity,
        }
    )
    chain1 = chain0.with_columns(
        pl.lit(1, dtype=pl.Int32).alias("chain"),
        (pl.col("breather_energy") * 10.0).alias("breather_energy"),
        (pl.col("t") * 2.0).sin().alias("last_velocity"),
    )
    return pl.concat([chain0, chain1]).sort("t")


def test_breather_metrics_known_answers() -> None:
    frequency, e_in = 0.37, 2.0
    m = breather_metrics(synthetic_interface(frequency, e_in), e_in)
    # the energy first falls below half its peak (1.0) at the first sample after t = 5
    assert m["breather_t_primary"] == pytest.approx(5.1)
    assert m["breather_peak_fraction"] == pytest.approx(0.5)
    assert m["breather_peak_after_fraction"] == pytest.approx(0.25 * math.exp(-0.2 / 20))
    # threshold 0.1 x the post-primary peak 0.5 exp(-0.2/20): t - 5 = 20 ln 10 + 0.2
    assert m["breather_lifetime"] == pytest.approx(20 * math.log(10) + 0.1, abs=0.11)
    assert m["breather_censored"] is False
    span = 199.9 - 5.2
    mean = 0.5 * 20.0 * (math.exp(-0.2 / 20) - math.exp(-(199.9 - 5.0) / 20)) / span
    assert m["breather_mean_fraction"] == pytest.approx(mean / e_in, rel=1e-3)
    alive = m["breather_lifetime"] - 0.1
    mean_alive = 0.5 * 20.0 * (math.exp(-0.2 / 20) - math.exp(-(alive + 0.2) / 20)) / alive
    assert m["breather_mean_alive_fraction"] == pytest.approx(mean_alive / e_in, rel=2e-3)
    # the frequency is measured over the lifetime (46 time units)
    bin_width = 1.0 / m["breather_lifetime"]
    assert abs(m["breather_frequency"] - frequency) < 0.25 * bin_width


def test_breather_metrics_of_another_chain_and_given_t_primary() -> None:
    frame = synthetic_interface()
    m1 = breather_metrics(frame, 2.0, chain=1)
    assert m1["breather_peak_fraction"] == pytest.approx(5.0)
    assert m1["breather_frequency"] == pytest.approx(1 / np.pi, abs=0.006)
    m = breather_metrics(frame, 2.0, t_primary=50.0)
    assert m["breather_t_primary"] == 50.0
    # the threshold follows the post-primary peak, so the lifetime is unchanged
    assert m["breather_lifetime"] == pytest.approx(20 * math.log(10) + 0.1, abs=0.11)


def test_breather_metrics_without_a_pulse_are_none() -> None:
    t = np.arange(100) * 0.1
    frame = pl.DataFrame(
        {
            "t": t,
            "chain": np.zeros(100, np.int32),
            "force": np.zeros(100),
            "breather_energy": np.ones(100),
            "last_velocity": np.zeros(100),
        }
    )
    m = breather_metrics(frame, 1.0)
    assert m["breather_peak_fraction"] == 1.0
    assert m["breather_mean_fraction"] is None and m["breather_frequency"] is None
    assert m["breather_lifetime"] is None


def test_primary_pulse_end_and_frequency_helpers() -> None:
    t = np.linspace(0, 10, 101)
    force = np.where((t > 1) & (t < 3), 1.0, 0.0)
    assert primary_pulse_end(t, force) == pytest.approx(3.0)
    assert primary_pulse_end(t, np.ones_like(t)) is None
    assert dominant_frequency(t[:5], t[:5]) is None
    # a shorter last interval (the last step is always recorded) is dropped
    tl = np.append(np.arange(1000) * 0.1, 99.95)
    assert dominant_frequency(tl, np.sin(2 * np.pi * 0.3 * tl)) == pytest.approx(0.3, abs=0.01)
    # a non-uniform grid is resampled
    tt = np.sort(np.concatenate([np.linspace(0, 100, 1001), [3.33, 47.77]]))
    assert dominant_frequency(tt, np.cos(2 * np.pi * 0.2 * tt)) == pytest.approx(0.2, abs=0.01)


def test_energy_partition_last_row() -> None:
    frame = pl.DataFrame(
        {
            "t": [0.0, 1.0, 2.0],
            "chain_kinetic": [2.0, 1.0, 0.5],
            "chain_potential": [0.0, 0.5, 0.25],
            "interface_potential": [0.0, 0.1, 0.25],
            "boundary": [0.0, 0.4, 1.0],
            "total": [2.0, 2.0, 2.0],
        }
    )
    p = energy_partition(frame, 2.0)
    assert p == {"transmitted_fraction": 0.5, "reflected_fraction": 0.375, "interface_fraction": 0.125}
    assert energy_partition(frame, 0.0)["transmitted_fraction"] is None


def test_summarize_from_stats_alone_has_every_key() -> None:
    stats = {"e_in": 2.0, "e_boundary_end": 1.0, "e_chains_end": 0.5, "e_interface_end": 0.0, "steps": 10}
    s = summarize(stats, {})
    assert set(SUMMARY_KEYS) <= set(s)
    assert CONTRACT_SUMMARY_KEYS <= set(s)
    assert s["transmitted_fraction"] == 0.5 and s["reflected_fraction"] == 0.25
    assert s["breather_frequency"] is None


# -- sweeps ---------------------------------------------------------------


def test_sweep_three_points(tmp_path: Path) -> None:
    values = [0.3, 0.5, 0.7]
    table = granrs.sweep(chain_scene(), {"chains.0.mass_ratio": np.array(values)}, out=tmp_path / "sw")
    assert isinstance(table, pl.DataFrame)
    assert table.height == 3
    assert table["chains.0.mass_ratio"].to_list() == values
    assert table["point"].to_list() == [0, 1, 2]
    assert table["error"].null_count() == 3
    assert CONTRACT_SUMMARY_KEYS <= set(table.columns)
    assert table["reflected_fraction"].is_not_null().all()

    out = tmp_path / "sw"
    on_disk = pl.read_parquet(out / "summary.parquet")
    assert on_disk.height == 3 and on_disk["chains.0.mass_ratio"].to_list() == values
    parts = sorted((out / "summary").glob("chunk-*.parquet"))
    assert pl.concat([pl.read_parquet(p) for p in parts])["point"].sort().to_list() == [0, 1, 2]
    assert not (out / "tables").exists()  # tables only when asked

    # a re-run reads finished chunks back instead of running them again
    stamps = [p.stat().st_mtime_ns for p in parts]
    again = granrs.sweep(chain_scene(), {"chains.0.mass_ratio": values}, out=out)
    assert [p.stat().st_mtime_ns for p in parts] == stamps
    assert again["reflected_fraction"].to_list() == pytest.approx(table["reflected_fraction"].to_list())
    assert again["chains.0.mass_ratio"].to_list() == values


def test_sweep_rerun_runs_again_when_the_values_change(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    granrs.sweep(chain_scene(), {"chains.0.mass_ratio": [0.3]}, out=out)
    part = out / "summary" / "chunk-000000.parquet"
    stamp = part.stat().st_mtime_ns
    table = granrs.sweep(chain_scene(), {"chains.0.mass_ratio": [0.6]}, out=out)
    assert part.stat().st_mtime_ns != stamp
    assert table["chains.0.mass_ratio"].to_list() == [0.6]
    assert granrs.load(out).table["chains.0.mass_ratio"].to_list() == [0.6]


def test_sweep_grid_and_an_invalid_point() -> None:
    table = granrs.sweep(
        chain_scene(),
        {"chains.0.mass_ratio": [0.5, -1.0], "chains.0.velocity": [1.0, 2.0]},
    )
    assert table.height == 4
    assert table.columns[:3] == ["point", "chains.0.mass_ratio", "chains.0.velocity"]
    assert table["chains.0.velocity"].to_list() == [1.0, 2.0, 1.0, 2.0]
    errors = table["error"].to_list()
    assert errors[0] is None and errors[1] is None
    assert errors[2] is not None and "mass_ratio" in errors[2] and errors[2].startswith("refused")
    assert errors[3] is not None and "mass_ratio" in errors[3]
    assert table["status"].to_list() == ["ok", "ok", "refused", "refused"]
    assert table.columns[-2:] == ["status", "error"]
    assert table["e_in"][1] == pytest.approx(4 * table["e_in"][0])
    assert table["e_in"][2] is None


def test_core_tables_cross_by_the_arrow_stream_interface():
    # The core hands its tables over as granrs._core.ArrowTable, which
    # polars and pyarrow read through __arrow_c_stream__; a capsule never
    # read is released when dropped (no leak, no crash), and a table can be
    # read any number of times.
    import gc

    import pyarrow as pa

    from granrs import _core

    tables, _ = _core.simulate(json.dumps(granrs.Scene.builtin("wall").to_dict()))
    energy = tables["energy"]
    assert isinstance(energy, _core.ArrowTable)
    assert len(energy) == energy.num_rows > 0
    assert energy.column_names[0] == "t"
    first = pa.table(energy)
    assert first.num_rows == energy.num_rows and first.column_names == energy.column_names
    frame = pl.DataFrame(energy)
    assert frame.shape == (energy.num_rows, len(energy.column_names))
    assert frame["t"].to_list() == first["t"].to_pylist()
    for _ in range(3):
        capsule = energy.__arrow_c_stream__()
        del capsule
    gc.collect()
    assert pa.table(energy).equals(first)
