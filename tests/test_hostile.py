"""The Python side of the second hostile pass: fractions that stay the
core's, scene files and --out names that are refused with the right exit
code, and a streamed run that does not read its field back."""

from __future__ import annotations

import copy

import pytest

import granrs
from granrs import cli
from scenes import membrane_scene

PRECOMPRESSED_STRING = {
    "units": "scaled",
    "t_end": 40.0,
    "boundary": {"kind": "string", "size": [100.0], "density": 1.0, "tension": 1.0, "modes": [400], "load": "point"},
    "chains": [
        {"kind": "dimer", "granules": 10, "mass_ratio": 0.5, "velocity": 1.0, "precompression": 0.1, "at": [30.0]}
    ],
    "solver": {"method": "iterative", "dt": 0.01},
}


@pytest.mark.parametrize("energy", [True, False])
def test_precompressed_fractions_are_the_cores(energy: bool) -> None:
    # docs/model.md, Precompression: the fractions share out the energy above
    # the static state, so they add up to 1 to the energy error whether or
    # not the energy table (which holds the physical totals) is recorded;
    # with it, the summary read 1.018 + 0.325
    scene = copy.deepcopy(PRECOMPRESSED_STRING)
    scene["output"] = {"energy": energy}
    summary = granrs.simulate(granrs.Scene(scene)).summary
    total = summary["transmitted_fraction"] + summary["reflected_fraction"] + summary["interface_fraction"]
    assert abs(total - 1.0) <= 2 * summary["energy_error"] + 1e-9
    assert 0.5 < summary["transmitted_fraction"] < 0.9
    # the energy table still holds the totals, static part included
    if energy:
        res = granrs.simulate(granrs.Scene(scene))
        last = res.energy.row(-1, named=True)
        assert last["boundary"] / summary["e_in"] > 1.0


@pytest.mark.parametrize("data", [b"\xff units = 'scaled'\n", "t_end = 1.0 # caf\xe9\n".encode("latin-1")])
def test_a_scene_file_that_is_not_utf8_is_refused(tmp_path, capsys, data: bytes) -> None:
    path = tmp_path / "scene.toml"
    path.write_bytes(data)
    assert cli.main(["info", str(path)]) == cli.EXIT_REFUSED
    assert "not UTF-8" in capsys.readouterr().err
    with pytest.raises(granrs.SceneError, match="not UTF-8"):
        granrs.Scene.from_toml(path)


@pytest.mark.parametrize("out", ["/", "out\udcff"])
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_unusable_out_is_a_usage_error(tmp_path, monkeypatch, capsys, out: str, command: str) -> None:
    monkeypatch.chdir(tmp_path)
    argv = ["run", "--out", out] if command == "run" else ["sweep", "reference", "--set", "chains.0.velocity=1,2"]
    if command == "sweep":
        argv += ["--out", out]
    assert cli.main(argv) == cli.EXIT_USAGE
    assert "--out" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_streamed_run_keeps_its_field_without_reading_it_back(tmp_path) -> None:
    scene = membrane_scene()
    scene["output"] = {"field": True, "field_grid": [16, 16], "field_every": 50}
    res = granrs.simulate(granrs.Scene(scene), out=tmp_path / "run")
    back = granrs.load(tmp_path / "run")
    assert back.field.height == res.field.height > 0
    assert back.summary["transmitted_fraction"] == res.summary["transmitted_fraction"]


PROBE = """
import resource, sys
import granrs
scene = granrs.Scene({"t_end": 3.0, "boundary": {"kind": "wall"},
    "chains": [{"kind": "homogeneous", "granules": 10_000_000, "velocity": 1.0}],
    "solver": {"method": "adaptive"}, "output": {"interface": False, "energy": False}})
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[1]), int(sys.argv[1])))
try:
    granrs.simulate(scene)
except granrs.RunError as err:
    print("RunError", err.reason)
"""


def test_a_plan_the_address_space_cannot_hold_stops_cleanly(tmp_path) -> None:
    # 10^7 granules under adaptive plan 3.4 GB, under the default 4 GB
    # output.max_memory; with 2 GB of address space the run used to abort
    # (SIGABRT) while building its state
    import subprocess
    import sys

    script = tmp_path / "probe.py"
    script.write_text(PROBE)
    done = subprocess.run([sys.executable, str(script), str(2 << 30)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "RunError memory"
