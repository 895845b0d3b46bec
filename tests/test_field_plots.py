"""Figures of the boundary field: snapshots and the GIF animation, from the
Python API and from ``granrs plot``; modal and response runs, membrane and
string."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
from PIL import Image

import granrs
from granrs import cli, plots
from scenes import membrane_scene

FIELD = {"field": True, "field_grid": [21, 21], "field_every": 100}


def field_scene(representation: str = "modes") -> dict[str, Any]:
    scene = membrane_scene(**FIELD)
    if representation == "response":
        del scene["boundary"]["modes"]
        scene["boundary"]["representation"] = "response"
    return scene


def string_scene() -> dict[str, Any]:
    scene = copy.deepcopy(membrane_scene(field=True, field_grid=[41], field_every=100))
    scene["boundary"] = {"kind": "string", "size": [20.0], "density": 1.0, "tension": 1.0, "modes": [40]}
    scene["chains"][0]["at"] = [8.0]
    return scene


def test_membrane_snapshots_and_movie(tmp_path: Path) -> None:
    result = granrs.simulate(field_scene(), progress=False)
    png = plots.field_snapshots(result, tmp_path / "snap.png", [5.0, 12.0, 20.0, 29.0])
    assert Image.open(png).format == "PNG"
    with Image.open(plots.field_movie(result, tmp_path / "field.gif", frames=3)) as image:
        assert image.format == "GIF" and image.n_frames == 3
    # a window keeps the grid points near the contact (10, 10); one with fewer than two is refused
    near = plots._Field(result, 4.0)
    assert near.x.min() >= 6.0 and near.x.max() <= 14.0 and near.w.shape[1:] == (near.x.size, near.y.size)
    with pytest.raises(ValueError, match="window"):
        plots.field_snapshots(result, tmp_path / "none.png", window=0.5)
    # one scale: the largest |w| of the snapshots shown, or a limit that saturates what is beyond it
    peak = float(result.field["w"].abs().max())
    assert near.scale(list(range(near.t.size)), None) == (pytest.approx(peak), "neither")
    assert near.scale(list(range(near.t.size)), peak / 2) == (peak / 2, "both")
    with pytest.raises(ValueError, match="limit"):
        near.scale([0], 0.0)


def test_response_run_snapshots(tmp_path: Path) -> None:
    # a response run keeps modes for its field only: the same table, drawn the same way
    result = granrs.simulate(field_scene("response"), progress=False)
    assert result.summary["boundary_kind"] == "response" and result.field is not None
    assert Image.open(plots.field_snapshots(result, tmp_path / "snap.png", panels=2)).format == "PNG"


def test_string_profiles(tmp_path: Path) -> None:
    result = granrs.simulate(string_scene(), progress=False)
    assert Image.open(plots.field_snapshots(result, tmp_path / "snap.png", panels=2)).format == "PNG"
    with Image.open(plots.field_movie(result, tmp_path / "s.gif", frames=2)) as image:
        assert image.n_frames == 2


def test_no_field_is_a_clear_error(tmp_path: Path) -> None:
    result = granrs.simulate(membrane_scene(), progress=False)
    with pytest.raises(ValueError, match="output.field"):
        plots.field_snapshots(result, tmp_path / "x.png")


def test_granrs_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    granrs.simulate(field_scene(), progress=False).write(tmp_path / "run")
    granrs.simulate(membrane_scene(), progress=False).write(tmp_path / "plain")
    run = str(tmp_path / "run")
    assert cli.main(["plot", run, "--field", "snapshots", "--times", "10,20", "--out", str(tmp_path / "s.png")]) == 0
    assert Image.open(tmp_path / "s.png").format == "PNG"
    assert cli.main(["plot", run, "--field", "movie", "--frames", "2"]) == 0
    with Image.open(tmp_path / "run" / "field.gif") as image:
        assert image.n_frames == 2
    assert cli.main(["plot", run, "--out", str(tmp_path / "figures")]) == 0
    assert (tmp_path / "figures" / "energy.png").is_file()
    capsys.readouterr()
    assert cli.main(["plot", str(tmp_path / "plain"), "--field", "movie"]) == 64
    assert "output.field=true" in capsys.readouterr().err
