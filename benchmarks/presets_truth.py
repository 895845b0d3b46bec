"""The presets and methods against the untruncated answer (issue 17, item 5).

    python benchmarks/presets_truth.py            # every scene and run (~5 min idle)
    python benchmarks/presets_truth.py --quick    # the reference scene only
    python benchmarks/presets_truth.py --scene plate --presets   # one scene, its presets only

Each run is one ``granrs.simulate()`` call in a fresh process (the response
kernel cache starts empty, so its time is in the figure), timed around the
call; each is run ``--repeat`` times (default 3), the runs of a scene taking
turns, and the best time is given (a single sample on this shared machine
put the same build's `balanced` at 1.25x to 1.84x the paper-way run).
Errors are |transmitted fraction - its untruncated limit|:

  reference  the built-in reference scene (dimer, 200 x 200 membrane, t_end
             150); limit 0.37741115132 +- 3e-12: Richardson on the response
             path (iterative, dt = 0.04 / 2^k down to 3.9e-5, the pairs'
             extrapolations agree to 3e-12 below dt = 3e-4).
  plate      the same chain on an unbounded plate (D = 0.1, rho h = 0.1,
             foundation 0.001, disk a = 2, t_end 70); limit 0.53320017
             (Richardson over the response path at dt 0.01 ... 0.00125).
             Its modal runs are on a 400 x 400 plate (edges out of reach by
             t_end).
  string     the chain on a string (density 0.1, tension 0.1, foundation
             0.001, point load, t_end 150, length 400); limit from this
             script's `--limit string` (extrapolated response runs).

"the paper-way run" is the reference scene as the paper integrates it
(iterative, dt = 0.01, 128 x 128 modes), timed in the same run of this
script: the ratios in the last column are against it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LIMITS = {"reference": 0.37741115132, "plate": 0.53320017, "string": None}

CHILD = """
import json, sys, time, granrs
scene = json.loads(sys.argv[1])
t0 = time.perf_counter()
r = granrs.simulate(scene, progress=False)
el = time.perf_counter() - t0
s = r.summary
print(json.dumps({k: s.get(k) for k in (
    "transmitted_fraction", "transmitted_fraction_error", "energy_error", "method", "dt", "steps",
    "boundary_kind", "extrapolation", "modes", "kernel_seconds", "wall_seconds")} | {"call_seconds": el}))
"""


def base_scene(name: str) -> dict:
    import granrs

    scene = tomllib.loads(granrs.builtin_scenes()["reference"])
    scene["output"] = {"every": 100, "energy": True, "interface": False, "granules": False}
    scene["solver"] = {}
    chain = scene["chains"][0]
    if name == "plate":
        scene["t_end"] = 70.0
        scene["boundary"] = {
            "kind": "plate",
            "unbounded": True,
            "density": 0.1,
            "bending_stiffness": 0.1,
            "foundation": 0.001,
            "load": "disk",
            "patch_radius": 2.0,
        }
        chain["at"] = [0.0, 0.0]
    elif name == "string":
        scene["boundary"] = {
            "kind": "string",
            "size": [400.0],
            "density": 0.1,
            "tension": 0.1,
            "foundation": 0.001,
            "load": "point",
        }
        chain["at"] = [200.0]
    return scene


def modal(scene: dict, name: str) -> dict:
    out = json.loads(json.dumps(scene))
    b = out["boundary"]
    b["representation"] = "modes"
    if name == "plate":
        b.pop("unbounded")
        b["size"] = [400.0, 400.0]
        out["chains"][0]["at"] = [200.0, 200.0]
    return out


def runs(name: str, presets_only: bool = False) -> list[tuple[str, dict]]:
    base = base_scene(name)
    out: list[tuple[str, dict]] = []
    for preset in ("fast", "balanced", "reference"):
        s = json.loads(json.dumps(base))
        s["solver"] = {"accuracy": preset}
        out.append((f"{preset} (its choice)", s))
    for preset in ("fast", "balanced", "reference"):
        s = modal(base, name)
        s["solver"] = {"accuracy": preset}
        out.append((f"{preset}, modes", s))
    for method in () if presets_only else ("iterative", "splitting", "splitting4", "graded4", "graded6", "adaptive"):
        s = modal(base, name)
        s["solver"] = {"method": method, "accuracy": "balanced"}
        out.append((f"{method}, balanced modes", s))
    if name == "reference":
        paper = json.loads(json.dumps(base))
        paper["boundary"]["modes"] = [128, 128]
        paper["solver"] = {"method": "iterative", "dt": 0.01}
        out.insert(0, ("the paper-way run", paper))
    return out


def run_one(scene: dict) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(scene)], capture_output=True, text=True, cwd=ROOT, timeout=3600
    )
    if done.returncode != 0:
        return {"failed": done.stderr.strip().splitlines()[-1] if done.stderr else "failed"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def string_limit() -> float:
    """The string's limit: the reference preset's extrapolations at
    decreasing steps, printed so their agreement shows."""
    base = base_scene("string")
    last = None
    for h in (0.002, 0.001, 0.0005):
        s = json.loads(json.dumps(base))
        s["solver"] = {"accuracy": "reference", "dt": h}
        r = run_one(s)
        x = r["transmitted_fraction"]
        print(f"string: dt {h}: {x:.13f} (estimate {r.get('transmitted_fraction_error')})", flush=True)
        last = x
    assert last is not None
    return last


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the reference scene only")
    ap.add_argument("--scene", choices=sorted(LIMITS), help="this scene only")
    ap.add_argument("--presets", action="store_true", help="the presets only (no per-method runs)")
    ap.add_argument(
        "--repeat", type=int, default=3, help="fresh-process runs of each; the best time is given (default 3)"
    )
    ap.add_argument("--out", default="results/presets_truth")
    args = ap.parse_args()
    scenes = ["reference"] if args.quick else ["reference", "plate", "string"]
    if args.scene:
        scenes = [args.scene]
    rows = []
    paper_seconds = None
    for name in scenes:
        limit = LIMITS[name] if name != "string" else string_limit()
        todo = runs(name, args.presets)
        best: list[dict | None] = [None] * len(todo)
        for _ in range(max(1, args.repeat)):
            for i, (_, scene) in enumerate(todo):
                if best[i] is not None and "failed" in best[i]:
                    continue
                r = run_one(scene)
                if best[i] is None or "failed" in r or r["call_seconds"] < best[i]["call_seconds"]:
                    best[i] = r
        for (label, _), r in zip(todo, best):
            assert r is not None
            if "failed" in r:
                print(f"| {name} | {label} | refused or failed: {r['failed']} |", flush=True)
                rows.append({"scene": name, "run": label, "failed": r["failed"]})
                continue
            err = abs(r["transmitted_fraction"] - limit)
            if label == "the paper-way run":
                paper_seconds = r["call_seconds"]
            ratio = r["call_seconds"] / paper_seconds if paper_seconds else float("nan")
            est = r.get("transmitted_fraction_error")
            print(
                f"| {name} | {label} | {r['boundary_kind']} | {r['method']}"
                f"{' extrapolated' if r.get('extrapolation') else ''} | {r['dt']:.4g} | {err:.1e} | "
                f"{'-' if est is None else format(est, '.1e')} | {r['energy_error']:.1e} | "
                f"{r['call_seconds']:.3f} s | {ratio:.2f} |",
                flush=True,
            )
            rows.append({"scene": name, "run": label, "limit": limit, "error": err, **r})
    out = ROOT / args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "presets_truth.json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {out / 'presets_truth.json'}")


if __name__ == "__main__":
    main()
