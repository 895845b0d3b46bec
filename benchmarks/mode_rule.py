"""The plate and string presets' mode rule (issue 21, item 2): each preset
against the same preset at twice its mode counts in each direction and
against the mode limit, and the limit count by count.

    python benchmarks/mode_rule.py                        # SI plate: fast, balanced, both doubled, the limit (~1 min idle)
    python benchmarks/mode_rule.py --presets reference --limit 0.84173532   # the reference preset (~6 min)
    python benchmarks/mode_rule.py --convergence          # the SI plate's limit count by count (~3 min)
    python benchmarks/mode_rule.py --convergence --scene plate    # the scaled plate (~30 s)
    python benchmarks/mode_rule.py --convergence --scene string   # the scaled string (~30 s)

Scenes:

  si-plate  examples/si_plate.toml: a steel dimer (10 granules, radius 5 /
            4 mm, V0 = 0.5 m/s) on a 0.3 m aluminium plate (2 mm: rho h =
            5.4 kg/m^2, D = 52.4 N m, foundation 1e6 N/m^3), t_end = 2 ms;
            on modes (its exact kernel needs more edge images than it
            builds). Limit: the balanced preset at counts [2000, 2000]
            (4e6, the most a scene may ask: iterative extrapolated from
            Tc/150 and Tc/300), the first row of the default run.
  plate     presets_truth.py's plate on its 400 x 400 modal plate (D = 0.1,
            rho h = 0.1, foundation 0.001, disk a = 2, t_end 70); limit
            0.53320017 (presets_truth.py, the unbounded response path).
  string    presets_truth.py's string (density 0.1, tension 0.1, foundation
            0.001, point load, t_end 150, length 400); limit 0.42066537
            (presets_truth.py --scene string, its extrapolated response runs).

--convergence: at each count m the iterative scheme at Tc/400 and Tc/800,
extrapolated (Richardson, second order); the share of the boundary
contact's compliance the counts leave out (the summary's mode_residual,
what the rule bounds); the error of the extrapolation against the limit
and its ratio to that share. On the SI plate also splitting4 at the
balanced step Tc/200, whose mollifier takes the modes above w ~ 2/dt out
of the contact (its fraction stops moving with m). Each run is one
``granrs.simulate()`` call, timed by its summary's wall_seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

import granrs

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import presets_truth  # noqa: E402

LIMITS = {"plate": 0.53320017, "string": 0.42066537}
COUNTS = {
    "si-plate": (64, 128, 256, 512, 1024, 1448, 2000),
    "plate": (128, 181, 256, 362, 496, 700, 1000),
    "string": (1024, 4096, 16384, 65536),
}
LIMIT_COUNTS = 2000


def scene(name: str, preset: str | None, counts: int | None = None, **solver) -> dict:
    if name == "si-plate":
        s = tomllib.loads((ROOT / "examples" / "si_plate.toml").read_text())
        s["boundary"]["representation"] = "modes"
    else:
        s = presets_truth.modal(presets_truth.base_scene(name), name)
    s = json.loads(json.dumps(s))
    if counts:
        s["boundary"]["modes"] = [counts] * (1 if name == "string" else 2)
    s["solver"] = ({"accuracy": preset} if preset else {}) | solver
    s["output"] = {"every": 100, "interface": False}
    return s


def run(s: dict) -> dict:
    return granrs.simulate(s, progress=False).summary


def row(label: str, s: dict, limit: float | None) -> dict:
    r = run(s)
    x = r["transmitted_fraction"]
    err = "-" if limit is None else f"{abs(x - limit):.1e}"
    est = r.get("transmitted_fraction_error")
    print(
        f"| {label} | {r['mode_counts']} ({r['modes']} modes) | {r['method']}"
        f"{' extrapolated' if r.get('extrapolation') else ''} | {r['dt']:.4g} | {x:.8f} | {err} | "
        f"{'-' if est is None else format(est, '.1e')} | {r['energy_error']:.1e} | {r['wall_seconds']:.3f} s |",
        flush=True,
    )
    return r


def convergence(name: str, limit: float) -> None:
    tc = granrs.Scene(scene(name, "balanced", COUNTS[name][0])).info()["contact_time"]
    print(
        "| m | modes | share left out | iterative Tc/400 | Tc/800 | extrapolated | error | error / share | splitting4 Tc/200 |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for m in COUNTS[name]:
        a, b = (run(scene(name, None, m, method="iterative", dt=tc / n)) for n in (400, 800))
        x, y = a["transmitted_fraction"], b["transmitted_fraction"]
        z = y + (y - x) / 3
        share = a["mode_residual"]
        sp = "-"
        if name == "si-plate" and m <= 1024:
            sp = f"{run(scene(name, None, m, method='splitting4', dt=tc / 200))['transmitted_fraction']:.8f}"
        print(
            f"| {m} | {a['modes']} | {share:.2e} | {x:.8f} | {y:.8f} | {z:.8f} | {abs(z - limit):.1e} | "
            f"{abs(z - limit) / share:.2f} | {sp} |",
            flush=True,
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", choices=sorted(COUNTS), default="si-plate")
    ap.add_argument("--presets", default="fast,balanced", help="the presets to run, comma-separated")
    ap.add_argument("--once", action="store_true", help="no runs at twice the counts")
    ap.add_argument("--convergence", action="store_true", help="the mode limit count by count")
    ap.add_argument("--limit", type=float, help="the SI plate's limit, if known (skips its run)")
    args = ap.parse_args()
    name = args.scene
    limit = LIMITS.get(name) or args.limit
    if limit is None or not args.convergence:
        print("| run | counts | method | dt | transmitted fraction | error | its estimate | energy error | time |")
        print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    if limit is None:
        limit = row("limit: balanced at the count limit", scene(name, "balanced", LIMIT_COUNTS), None)[
            "transmitted_fraction"
        ]
    if args.convergence:
        convergence(name, limit)
        return
    for preset in args.presets.split(","):
        try:
            r = row(preset, scene(name, preset), limit)
        except granrs.SceneError as e:
            print(f"| {preset} | refused: {e} |", flush=True)
            continue
        twice = [2 * c for c in r["mode_counts"]]
        total = 1
        for c in twice:
            total *= c
        if total <= 4_000_000 and not args.once:
            d = row(f"{preset}, twice the counts", scene(name, preset, twice[0]), limit)
            print(f"| | change at twice the counts: {abs(d['transmitted_fraction'] - r['transmitted_fraction']):.1e} |")


if __name__ == "__main__":
    main()
