"""What a Result says it is, in a terminal (repr) and in Jupyter (HTML)."""

from __future__ import annotations

from pathlib import Path

import granrs
from granrs.folder import ResultFolder
from scenes import membrane_scene


def test_result_repr_says_what_it_is(tmp_path: Path) -> None:
    result = granrs.simulate(membrane_scene(granules=True), progress=False)
    text = repr(result)
    summary = result.summary
    assert text.startswith("granrs.Result 'small'")
    for part in (
        "membrane, 1 chain",
        "method iterative, dt 0.01",
        f"transmitted {summary['transmitted_fraction']:.4g}",
        f"reflected {summary['reflected_fraction']:.4g}",
        "interface ",
        f"energy_error {summary['energy_error']:.4g}",
        "flux_error ",
        f"energy ({result.energy.height} x {result.energy.width})",
        f"granules ({result.granules.height} x 6)",
    ):
        assert part in text, (part, text)
    html = result._repr_html_()
    assert html.startswith("<div>") and "<table>" in html and "energy_error" in html
    assert "&#x27;small&#x27;" in html  # escaped, as every text in it

    # read back: the same, plus where it lives - with the tables not read for it
    back = granrs.load(result.write(tmp_path / "run"))
    shown = repr(back)
    assert back._frames == {}
    assert shown.splitlines()[:-1] == text.splitlines()
    assert shown.splitlines()[-1].split() == ["folder", str(back.path)]


def test_error_estimates_stand_beside_their_fractions() -> None:
    # what a run that estimates its own error (an extrapolating preset) reports
    ran = granrs.simulate(membrane_scene(), progress=False)
    stats = {**ran.stats, "transmitted_fraction_error": 2.5e-7, "extrapolation": "richardson", "dt_fine": 0.005}
    text = repr(granrs.Result(ran.tables, stats, ran.scene))
    assert f"transmitted {ran.summary['transmitted_fraction']:.4g} +- 2.5e-07" in text
    assert "dt 0.01 and 0.005, extrapolated (richardson)" in text
    assert "transmitted_fraction_error" not in text


def test_accuracy_check_and_dissipation_are_shown() -> None:
    scene = membrane_scene()
    scene["chains"][0].update(restitution=0.9, restitution_speed=1.0)
    result = granrs.simulate(scene, progress=False)
    result.annotate("accuracy_check", {"step": {"difference": {"transmitted_fraction": 1.5e-6}}})
    text = repr(result)
    assert "dissipated " in text
    assert "step: transmitted changes by 1.5e-06" in text


def test_result_folder_repr(tmp_path: Path) -> None:
    folder = ResultFolder(tmp_path / "out")
    assert "new" in repr(folder) and str(tmp_path / "out") in repr(folder)
    with folder:
        folder.write_text("note.txt", "x")
        assert "open, writing in ." in repr(folder)
    assert "committed" in repr(folder)
