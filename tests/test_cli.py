"""The ``granrs`` command line: subcommands, files written, exit codes.

Most tests run ``python -m granrs`` in a subprocess, as a user would; the
failed-run exit code and the --out checks that must come before any run
are checked in-process with the core's run patched.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import polars as pl
import pytest

import granrs
from granrs import cli

SMALL_SCENE = """\
units = "scaled"
t_end = 30.0
name = "small"

[boundary]
kind = "wall"

[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
heavy_mass = 1.0
stiffness = 1.0
boundary_stiffness = 1.0
velocity = 1.0

[solver]
method = "iterative"
dt = 0.01

[output]
every = 10
granules = true
"""


def granrs_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "granrs", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


@pytest.fixture()
def small_toml(tmp_path: Path) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(SMALL_SCENE)
    return path


def test_show_reference_prints_toml_that_parses() -> None:
    proc = granrs_cli("show", "reference")
    assert proc.returncode == 0, proc.stderr
    scene = tomllib.loads(proc.stdout)
    assert scene["chains"]
    assert granrs.Scene.from_toml_str(proc.stdout) == granrs.Scene.reference()


def test_scenes_lists_the_builtins() -> None:
    proc = granrs_cli("scenes")
    assert proc.returncode == 0, proc.stderr
    names = [line.split()[0] for line in proc.stdout.splitlines() if line.strip()]
    assert "reference" in names
    assert set(names) == set(granrs.builtin_scenes())


def test_show_unknown_name_exits_2() -> None:
    proc = granrs_cli("show", "no_such_scene")
    assert proc.returncode == 2
    assert "no_such_scene" in proc.stderr


def test_run_bad_scene_exits_2_naming_the_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL_SCENE.replace("heavy_mass = 1.0", "heavy_mass = -1.0"))
    proc = granrs_cli("run", str(bad), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2, proc.stderr
    assert "heavy_mass" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


def test_run_unknown_key_exits_2_naming_it(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL_SCENE.replace("velocity = 1.0", "velocity = 1.0\nspeed_of_light = 3.0"))
    proc = granrs_cli("run", str(bad), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert "speed_of_light" in proc.stderr


def test_run_unreadable_scene_exits_2(tmp_path: Path) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text("t_end = = 1\n[[chains]\n")
    proc = granrs_cli("run", str(broken), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert "TOML" in proc.stderr
    missing = granrs_cli("run", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "out"))
    assert missing.returncode == 2
    assert "missing.toml" in missing.stderr


def test_run_small_scene_writes_tables_summary_and_plots(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = granrs_cli("run", str(small_toml), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    for name in (
        "energy.parquet",
        "interface.parquet",
        "granules.parquet",
        "summary.json",
        "energy.png",
        "spacetime.png",
    ):
        assert (out / name).is_file(), name
    assert not (out / "field.parquet").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] > 0 and summary["e_in"] == pytest.approx(0.5)
    assert pl.read_parquet(out / "energy.parquet")["t"][-1] == pytest.approx(30.0)
    for word in ("transmitted", "reflected", "energy error", "modes", "steps", "wall time"):
        assert word in proc.stdout


def test_run_no_plots(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = granrs_cli("run", str(small_toml), "--out", str(out), "--no-plots", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (out / "summary.json").is_file()
    assert not list(out.glob("*.png"))
    assert proc.stdout == ""


def test_sweep_writes_one_row_per_point(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = granrs_cli("sweep", str(small_toml), "--set", "chains.0.mass_ratio=0.3:0.7:3", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    table = pl.read_parquet(out / "summary.parquet")
    assert table.height == 3
    assert table["chains.0.mass_ratio"].to_list() == pytest.approx([0.3, 0.5, 0.7])
    assert table["error"].null_count() == 3
    assert granrs.load(out).finished == [0, 1, 2]
    assert not (out / "tables").exists()
    # --tables keeps them, as one dataset a table
    out = tmp_path / "tables"
    args = ["--set", "chains.0.mass_ratio=0.3,0.5", "--out", str(out), "--tables", "energy", "-q"]
    assert granrs_cli("sweep", str(small_toml), *args).returncode == 0
    assert granrs.load(out).tables("energy")["point"].unique().sort().to_list() == [0, 1]


def test_sweep_over_the_boundary_kind_drops_what_a_kind_does_not_take(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = granrs_cli(
        "sweep", "reference", "--set", "boundary.kind=membrane,wall", "--set", "t_end=2", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    notes = [line for line in proc.stdout.splitlines() if line.startswith("note: boundary.kind=wall does not take")]
    assert len(notes) == 1 and "boundary.size" in notes[0] and "chains.0.at" in notes[0]
    table = pl.read_parquet(out / "summary.parquet")
    assert table["status"].to_list() == ["ok", "ok"]
    assert table["dropped"][0] is None and "chains.0.at" in table["dropped"][1]


def test_a_value_refused_at_every_point_refuses_the_sweep_up_front(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = granrs_cli(
        "sweep", str(small_toml), "--set", "chains.0.mass_ratio=0.5,-2", "--set", "output.every=5,10", "--out", str(out)
    )
    assert proc.returncode == 2, proc.stderr
    # named once, however many points it spoils; nothing ran, nothing written
    assert proc.stderr.count("must be") == 1 and "chains.0.mass_ratio" in proc.stderr
    assert not out.exists()


def test_a_misspelt_sweep_key_is_refused_once_before_any_point_runs(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = granrs_cli("sweep", str(small_toml), "--set", "chains.0.mass_ration=0.1:1:10", "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("unknown field `mass_ration`") == 1
    assert not out.exists()


def test_a_sweep_with_some_failed_points_exits_3(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = granrs_cli(
        "sweep",
        str(small_toml),
        "--set",
        "solver.max_energy_error=0.1,1e-14",
        "--set",
        "output.every=5,10",
        "--out",
        str(out),
    )
    assert proc.returncode == 3, proc.stderr
    table = pl.read_parquet(out / "summary.parquet")
    assert table["output.every"].to_list() == [5, 10, 5, 10]
    assert [e is None for e in table["error"].to_list()] == [True, True, False, False]
    assert proc.stderr.count("max_energy_error") == 2  # one line per failed point
    # every point failed: a failed run
    every = granrs_cli(
        "sweep", str(small_toml), "--set", "solver.max_energy_error=1e-14,1e-15", "--out", str(tmp_path / "s")
    )
    assert every.returncode == 1, every.stderr


def test_sweep_of_only_refused_points_exits_2(small_toml: Path, tmp_path: Path) -> None:
    proc = granrs_cli("sweep", str(small_toml), "--set", "chains.0.mass_ratio=-1,-2", "--out", str(tmp_path / "s"))
    assert proc.returncode == 2
    assert "mass_ratio" in proc.stderr


def test_sweep_malformed_set_exits_2(small_toml: Path, tmp_path: Path) -> None:
    proc = granrs_cli("sweep", str(small_toml), "--set", "chains.0.mass_ratio=0.1:1.0:x", "--out", str(tmp_path))
    assert proc.returncode == 2
    assert "chains.0.mass_ratio" in proc.stderr


def test_sweep_into_a_run_folder_is_a_usage_error(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert granrs_cli("run", str(small_toml), "--out", str(out), "-q", "--no-plots").returncode == 0
    proc = granrs_cli("sweep", str(small_toml), "--set", "chains.0.velocity=1,2", "--out", str(out))
    assert proc.returncode == 64 and "not of a sweep" in proc.stderr


def test_parse_set() -> None:
    assert cli.parse_set("a.b=0:1:3") == ("a.b", [0.0, 0.5, 1.0])
    assert cli.parse_set("a=1,2.5,true,disk") == ("a", [1, 2.5, True, "disk"])
    assert cli.parse_set("a=7") == ("a", [7])
    assert cli.parse_set("a='x,y:z',\"w\"") == ("a", ["x,y:z", "w"])
    assert cli.parse_assignment("boundary.kind=wall") == ("boundary.kind", "wall")
    # list-valued keys take bracketed lists, one per value
    assert cli.parse_assignment("boundary.modes=[64,64]") == ("boundary.modes", [64, 64])
    assert cli.parse_set("boundary.modes=[64,64],[128, 128]") == ("boundary.modes", [[64, 64], [128, 128]])
    assert cli.parse_assignment("chains.0.force_table=[[0,1],[0.5,0]]") == (
        "chains.0.force_table",
        [[0, 1], [0.5, 0]],
    )
    assert cli.parse_assignment("a=[]") == ("a", [])
    for spec in ("k=[1,2", "k=1,2]", "k=[1,2]x"):
        with pytest.raises(cli._Refused, match="k"):
            cli.parse_set(spec)
    # a colon outside quotes is a range or a refusal, never a string
    for spec in ("k=0.3:1", "k=0.3:1:2:4", "k=1,0.3:1", "k=1:2:3,4", "k='open", "k=0:1:0", "k=0:1:10000000"):
        with pytest.raises(cli._Refused, match="k"):
            cli.parse_set(spec)
    for spec in ("k=1,2", "k=0:1:3"):
        with pytest.raises(cli._Refused, match="one value"):
            cli.parse_assignment(spec)


def test_version() -> None:
    proc = granrs_cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"granrs {granrs.__version__}"


def test_usage_errors_exit_64() -> None:
    for args in ([], ["frobnicate"], ["run", "--bogus"], ["sweep", "--workers", "x", "reference"]):
        proc = granrs_cli(*args)
        assert proc.returncode == 64, (args, proc.stderr)
        assert "usage:" in proc.stderr


def test_every_subcommand_and_argument_has_help() -> None:
    parser = cli.build_parser()
    [sub] = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(sub.choices) == {"run", "sweep", "scenes", "show", "info", "plot"}
    for name, command in sub.choices.items():
        assert command.description, name
        for action in command._actions:
            assert action.help, (name, action.dest)
        proc = granrs_cli(name, "--help")
        assert proc.returncode == 0 and "exit codes" in proc.stdout, name


def test_numbers_print_with_six_significant_digits() -> None:
    import re

    proc = granrs_cli("info", "reference")
    assert proc.returncode == 0, proc.stderr
    for token in re.findall(r"[-+]?\d[\d.]*(?:e[-+]?\d+)?", proc.stdout):
        digits = token.split("e")[0].replace(".", "").replace("-", "").lstrip("0")
        assert len(digits) <= 6 or "." not in token, token


def test_run_set_changes_the_scene(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = granrs_cli(
        "run",
        str(small_toml),
        "--set",
        "chains.0.velocity=2",
        "--set",
        "output.granules=false",
        "--out",
        str(out),
        "-q",
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["e_in"] == pytest.approx(2.0)
    assert not (out / "granules.parquet").exists()
    assert granrs.Scene.from_toml(out / "scene.toml").get("chains.0.velocity") == 2.0
    bad = granrs_cli("run", str(small_toml), "--set", "chains.0.velocty=2", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2 and "chains.0.velocty" in bad.stderr
    assert not (tmp_path / "bad").exists()


def test_a_non_empty_out_is_kept_unless_overwrite(small_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert granrs_cli("run", str(small_toml), "--out", str(out), "-q", "--no-plots").returncode == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = granrs_cli("run", str(small_toml), "--set", "chains.0.velocity=2", "--out", str(out), "-q")
    assert again.returncode == 64 and "--overwrite" in again.stderr
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    replaced = granrs_cli(
        "run", str(small_toml), "--set", "chains.0.velocity=2", "--out", str(out), "-q", "--overwrite"
    )
    assert replaced.returncode == 0, replaced.stderr
    assert json.loads((out / "summary.json").read_text())["e_in"] == pytest.approx(2.0)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_an_unwritable_out_is_refused_before_the_run(
    small_toml: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    ran: list[str] = []
    monkeypatch.setattr(granrs.solve._core, "simulate", lambda *a, **k: ran.append("ran"))
    (tmp_path / "file").write_text("")
    assert cli.main(["run", str(small_toml), "--out", str(tmp_path / "file" / "run")]) == 64
    assert (
        cli.main(["sweep", str(small_toml), "--set", "chains.0.velocity=1,2", "--out", str(tmp_path / "file" / "s")])
        == 64
    )
    assert ran == []
    assert capsys.readouterr().err.count("cannot write there") == 2


def test_failed_run_exits_1_naming_the_bound(small_toml: Path, tmp_path: Path) -> None:
    failing = tmp_path / "failing.toml"
    failing.write_text(SMALL_SCENE.replace("dt = 0.01", "dt = 0.01\nmax_energy_error = 1e-14"))
    proc = granrs_cli("run", str(failing), "--out", str(tmp_path / "out"))
    assert proc.returncode == 1, proc.stderr
    assert "max_energy_error" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_failed_run_exits_1_in_process(
    small_toml: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def failing(scene_json: str, *args: object) -> None:
        raise granrs.RunError("relative energy error 1.0e+00 exceeded solver.max_energy_error")

    monkeypatch.setattr(granrs.solve._core, "start_run", failing)
    code = cli.main(["run", str(small_toml), "--out", str(tmp_path / "out")])
    assert code == 1
    assert "max_energy_error" in capsys.readouterr().err


def test_run_without_scene_uses_reference_in_process(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    seen: list[str] = []
    real = granrs.solve._core.start_run

    def spy(scene_json: str, *args: object):  # type: ignore[no-untyped-def]
        seen.append(scene_json)
        small = granrs.Scene.from_toml_str(SMALL_SCENE)
        return real(small.to_json(), *args)

    monkeypatch.setattr(granrs.solve._core, "start_run", spy)
    assert cli.main(["run", "--out", str(tmp_path / "out"), "--quiet", "--no-plots"]) == 0
    assert granrs.Scene.from_json(seen[0]) == granrs.Scene.reference()


def test_run_check_accuracy_reports_the_change(small_toml: Path, tmp_path: Path) -> None:
    """--check-accuracy re-runs at half the step: a second-order scheme's
    energy error falls ~4x, and the change of each figure is recorded."""
    out = tmp_path / "acc"
    proc = granrs_cli("run", str(small_toml), "--out", str(out), "--no-plots", "--check-accuracy")
    assert proc.returncode == 0, proc.stderr
    assert "accuracy check" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    check = summary["accuracy_check"]
    assert check["refined"]["solver.dt"] == pytest.approx(0.005)
    ratio = summary["energy_error"] / check["refined_values"]["energy_error"]
    assert 3.0 < ratio < 5.0
    assert check["difference"]["reflected_fraction"] < 1e-3


def test_interrupt_stops_a_run_cleanly(tmp_path: Path) -> None:
    """Ctrl-C (SIGINT) during a long run: exit code 130, no traceback, no
    partial tables written."""
    import signal
    import time

    scene = SMALL_SCENE.replace("t_end = 30.0", "t_end = 1e6").replace("granules = true", "granules = false")
    path = tmp_path / "long.toml"
    path.write_text(scene)
    out = tmp_path / "long"
    proc = subprocess.Popen(
        [sys.executable, "-m", "granrs", "run", str(path), "--out", str(out), "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("the run did not stop on SIGINT")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
