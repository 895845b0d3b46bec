"""The built-in scenes: each one runs, conserves energy, and is what
``granrs show`` prints and ``granrs scenes`` lists."""

from __future__ import annotations

import pytest

import granrs
from granrs import cli
from granrs.scene import builtin_descriptions

#: Long enough for the pulse to reach the boundary (t ~ 17-21) and the
#: impact to pass: what every scene is about, at a fifth of its length.
SHORT_T_END = 40.0

#: The scenes integrate with the iterative scheme at dt = 0.01; over the
#: full runs their energy errors are 1.4e-5 (elastic) to 1e-4 (damped).
ENERGY_ERROR = 5e-4


@pytest.mark.parametrize("name", sorted(granrs.builtin_scenes()))
def test_every_builtin_scene_runs_with_a_small_energy_error(name: str) -> None:
    scene = granrs.Scene.builtin(name)
    assert scene.name == name
    result = granrs.simulate(scene.with_values({"t_end": SHORT_T_END}), progress=False)
    summary = result.summary
    assert summary["energy_error"] < ENERGY_ERROR, summary["energy_error"]
    e_in = summary["e_in"]
    dissipated = (summary.get("e_dissipated_end") or 0.0) / e_in
    parts = summary["transmitted_fraction"] + summary["reflected_fraction"] + (summary["interface_fraction"] or 0.0)
    # E_in is somewhere at the end: in the boundary, the chains, their contacts, or lost
    assert parts + dissipated == pytest.approx(1.0, abs=10 * ENERGY_ERROR)
    if scene.get("chains.0.restitution", 1.0) < 1.0:
        assert dissipated > 0.1
    if scene.get("boundary.kind") == "wall":
        assert summary["transmitted_fraction"] == 0.0


def test_show_prints_exactly_the_scene_that_runs_and_scenes_lists_each(capsys: pytest.CaptureFixture[str]) -> None:
    texts = granrs.builtin_scenes()
    assert {"reference", "paper", "two_chains", "string", "plate", "wall", "precompressed", "damped_dimer"} <= set(
        texts
    )
    # the paper's discretisation, whatever the reference scene becomes
    paper = granrs.Scene.builtin("paper")
    assert (paper.get("solver.method"), paper.get("solver.dt"), paper.get("boundary.modes")) == (
        "iterative",
        0.01,
        [128, 128],
    )
    assert cli.main(["scenes"]) == 0
    listing = capsys.readouterr().out.splitlines()
    descriptions = builtin_descriptions()
    assert [line.split()[0] for line in listing] == list(texts)
    for line, (name, text) in zip(listing, descriptions.items()):
        assert text and line.split(None, 1)[1] == text, name
    for name in texts:
        assert cli.main(["show", name]) == 0
        shown = capsys.readouterr().out
        assert shown == texts[name]
        assert granrs.Scene.from_toml_str(shown) == granrs.Scene.builtin(name)
