"""Speed of granrs' schemes against the same iterative scheme in numpy.

The scene is the built-in reference scene (heavy-first dimer N = 20,
eps = 0.5, k = k_b = 1, V0 = 1, on a 200 x 200 membrane, density 0.1,
tension 0.1, foundation 0.001, disk load of radius 2 at the centre) with
modes [256, 256] (16384 kept odd-odd modes) and a shortened t_end. The default
t_end = 30 covers the first impact on the membrane (the pulse reaches it at
t ~ 9.7) so the contact solve runs and the agreement check below compares
non-trivial energies.

Timed, each the best of --repeat runs, by each implementation's own clock
around step coefficients + time stepping (granrs stats["wall_seconds"]; the
numpy code times the same span) and, for information, by time.perf_counter
around the whole call:
  * granrs `iterative`, granrs `splitting` (granrs._core.simulate with the
    output tables off), and
    benchmarks/numpy_iterative.py on the membrane scene;
  * the same three on a chain-only scene (N = 1000 homogeneous chain on a
    rigid wall) for the cost per granule-step.

The numpy result is checked against granrs `iterative`: final boundary and
chain energies must agree to --agree-rtol (relative), which is what makes
the speed ratio a comparison of one algorithm in two implementations.

The chain table: a free-end homogeneous chain (dt = 2e-4, output every
17,500 steps) at N = --chain-sizes, granrs' default `splitting4` (three
Verlet stages a step) and `splitting` (one: plain velocity Verlet), ns per
step and per granule-step from stats["wall_seconds"], best of --repeat,
beside benchmarks/numpy_verlet.py (the same arithmetic in numpy, one and
three stages) at the same N and the hardware bound of the chain step (see
`chain_bound`). granrs and numpy agree to the last bit in the trajectory on
this scene; the agreement line checks the final chain energy.

The threads table (--only-threads-table, or with everything else): the
membrane passes without folding at 256 x 256 counts (16,384 kept
modes, one chunk: never split) and 1024 x 1024 (262,144: split over
solver.threads), iterative and splitting, on 1 and 2 threads, ns per
mode-step from stats["wall_seconds"], best of --repeat, beside the bytes the
pass moves per mode-step (iterative: eight coefficients read, the pair read
and written, 96 B; splitting: four, 64 B) and the bandwidth that implies.

    python benchmarks/bench_schemes.py [--t-end 30] [--dt 0.01] [--modes 256 256]
                                       [--json out.json]
    python benchmarks/bench_schemes.py --only-threads-table
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

# granrs runs one scene on one thread; numpy's only BLAS call here (a dot of
# 16384 numbers per step) is also faster on one thread than on several on
# the machine this was written on (0.48 s vs 0.61 s), so one thread is both
# the like-for-like and the kinder setting for numpy. Override by setting
# the variable before running.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy_iterative as ni  # noqa: E402
import numpy_verlet as nv  # noqa: E402

# ----------------------------------------------------------------------------
# scenes
# ----------------------------------------------------------------------------

MEMBRANE = dict(Lx=200.0, Ly=200.0, rho=0.1, T=0.1, k_f=0.001, x_c=100.0, y_c=100.0, a=2.0)


def membrane_scene(method, t_end, dt, modes, merge=False):
    # merge=False: every kept mode is integrated, like the numpy code;
    # granrs' default folds degenerate modes (shown as its own row)
    n_steps = int(round(t_end / dt))
    return {
        "units": "scaled",
        "name": "bench-membrane",
        "t_end": t_end,
        "boundary": {
            "kind": "membrane",
            "size": [MEMBRANE["Lx"], MEMBRANE["Ly"]],
            "density": MEMBRANE["rho"],
            "tension": MEMBRANE["T"],
            "foundation": MEMBRANE["k_f"],
            "modes": list(modes),
            "load": "disk",
            "patch_radius": MEMBRANE["a"],
            "merge_degenerate": merge,
        },
        "chains": [
            {
                "kind": "dimer",
                "granules": 20,
                "mass_ratio": 0.5,
                "first": "heavy",
                "heavy_mass": 1.0,
                "stiffness": 1.0,
                "boundary_stiffness": 1.0,
                "at": [MEMBRANE["x_c"], MEMBRANE["y_c"]],
                "velocity": 1.0,
            }
        ],
        "solver": {"method": method, "dt": dt, "iteration_tolerance": 1e-12},
        "output": {"every": max(n_steps, 1), "energy": False, "interface": False, "granules": False},
    }


def chain_scene(method, t_end, dt, n):
    n_steps = int(round(t_end / dt))
    return {
        "units": "scaled",
        "name": "bench-chain",
        "t_end": t_end,
        "boundary": {"kind": "wall"},
        "chains": [
            {
                "kind": "homogeneous",
                "granules": n,
                "heavy_mass": 1.0,
                "stiffness": 1.0,
                "boundary_stiffness": 1.0,
                "velocity": 1.0,
            }
        ],
        "solver": {"method": method, "dt": dt, "iteration_tolerance": 1e-12},
        "output": {"every": max(n_steps, 1), "energy": False, "interface": False, "granules": False},
    }


def free_chain_scene(method, n, steps, dt=2e-4, every=17_500):
    return {
        "units": "scaled",
        "name": "bench-free-chain",
        "t_end": steps * dt,
        "boundary": {"kind": "free"},
        "chains": [{"kind": "homogeneous", "granules": n, "heavy_mass": 1.0, "stiffness": 1.0, "velocity": 1.0}],
        "solver": {"method": method, "dt": dt},
        "output": {"every": every, "energy": False, "interface": False, "granules": False},
    }


# ----------------------------------------------------------------------------
# the hardware bound of the chain step
# ----------------------------------------------------------------------------

# The machine this was tuned on: 2-core Xeon (Sapphire Rapids class, AVX-512)
# at 2.0 GHz. A 4-wide `vsqrtpd` retires one double per ~0.55 ns there
# (measured: a loop of independent sqrts on data in L1); the 8-wide one
# takes ~1.3 ns per double, which is why the chain pass is 4 wide. Three
# 256-bit FP ports (two FMA/mul, one more add) retire 12 additions or
# multiplications a cycle.
CLOCK_GHZ = 2.0
SQRT_NS = 0.55
FP_LANES_PER_CYCLE = 12
# per granule: a stage pass is 1 sqrt and 12 other FP operations (kicks 4,
# drift 2, acceleration 2, contact 4), reading u, v, F (or a), k, 1/m and
# writing u, v, F (+ d in the last stage); a step closes with one more pass
# of 10 (acceleration 2, kick 2, kinetic 3, potential 3) reading F, d, v,
# 1/m, m and writing a, v.
STAGE_FLOPS, FINISH_FLOPS = 12, 10
STAGE_WORDS, FINISH_WORDS = 8.5, 7


def chain_bound(stages):
    """Lower bound, ns per granule-step, of the chain step with `stages`
    force evaluations: the larger of the sqrt unit's and the FP ports'
    (the two overlap in the best case). Bytes per granule-step for the
    memory side are returned too (the arrays are L1-resident to N ~ 600,
    L2-resident to ~25,000)."""
    sqrt_ns = stages * SQRT_NS
    fp_ns = (stages * STAGE_FLOPS + FINISH_FLOPS) / FP_LANES_PER_CYCLE / CLOCK_GHZ
    return {
        "ns": max(sqrt_ns, fp_ns),
        "sqrt_ns": sqrt_ns,
        "fp_ns": fp_ns,
        "bytes": 8 * (stages * STAGE_WORDS + FINISH_WORDS),
    }


def chain_steps(n):
    """Whole outputs of 17,500 steps, ~20 ms and more a run."""
    return 17_500 * max(1, round(3.5e6 / (17_500 * n)))


def chain_table(args):
    """The free-end chain table: granrs splitting4 and splitting against the
    numpy velocity-Verlet chain (three and one stages) at each N."""
    rows = []
    for n in args.chain_sizes:
        steps = chain_steps(n)
        np_steps = min(steps, args.numpy_steps)
        row = {"granules": n, "steps": steps, "numpy_steps": np_steps}
        for method, stages in (("splitting4", 3), ("splitting", 1)):
            r = best_of(args.repeat, run_granrs, free_chain_scene(method, n, steps))
            ns = r["engine_s"] / steps * 1e9
            cpu_ns = r["cpu_s"] / steps * 1e9
            fr = nv.YOSHIDA if stages == 3 else nv.STRANG
            nr = best_of(args.repeat, lambda: (0.0, nv.simulate_verlet(n, 2e-4, np_steps, fr)))
            nps = nr["engine_s"] / np_steps * 1e9
            b = chain_bound(stages)
            row[method] = {
                "ns_per_step": ns,
                "ns_per_granule_step": ns / n,
                "cpu_ns_per_granule_step": cpu_ns / n,
                "numpy_ns_per_granule_step": nps / n,
                "x_numpy": nps / ns,
                "bound_ns_per_granule_step": b["ns"],
                "bound_bytes_per_granule_step": b["bytes"],
                "energy_error": float(r["result"]["energy_error"]),
            }
        rows.append(row)
    print(
        f"\nfree-end homogeneous chain, dt = 2e-4, output every 17,500 steps; best of {args.repeat}; "
        f"granrs from stats['wall_seconds'], numpy from its own clock around the step loop"
    )
    print(
        f"hardware bound per granule-step (see chain_bound): splitting4 {chain_bound(3)['ns']:.2f} ns "
        f"(sqrt {chain_bound(3)['sqrt_ns']:.2f}, FP ports {chain_bound(3)['fp_ns']:.2f}; "
        f"{chain_bound(3)['bytes']:.0f} B), splitting {chain_bound(1)['ns']:.2f} ns "
        f"(sqrt {chain_bound(1)['sqrt_ns']:.2f}, FP ports {chain_bound(1)['fp_ns']:.2f}; "
        f"{chain_bound(1)['bytes']:.0f} B), at {CLOCK_GHZ} GHz"
    )
    hdr = (
        f"{'N':>6}{'steps':>8} | {'ns/step':>9}{'ns/gr-st':>9}{'cpu':>7}{'bound':>7}{'numpy':>8}{'x np':>7}"
        f" | {'ns/step':>9}{'ns/gr-st':>9}{'cpu':>7}{'bound':>7}{'numpy':>8}{'x np':>7}"
    )
    print(f"{'':>14} | {'--- granrs splitting4 (3 stages) ---':^47} | {'--- granrs splitting (1 stage) ---':^47}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        cells = []
        for m in ("splitting4", "splitting"):
            x = r[m]
            cells.append(
                f"{x['ns_per_step']:>9.1f}{x['ns_per_granule_step']:>9.2f}{x['cpu_ns_per_granule_step']:>7.2f}"
                f"{x['bound_ns_per_granule_step']:>7.2f}"
                f"{x['numpy_ns_per_granule_step']:>8.1f}{x['x_numpy']:>7.1f}"
            )
        print(f"{r['granules']:>6}{r['steps']:>8} | " + " | ".join(cells))
    print(
        "ns/step, ns/gr-st: from stats['wall_seconds'], per step and per granule-step; cpu: the same from "
        "this process's CPU time around the call (scene compile included; other processes' time slices "
        "excluded); bound: the hardware bound, ns per granule-step; numpy: benchmarks/numpy_verlet.py with "
        "the same stages, ns per granule-step (wall); x np: numpy / granrs, both wall."
    )
    # the two implementations are one algorithm: same final chain energy
    n = 100
    steps = 1750
    agree = {}
    for method, fr in (("splitting4", nv.YOSHIDA), ("splitting", nv.STRANG)):
        _, g = run_granrs(free_chain_scene(method, n, steps))
        nres = nv.simulate_verlet(n, 2e-4, steps, fr)
        agree[method] = rel(float(nres["e_chains_end"]), float(g["e_chains_end"]))
    ok = all(v <= 1e-12 for v in agree.values())
    print(
        f"numpy vs granrs, N = {n}, {steps} steps, e_chains_end rel diff: "
        + ", ".join(f"{m} {v:.1e}" for m, v in agree.items())
        + f"  ({'OK' if ok else 'FAILED'} to 1e-12)"
    )
    return {
        "rows": rows,
        "agreement": agree,
        "agreement_ok": ok,
        "bound": {"splitting4": chain_bound(3), "splitting": chain_bound(1), "clock_ghz": CLOCK_GHZ},
    }


# ----------------------------------------------------------------------------
# runners: each returns (seconds of the whole call, result dict); the result
# dict carries "wall_seconds", the implementation's own clock
# ----------------------------------------------------------------------------


# Bytes a pass moves per mode (and stage): its coefficients read, the modal
# pair (x, y) read and written (16 + 16 B). The pair is energy-normalised
# (x = sqrt(M) w q, y = sqrt(M) v), so the rotation is [[c, s], [-s, c]] and
# the energy (x^2 + y^2)/2: iterative 8 coefficients (c, s, the force's reach
# a, b, the contact sums gx, gy, the pending correction rx, ry), splitting 4
# (c, s, gx, gy; the kick is the stage's scalar length times gy).
PASS_BYTES = {"iterative": 8 * 8 + 32, "splitting": 4 * 8 + 32}


def threads_table(args):
    """ns per mode-step of the iterative and splitting passes at 16,384 and
    262,144 modes, on 1 and 2 threads (solver.threads), in one run."""
    rows = []
    for method in ("iterative", "splitting"):
        for counts, t_end in ((256, 20.0), (1024, 5.0)):
            per = {}
            for threads in (1, 2):
                scene = membrane_scene(method, t_end, 0.01, (counts, counts))
                scene["solver"]["threads"] = threads
                if method != "iterative":
                    del scene["solver"]["iteration_tolerance"]
                b = best_of(args.repeat, run_granrs, scene)
                st = b["result"]
                ns = b["engine_s"] / (st["steps"] * st["modes"]) * 1e9
                per[threads] = ns
                rows.append({"method": method, "modes": int(st["modes"]), "threads": threads, "ns_per_mode_step": ns})
            n = int(st["modes"])
            pb = PASS_BYTES[method]
            print(
                f"{method:<9} pass, {n:>7d} modes: 1 thread {per[1]:.2f} ns/mode-step "
                f"({pb / per[1]:.0f} GB/s), 2 threads {per[2]:.2f} "
                f"({pb / per[2]:.0f} GB/s): x{per[1] / per[2]:.2f} on 2 threads"
            )
    print(
        f"  bytes a mode-step: iterative {PASS_BYTES['iterative']}, splitting {PASS_BYTES['splitting']} "
        "(16,384 modes: 1.6 / 1.0 MB, inside one core's 2 MB L2; 262,144: 25 / 17 MB, in L3); "
        "the arithmetic (iterative 14 f64x4 operations per 4 modes, splitting 10, "
        "on 2 FMA ports at 2 GHz) bounds it at 0.88 / 0.63 ns"
    )
    return rows


def run_granrs(scene):
    """One granrs run through the compiled core, ``granrs._core.simulate``
    (scene JSON in, (tables, stats) out - the layer every Python entry point
    uses); returns (seconds of the call, stats dict)."""
    from granrs import _core

    text = json.dumps(scene)
    c0 = time.process_time()
    t0 = time.perf_counter()
    tables, stats = _core.simulate(text)
    wall = time.perf_counter() - t0
    stats = dict(stats)
    # this process's CPU time: on a shared machine the wall clock also
    # counts other processes' time slices (granrs runs one thread here)
    stats["cpu_seconds"] = time.process_time() - c0
    return wall, stats


def run_numpy_membrane(t_end, dt, modes):
    n_steps = int(round(t_end / dt))
    t0 = time.perf_counter()
    r = ni.simulate_iterative(
        ni.dimer_masses(20, 0.5, "heavy", 1.0),
        1.0,
        1.0,
        1.0,
        dt,
        n_steps,
        boundary="membrane",
        mmax=modes[0],
        nmax=modes[1],
        **MEMBRANE,
    )
    wall = time.perf_counter() - t0
    return wall, {
        "modes": r["modes"],
        "steps": r["steps"],
        "e_boundary_end": r["boundary"],
        "e_chains_end": r["e_chains_end"],
        "e_interface_end": r["interface_potential"],
        "energy_error": r["energy_error"],
        "wall_seconds": r["wall_seconds"],
    }


def run_numpy_chain(t_end, dt, n):
    n_steps = int(round(t_end / dt))
    t0 = time.perf_counter()
    r = ni.simulate_iterative(np.ones(n), 1.0, 1.0, 1.0, dt, n_steps, boundary="wall")
    wall = time.perf_counter() - t0
    return wall, {
        "modes": 0,
        "steps": r["steps"],
        "e_chains_end": r["e_chains_end"],
        "energy_error": r["energy_error"],
        "wall_seconds": r["wall_seconds"],
    }


def best_of(repeat, fn, *args):
    """Best (smallest) call time and best engine time over `repeat` runs."""
    call, engine, cpu, out = float("inf"), float("inf"), float("inf"), None
    for _ in range(repeat):
        wall, res = fn(*args)
        call = min(call, wall)
        engine = min(engine, float(res["wall_seconds"]))
        cpu = min(cpu, float(res.get("cpu_seconds", res["wall_seconds"])))
        out = res  # the runs are deterministic: any one is the result
    return {"call_s": call, "engine_s": engine, "cpu_s": cpu, "result": out}


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


# ----------------------------------------------------------------------------


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--t-end", type=float, default=30.0, help="membrane scene end time (default 30)")
    p.add_argument("--dt", type=float, default=0.01)
    p.add_argument("--modes", type=int, nargs=2, default=[256, 256], metavar=("MMAX", "NMAX"))
    p.add_argument("--chain-granules", type=int, default=1000)
    p.add_argument("--chain-t-end", type=float, default=50.0, help="chain-only scene end time (default 50)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--agree-rtol", type=float, default=1e-8)
    p.add_argument(
        "--chain-sizes",
        type=int,
        nargs="+",
        default=[10, 20, 100, 1000, 10_000],
        metavar="N",
        help="granules of the free-end chain table (default 10 20 100 1000 10000)",
    )
    p.add_argument(
        "--numpy-steps",
        type=int,
        default=3500,
        help="steps of the numpy chain in the chain table (its cost per step does not depend on them)",
    )
    p.add_argument("--only-chain-table", action="store_true", help="skip the membrane and wall-chain comparison")
    p.add_argument("--only-threads-table", action="store_true", help="only the modal pass on 1 and 2 threads")
    p.add_argument("--json", metavar="PATH", help="save the figures as JSON")
    args = p.parse_args(argv)

    if args.only_threads_table:
        threads_table(args)
        return 0

    if args.only_chain_table:
        table = chain_table(args)
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"repeat": args.repeat, "chain_table": table}, f, indent=2)
            print(f"saved {args.json}")
        return 0 if table["agreement_ok"] else 1

    import granrs

    modes = tuple(args.modes)
    nch = args.chain_granules
    mem = {
        "granrs iterative": best_of(args.repeat, run_granrs, membrane_scene("iterative", args.t_end, args.dt, modes)),
        "granrs splitting": best_of(args.repeat, run_granrs, membrane_scene("splitting", args.t_end, args.dt, modes)),
        "granrs it. merged": best_of(
            args.repeat, run_granrs, membrane_scene("iterative", args.t_end, args.dt, modes, True)
        ),
        "numpy iterative": best_of(args.repeat, run_numpy_membrane, args.t_end, args.dt, modes),
    }
    chain = {
        "granrs iterative": best_of(args.repeat, run_granrs, chain_scene("iterative", args.chain_t_end, args.dt, nch)),
        "granrs splitting": best_of(args.repeat, run_granrs, chain_scene("splitting", args.chain_t_end, args.dt, nch)),
        "granrs it. merged": best_of(args.repeat, run_granrs, chain_scene("iterative", args.chain_t_end, args.dt, nch)),
        "numpy iterative": best_of(args.repeat, run_numpy_chain, args.chain_t_end, args.dt, nch),
    }

    ref, ref_chain = mem["granrs iterative"], chain["granrs iterative"]
    rows = []
    for name in mem:
        mt, ct = mem[name], chain[name]
        ms, cs = mt["result"], ct["result"]
        steps, n_modes, c_steps = int(ms["steps"]), int(ms["modes"]), int(cs["steps"])
        rows.append(
            {
                "method": name,
                "modes": n_modes,
                "steps": steps,
                "call_s": mt["call_s"],
                "engine_s": mt["engine_s"],
                "ns_per_mode_step": mt["engine_s"] / (steps * n_modes) * 1e9,
                "energy_error": float(ms["energy_error"]),
                "ratio_vs_granrs_iterative": mt["engine_s"] / ref["engine_s"],
                "call_ratio_vs_granrs_iterative": mt["call_s"] / ref["call_s"],
                "chain_granules": nch,
                "chain_steps": c_steps,
                "chain_call_s": ct["call_s"],
                "chain_engine_s": ct["engine_s"],
                "ns_per_granule_step": ct["engine_s"] / (c_steps * nch) * 1e9,
                "chain_energy_error": float(cs["energy_error"]),
                "chain_ratio_vs_granrs_iterative": ct["engine_s"] / ref_chain["engine_s"],
            }
        )

    print(
        f"membrane scene: dimer N=20 on 200x200, modes {modes[0]}x{modes[1]}, t_end={args.t_end}, "
        f"dt={args.dt}; chain-only: N={nch} homogeneous on a wall, t_end={args.chain_t_end}; "
        f"best of {args.repeat}; cpus={os.cpu_count()}, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}"
    )
    hdr = (
        f"{'method':<18}{'modes':>7}{'steps':>7}{'engine s':>10}{'call s':>9}{'ns/mode-step':>14}"
        f"{'x granrs-it':>13}{'E err':>10}  |{'steps':>7}{'engine s':>10}{'ns/gran-step':>14}{'x granrs-it':>13}"
    )
    print(
        f"{'':<18}{'--- membrane, ' + str(rows[0]['modes']) + ' modes ---':^75}  |{'--- chain only, N=' + str(nch) + ' ---':^44}"
    )
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(
            f"{r['method']:<18}{r['modes']:>7d}{r['steps']:>7d}{r['engine_s']:>10.4f}{r['call_s']:>9.3f}"
            f"{r['ns_per_mode_step']:>14.3f}{r['ratio_vs_granrs_iterative']:>13.2f}{r['energy_error']:>10.2e}"
            f"  |{r['chain_steps']:>7d}{r['chain_engine_s']:>10.4f}{r['ns_per_granule_step']:>14.2f}"
            f"{r['chain_ratio_vs_granrs_iterative']:>13.2f}"
        )
    print(
        "engine s: each implementation's own clock around step coefficients + time stepping "
        "(granrs stats['wall_seconds']; numpy likewise, its mode set built before the clock, as granrs' "
        "compile step is); ns/mode-step = engine s / (steps * modes); ns/gran-step = engine s / "
        "(steps * N); x granrs-it = engine s / granrs iterative's. call s: perf_counter around the "
        "whole call, scene parsing and mode set included. 'granrs it. merged': granrs' default, degenerate "
        "modes folded (exact for contact quantities); its modes column is the folded count, and on the "
        "chain-only scene it is the same run as granrs iterative."
    )

    # ---- agreement numpy vs granrs iterative ----
    g, n = ref["result"], mem["numpy iterative"]["result"]
    agree = {}
    ok = int(g["modes"]) == int(n["modes"]) and int(g["steps"]) == int(n["steps"])
    print("\nnumpy vs granrs iterative, membrane scene, final values:")
    if not ok:
        print(f"  MISMATCH in modes/steps: granrs {g['modes']}/{g['steps']}, numpy {n['modes']}/{n['steps']}")
    for key in ("e_boundary_end", "e_chains_end", "e_interface_end", "energy_error"):
        gv, nv = float(g[key]), float(n[key])
        agree[key] = {"granrs": gv, "numpy": nv, "abs_diff": abs(gv - nv), "rel_diff": rel(nv, gv)}
        print(f"  {key:<16} granrs {gv:.15e}  numpy {nv:.15e}  rel diff {rel(nv, gv):.2e}")
        if key in ("e_boundary_end", "e_chains_end") and agree[key]["rel_diff"] > args.agree_rtol:
            ok = False
    gc, nc = ref_chain["result"], chain["numpy iterative"]["result"]
    agree["chain_only_e_chains_end"] = {
        "granrs": float(gc["e_chains_end"]),
        "numpy": float(nc["e_chains_end"]),
        "rel_diff": rel(float(nc["e_chains_end"]), float(gc["e_chains_end"])),
    }
    print(f"  chain-only e_chains_end rel diff {agree['chain_only_e_chains_end']['rel_diff']:.2e}")
    print(f"  agreement to {args.agree_rtol:g}: {'OK' if ok else 'FAILED'}")
    gs = mem["granrs splitting"]["result"]
    print(
        f"(for information: granrs splitting vs iterative e_boundary_end rel diff "
        f"{rel(float(gs['e_boundary_end']), float(g['e_boundary_end'])):.2e} - a different scheme, O(dt^2))"
    )

    table = chain_table(args)
    ok = ok and table["agreement_ok"]
    threads_table(args)

    if args.json:
        figures = {
            "scene": {
                "t_end": args.t_end,
                "dt": args.dt,
                "modes_requested": list(modes),
                "chain_granules": nch,
                "chain_t_end": args.chain_t_end,
            },
            "machine": {
                "python": platform.python_version(),
                "numpy": np.__version__,
                "platform": platform.platform(),
                "cpus": os.cpu_count(),
                "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
                "granrs": getattr(granrs, "__version__", None),
            },
            "repeat": args.repeat,
            "rows": rows,
            "agreement": agree,
            "agreement_ok": ok,
            "chain_table": table,
        }
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
        print(f"saved {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
