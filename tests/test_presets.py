"""The presets on the exact boundary (docs/numerics.md, Accuracy presets).

Errors are against the reference scene's untruncated limit 0.37741115132
(+- 3e-12): the response path's own dt -> 0 limit (Richardson on iterative
runs down to dt = 3.9e-5, docs/numerics.md, Extrapolated runs)."""

from __future__ import annotations

import copy
import tomllib

import pytest

import granrs

LIMIT = 0.37741115132


def reference(**solver: object) -> dict:
    scene = tomllib.loads(granrs.builtin_scenes()["reference"])
    scene["output"] = {"every": 100, "energy": True, "interface": False, "granules": False}
    scene["solver"] = dict(solver)
    return scene


@pytest.mark.parametrize(
    ("preset", "bound", "energy"), [("fast", 1e-4, 1e-3), ("balanced", 1e-7, 1e-6), ("reference", 1e-10, 1e-10)]
)
def test_presets_reach_their_errors_on_the_exact_boundary(preset: str, bound: float, energy: float) -> None:
    s = granrs.simulate(reference(accuracy=preset), progress=False).summary
    assert s["boundary_kind"] == "response" and s["modes"] == 0
    assert abs(s["transmitted_fraction"] - LIMIT) < bound, s["transmitted_fraction"]
    assert s["energy_error"] < energy
    if preset == "fast":
        assert s.get("extrapolation") is None
    else:
        # the run states its own error, and it is of the size it says
        assert s["extrapolation"] == "richardson"
        est = s["transmitted_fraction_error"]
        assert 0 < est < bound
        assert s["dt_fine"] == pytest.approx(s["dt"] / 2)


def test_the_built_in_reference_scene_is_converged_and_quiet() -> None:
    s = granrs.simulate(granrs.Scene.reference(), progress=False).summary
    assert abs(s["transmitted_fraction"] - LIMIT) < 1e-6
    assert s["warnings"] == []
    assert "no mode truncation" in s["representation_choice"]


def test_the_paper_scene_keeps_the_papers_discretisation() -> None:
    scene = tomllib.loads(granrs.builtin_scenes()["paper"])
    assert scene["solver"] == {"method": "iterative", "dt": 0.01}
    assert scene["boundary"]["modes"] == [128, 128]


def test_presets_choose_what_the_scene_allows() -> None:
    base = reference()
    base["t_end"] = 20.0

    def info(change) -> dict:
        s = copy.deepcopy(base)
        change(s)
        return granrs.Scene(s).info()

    # a precompression: the response path starts from its static deflection
    assert info(lambda s: s["chains"][0].update(precompression=0.01))["boundary_kind"] == "response"
    # a damping ratio per mode, which the exact kernel cannot take: modes,
    # with a method that takes it, and the reason
    i = info(lambda s: s["boundary"].update(damping_ratio=0.01))
    assert (i["boundary_kind"], i["method"]) == ("modal", "splitting")
    assert "boundary.damping_ratio" in i["representation_choice"]
    # a uniform foundation damping the exact kernel takes
    assert info(lambda s: s["boundary"].update(foundation_damping=0.001))["boundary_kind"] == "response"
    # a method or a mode count given: the modes, as before
    assert info(lambda s: s["solver"].update(method="splitting4"))["boundary_kind"] == "modal"
    assert info(lambda s: s["boundary"].update(modes=[32, 32]))["boundary_kind"] == "modal"
    # overlapping load patches: the exact kernel refuses them at compile time
    two = lambda s: s["chains"].append({**copy.deepcopy(s["chains"][0]), "at": [103.0, 100.0]})  # noqa: E731
    i = info(two)
    assert i["boundary_kind"] == "modal" and "chains.1.at" in i["representation_choice"]


def test_unbounded_alone_implies_the_response_path() -> None:
    s = reference(method="iterative", dt=0.02)
    s["t_end"] = 10.0
    s["boundary"] = {
        "kind": "plate",
        "unbounded": True,
        "density": 0.1,
        "bending_stiffness": 0.1,
        "foundation": 0.001,
        "load": "disk",
        "patch_radius": 2.0,
    }
    s["chains"][0]["at"] = [0.0, 0.0]
    assert granrs.Scene(s).info()["boundary_kind"] == "response"
