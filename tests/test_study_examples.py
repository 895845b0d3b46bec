"""The study examples run end to end (their --quick smoke variants: a few
points each, ~10 s in all) and write their PNG, Parquet and numbers."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import polars as pl
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses/pickling look the module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    ("name", "args", "tables"),
    [
        ("mass_ratio_sweep", ["--quick"], ["extrema.parquet", "membrane/summary.parquet", "chain/summary.parquet"]),
        ("foundation_sweep", ["--quick"], ["residual.parquet", "sweep/summary.parquet"]),
        ("breather", ["--quick"], ["granule_energy.parquet", "spectrogram.parquet", "sweep/summary.parquet"]),
        ("damped_dimer", ["--quick"], ["sweep.parquet", "e_0.8/energy.parquet"]),
        ("transmission_map", ["--quick"], ["map.parquet", "sweep/summary.parquet"]),
    ],
)
def test_example_writes_its_figure_tables_and_numbers(
    name: str, args: list[str], tables: list[str], tmp_path: Path
) -> None:
    out = tmp_path / name
    assert load(name).main([*args, "--out", str(out)]) == 0
    assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for table in tables:
        assert pl.read_parquet(out / table).height > 0
    assert json.loads((out / "numbers.json").read_text())


def test_boundaries_partitions_add_up(tmp_path: Path) -> None:
    # the whole example (it has no --quick variant): its figure, tables and numbers too
    assert load("boundaries").main(["--out", str(tmp_path)]) == 0
    assert (tmp_path / "boundaries.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert pl.read_parquet(tmp_path / "sweep" / "summary.parquet").height == 5
    assert json.loads((tmp_path / "numbers.json").read_text())
    partition = pl.read_parquet(tmp_path / "partition.parquet")
    assert partition["label"].to_list() == ["wall", "free", "string", "membrane", "plate"]
    assert partition["error"].null_count() == 5
    total = partition["transmitted_fraction"] + partition["reflected_fraction"] + partition["interface_fraction"]
    assert (total - 1.0).abs().max() < 1e-4
    flexible = partition.filter(pl.col("label").is_in(["string", "membrane", "plate"]))
    assert (flexible["transmitted_fraction"] > 0.2).all()


def test_damped_dimer_loses_more_as_restitution_falls(tmp_path: Path) -> None:
    """The energy balance closes (transmitted + reflected + interface +
    dissipated = E_in, to the run's energy error) and less restitution
    dissipates more and transmits less, at both mass ratios."""
    load("damped_dimer").main(["--quick", "--out", str(tmp_path)])
    numbers = json.loads((tmp_path / "numbers.json").read_text())
    for eps in ("0.5", "0.6"):
        rows = [numbers["sweep"][f"eps={eps},e={e}"] for e in ("1", "0.9", "0.8")]
        assert rows[0]["dissipated"] == 0.0
        assert rows[0]["dissipated"] < rows[1]["dissipated"] < rows[2]["dissipated"]
        assert rows[0]["transmitted"] > rows[1]["transmitted"] > rows[2]["transmitted"]
    for run in numbers["detailed"].values():
        e_in = run["e_in"]
        closed = run["transmitted_fraction"] + run["reflected_fraction"] + run["e_dissipated_end"] / e_in
        # the interface holds almost nothing at t_end (the chain has left)
        assert abs(closed - 1.0) < 1e-3 + 2 * run["energy_error"]
