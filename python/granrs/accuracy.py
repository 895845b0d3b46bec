"""A-posteriori accuracy check of one run, by what limits it:

- the step: the same scene at half the step (``adaptive``: a tolerance
  100x tighter); for a second-order scheme the first run's error is about
  4/3 of the change;
- the boundary: a modal boundary (or a response kernel summed from modes)
  again with twice the mode counts in each direction; the exact response
  kernel instead reports its own error estimate (no modes to refine).

Each summary figure's change under each refinement estimates its error."""

from __future__ import annotations

import math
from typing import Any

from ._core import SceneError
from .result import Result
from .scene import Scene

#: Summary figures whose change the check reports.
CHECKED = (
    "transmitted_fraction",
    "reflected_fraction",
    "interface_fraction",
    "energy_error",
    "breather_peak_fraction",
    "breather_mean_fraction",
    "breather_lifetime",
    "breather_frequency",
)


def _with(scene: Scene, change: dict[str, Any]) -> Scene:
    """``scene`` with ``change``; an accuracy preset left with nothing to
    choose once the change pins its choices is dropped (it chose nothing)."""
    try:
        return scene.with_values(change)
    except SceneError as err:
        if getattr(err, "key", None) != "solver.accuracy":
            raise
        data = scene.to_dict(defaults=False)
        data.get("solver", {}).pop("accuracy", None)
        return Scene.from_dict(data).with_values(change)


def refined_scene(scene: Scene, summary: dict[str, Any]) -> tuple[Scene, dict[str, Any]]:
    """The scene with a halved step (or tolerance / 100 for adaptive), and the
    settings that changed."""
    if summary["method"] == "adaptive":
        tol = summary.get("tolerance") or scene.get("solver.tolerance", 1e-8)
        change: dict[str, Any] = {"solver.tolerance": max(float(tol) / 100.0, 1e-13)}
    elif summary.get("extrapolation"):
        # the same preset's extrapolation from half the step
        change = {"solver.dt": summary["dt"] / 2.0, "solver.accuracy": scene.get("solver.accuracy", "balanced")}
    else:
        change = {"solver.dt": summary["dt"] / 2.0}
    return _with(scene, change), change


def refined_boundary(scene: Scene, summary: dict[str, Any]) -> tuple[Scene, dict[str, Any]] | None:
    """The scene with twice the mode counts of its boundary in each
    direction (None: no modes to refine - a wall, a free end, or the exact
    response kernel)."""
    counts = summary.get("mode_counts")
    if not counts:
        return None
    change: dict[str, Any] = {"boundary.modes": [2 * int(c) for c in counts]}
    data = scene.to_dict(defaults=False)
    data.get("boundary", {}).pop("omega_max", None)
    return _with(Scene.from_dict(data), change), change


def _differences(first: Result, second: Result) -> dict[str, float | None]:
    diffs: dict[str, float | None] = {}
    for key in CHECKED:
        a, b = first.summary.get(key), second.summary.get(key)
        ok = isinstance(a, (int, float)) and isinstance(b, (int, float)) and math.isfinite(a) and math.isfinite(b)
        diffs[key] = abs(float(b) - float(a)) if ok else None
    return diffs


def check_accuracy(scene: Scene, first: Result) -> dict[str, Any]:
    """Re-run the scene refined in its step and, separately, in its
    boundary; report |refined - first| of each figure under each."""
    from .solve import simulate

    out: dict[str, Any] = {}
    refined, change = refined_scene(scene, first.summary)
    second = simulate(refined, progress=False)
    out["step"] = {
        "refined": change,
        "refined_wall_seconds": second.summary.get("wall_seconds"),
        "difference": _differences(first, second),
        "refined_values": {k: second.summary.get(k) for k in CHECKED},
    }
    boundary = refined_boundary(scene, first.summary)
    if boundary is not None:
        third = simulate(boundary[0], progress=False)
        out["boundary"] = {
            "refined": boundary[1],
            "refined_wall_seconds": third.summary.get("wall_seconds"),
            "difference": _differences(first, third),
            "refined_values": {k: third.summary.get(k) for k in CHECKED},
        }
    elif first.summary.get("kernel_error") is not None:
        out["boundary"] = {"kernel_error": first.summary["kernel_error"]}
    # the step refinement under its old names, for readers of earlier checks
    out.update(out["step"])
    return out
