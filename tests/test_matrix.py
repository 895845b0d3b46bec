"""The feature x method x representation matrix (docs/numerics.md, The
feature matrix): every cell either runs, with a finite energy error below a
bound (the energy balance total + dissipated - E0 - work, or conservation),
or is refused with a SceneError naming the key the table gives - and the
table in docs/numerics.md is the one these runs produce, so it stays true.

Small scenes: a dimer of 4 on a 20 x 20 membrane (8 x 8 modes, or its exact
response kernel) to t = 4; all 162 cells in a few seconds."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import pytest

import granrs

DOCS = Path(__file__).resolve().parents[1] / "docs" / "numerics.md"

# the bound on a running cell's relative energy error (balance or
# conservation). The largest is 1.9e-2: restitution under the reference
# preset on a response boundary, which runs `iterative` at that preset's
# step, 10 per fastest contact (the Hunt-Crossley fix-up is second order)
ENERGY_BOUND = 5e-2

FEATURES = [
    "plain",
    "restitution",
    "pulse",
    "precompression",
    "damping_ratio",
    "foundation_damping",
    "rayleigh",
    "field",
    "two chains",
]
METHODS = ["iterative", "splitting", "splitting4", "graded4", "graded6", "adaptive"]
PRESETS = ["fast", "balanced", "reference"]
SOLVERS = METHODS + PRESETS
REPRESENTATIONS = ["modes", "response"]


def base(representation: str) -> dict[str, Any]:
    boundary: dict[str, Any] = {
        "kind": "membrane",
        "size": [20.0, 20.0],
        "density": 1.0,
        "tension": 1.0,
        "load": "disk",
        "patch_radius": 0.5,
    }
    if representation == "modes":
        boundary["modes"] = [8, 8]
    else:
        boundary["representation"] = "response"
    return {
        "units": "scaled",
        "t_end": 4.0,
        "boundary": boundary,
        "chains": [
            {
                "kind": "dimer",
                "granules": 4,
                "mass_ratio": 0.5,
                "at": [10.0, 10.0],
                "velocity": 1.0,
            }
        ],
        "solver": {},
        "output": {"every": 10},
    }


def cell_scene(feature: str, solver: str, representation: str) -> dict[str, Any]:
    s = base(representation)
    chain, boundary = s["chains"][0], s["boundary"]
    if feature == "restitution":
        chain.update(restitution=0.8, restitution_speed=1.0)
    elif feature == "pulse":
        chain.update(velocity=0.0, pulse={"amplitude": 0.5, "duration": 2.0})
    elif feature == "precompression":
        chain["precompression"] = 0.05
    elif feature == "damping_ratio":
        boundary["damping_ratio"] = 0.05
    elif feature == "foundation_damping":
        boundary["foundation_damping"] = 0.02
    elif feature == "rayleigh":
        boundary["rayleigh"] = [0.01, 0.01]
    elif feature == "field":
        s["output"].update(field=True, field_grid=[8, 8], field_every=20)
    elif feature == "two chains":
        second = copy.deepcopy(chain)
        second.update(at=[6.0, 10.0], velocity=0.0)
        s["chains"].append(second)
    if solver in PRESETS:
        s["solver"]["accuracy"] = solver
    else:
        s["solver"]["method"] = solver
        if solver != "adaptive":
            s["solver"]["dt"] = 0.02
    return s


def run_cell(feature: str, solver: str, representation: str) -> tuple[str, str | float]:
    """("runs", energy error) or ("refused", the key)."""
    try:
        res = granrs.simulate(cell_scene(feature, solver, representation), progress=False)
    except granrs.SceneError as e:
        return "refused", e.key
    except granrs.RunError as e:
        return "run error", str(e)
    return "runs", float(res.summary["energy_error"])


def documented() -> dict[tuple[str, str, str], str]:
    """The table of docs/numerics.md: (feature, solver, representation) ->
    "runs" or the refusing key."""
    text = DOCS.read_text()
    start = text.index("<!-- matrix: begin -->")
    end = text.index("<!-- matrix: end -->")
    cells: dict[tuple[str, str, str], str] = {}
    representation = None
    header: list[str] = []
    for line in text[start:end].splitlines():
        m = re.match(r"^representation = `(\w+)`", line)
        if m:
            representation = m.group(1)
            header = []
            continue
        if not line.startswith("|") or set(line) <= set("|-: "):
            continue
        parts = [p.strip().strip("`") for p in line.strip().strip("|").split("|")]
        if not header:
            header = parts[1:]
            continue
        assert representation is not None
        for solver, value in zip(header, parts[1:], strict=True):
            cells[(parts[0], solver, representation)] = value
    return cells


CELLS = [(f, m, r) for r in REPRESENTATIONS for f in FEATURES for m in SOLVERS]


def test_the_documented_matrix_covers_every_cell() -> None:
    table = documented()
    assert sorted(table) == sorted(CELLS)
    assert set(table.values()) <= {"runs"} | {v for v in table.values() if "." in v}


@pytest.mark.parametrize("representation", REPRESENTATIONS)
def test_every_cell_runs_or_is_refused_as_documented(representation: str) -> None:
    table = documented()
    wrong = []
    for feature in FEATURES:
        for solver in SOLVERS:
            want = table[(feature, solver, representation)]
            got, detail = run_cell(feature, solver, representation)
            if want == "runs":
                ok = got == "runs" and math.isfinite(float(detail)) and float(detail) < ENERGY_BOUND
            else:
                ok = got == "refused" and detail == want
            if not ok:
                wrong.append(f"{feature} x {solver} x {representation}: documented {want}, got {got} {detail}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("feature", ["damping_ratio", "rayleigh"])
def test_a_response_boundary_takes_per_frequency_damping_through_the_modal_kernel(feature: str) -> None:
    # its kernel left open, the response sums it from the modes, which take
    # any damping: the chain moves as in the modal run of the same modes
    # (its reflected fraction to rounding), and the boundary's column holds
    # what it absorbed, the modal run's stored plus dissipated energy (the
    # latter a trapezoid sum, O(dt^2))
    s = cell_scene(feature, "iterative", "response")
    s["boundary"]["modes"] = [8, 8]
    s["t_end"] = 20.0
    res = granrs.simulate(s, progress=False).summary
    assert "summed from modes" in res["representation_choice"]
    modal = granrs.simulate({**cell_scene(feature, "iterative", "modes"), "t_end": 20.0}, progress=False).summary
    assert modal["representation_choice"] is None
    assert abs(res["reflected_fraction"] - modal["reflected_fraction"]) < 1e-12
    absorbed = modal["transmitted_fraction"] + modal["e_dissipated_boundary_end"] / modal["e_in"]
    assert abs(res["transmitted_fraction"] - absorbed) < 1e-7  # 4.4e-8 measured at dt 0.02
    assert abs(res["transmitted_fraction"] - modal["transmitted_fraction"]) > 1e-2  # the damping matters


def matrix_markdown() -> str:
    """The table as docs/numerics.md holds it, from the runs (print it with
    `python -c "import tests.test_matrix as t; print(t.matrix_markdown())"`)."""
    out = []
    for representation in REPRESENTATIONS:
        out.append(f"representation = `{representation}`\n")
        out.append("| feature | " + " | ".join(f"`{s}`" for s in SOLVERS) + " |")
        out.append("|---" * (len(SOLVERS) + 1) + "|")
        for feature in FEATURES:
            row = []
            for solver in SOLVERS:
                got, detail = run_cell(feature, solver, representation)
                row.append("runs" if got == "runs" else f"`{detail}`" if got == "refused" else f"ERROR {detail}")
            out.append(f"| {feature} | " + " | ".join(row) + " |")
        out.append("")
    return "\n".join(out)
