"""Work-precision benchmark: error against wall time for every granrs scheme
and for scipy.integrate.solve_ivp on the same equations (issue 3, item 3).

    python benchmarks/work_precision.py            # full run (~10 min on one core)
    python benchmarks/work_precision.py --quick    # fewer points, 20 s cap (~1.5 min)

Scenes
  membrane  the reference scene (heavy-first dimer N = 20, eps = 0.5,
            k = k_b = 1, V0 = 1, membrane 200 x 200, rho = 0.1, T = 0.1,
            k_f = 0.001, disk load a = 2 at the centre, t_end = 150) with
            modes [32, 32] -> 256 kept odd-odd modes, small enough for scipy.
  chain     N = 100 homogeneous chain (m = k = 1), free end, V0 = 1 on
            granule 0, t_end = 150 (the pulse reaches the end at t ~ 117 and
            ejects the last granules).

Reference: granrs `graded6` at the nominal step 0.1/64 (6th order through
the contact events, energy error ~1e-13), every step recorded; the last
granule's velocity between steps by quintic Hermite interpolation (value,
acceleration and jerk from the Hertz forces at each step). (Until the graded
methods, the reference was `adaptive` at tolerance 1e-12: it differs from
the converged graded runs by ~4e-11 in the fractions, the floor the graded
runs then met; it is kept as a cross-check.)
Checks of the reference (printed, reference_checks.parquet, drawn in the
plot): granrs `splitting4` at the fixed step 0.1/256 (no event location, an
independent discretisation) - the self-check; granrs `adaptive` at
tolerance 1e-12; and scipy DOP853 at rtol 1e-12 (and 1e-13 in the full run),
atol = rtol x min(scale, 1).

Error measures (all against E_in or V0 = 1, i.e. relative):
  energy_error    max_t |E(t) - E(0)| / E_in. granrs reports its own (every
                  step); for scipy computed on the output grid (spacing 0.1).
  fraction_error  |f - f_ref|: membrane: transmitted fraction (boundary
                  energy at t_end / E_in); chain: ejected fraction (kinetic
                  energy of the last 10 granules at t_end / E_in).
  velocity_error  max |v_last(t) - v_ref(t)| over the output times: the grid
                  t = 0, 0.1, ..., t_end for scipy (t_eval) and fixed-step
                  granrs (every = 0.1/dt), every accepted step for granrs
                  adaptive.

Wall time, best of --repeat for calls under 1 s, one thread
(OPENBLAS_NUM_THREADS=1 unless set), whole calls on both sides: scipy -
time.perf_counter() around solve_ivp (t_eval on the grid; the mode tables
are built outside it); granrs - perf_counter around granrs.simulate (scene
compiled, run, tables handed back). --granrs-time core uses the core's own
timer of its stepping loop instead (summary wall_seconds). Both columns are
in the table (core_seconds, call_seconds).

The figure shows the energy and fraction errors (the velocity error is in
the table and the printed ratios) of the granrs methods and of scipy;
`iterative` (its errors within ~10 % of `splitting`'s, at 1.1-1.8x its
time on these scenes) is in the table only.

What scipy gets (the fair set-up): a vectorised numpy right-hand side (no
Python loop over granules or modes, see scipy_model.py); atol = rtol x a
per-component scale (granule u, v: 1; mode q_k: sqrt(2 E_in/M)/omega_k,
qdot_k: sqrt(2 E_in/M)); Radau: the analytic Jacobian as a sparse CSC matrix
(faster than dense for its LU here); LSODA: the analytic Jacobian, dense on
the membrane scene (the contact couples every mode to every other: a dense
rank-one block), in packed band form (lower 3, upper 1; interleaved u, v
state) on the chain scene; DOP853 and RK45 need none. A scipy run longer
than --cap seconds is stopped and reported as capped, and that method is
not tried at tighter tolerances.

Output: results/work_precision/work_precision.parquet (one row per run),
work_precision.png, and printed wall-time ratios (fastest scipy)/(best
granrs) at equal error.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import polars as pl  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scipy_model as sm  # noqa: E402

try:
    from scipy.integrate import solve_ivp
    from scipy.interpolate import BPoly
except ImportError:  # pragma: no cover
    sys.exit("work_precision.py needs scipy: pip install scipy")

import granrs  # noqa: E402

GRANRS_TIME = "core"  # set by --granrs-time
GRID = 0.1  # output grid spacing for the velocity history
EJECT_LAST = 10  # chain scene: granules counted in the ejected fraction
GRANRS = ("iterative", "splitting", "splitting4", "graded4", "graded6", "adaptive")
SCIPY = ("DOP853", "RK45", "Radau", "LSODA")
MEASURES = ("energy_error", "fraction_error", "velocity_error")
MEASURE_LABEL = {
    "energy_error": "relative energy error",
    "fraction_error": "fraction error",
    "velocity_error": "last-granule velocity error (scaled units)",
}
FRACTION_NAME = {"membrane": "transmitted fraction", "chain": "ejected fraction (last 10 granules)"}


# ----------------------------------------------------------------------------
# scenes
# ----------------------------------------------------------------------------


def membrane_scene(modes, t_end):
    d = granrs.Scene.reference().to_dict()
    d["name"] = "work-precision-membrane"
    d["t_end"] = t_end
    d["boundary"]["modes"] = list(modes)
    return d


def chain_scene(t_end):
    return {
        "units": "scaled",
        "name": "work-precision-chain",
        "t_end": t_end,
        "boundary": {"kind": "free"},
        "chains": [{"kind": "homogeneous", "granules": 100, "heavy_mass": 1.0, "stiffness": 1.0, "velocity": 1.0}],
    }


def numpy_model(name, scene):
    c = scene["chains"][0]
    if name == "chain":
        return sm.ChainODE(
            sm.chain_masses("homogeneous", c["granules"], heavy_mass=c.get("heavy_mass", 1.0)),
            c.get("stiffness", 1.0),
            c["velocity"],
        )
    b = scene["boundary"]
    om, M, phi = sm.membrane_modes(
        b["size"],
        b["density"],
        b["tension"],
        b["foundation"],
        b["modes"],
        c["at"],
        b["load"],
        b.get("patch_radius", 0.0),
    )
    masses = sm.chain_masses(c["kind"], c["granules"], c["mass_ratio"], c["heavy_mass"], c["first"])
    return sm.MembraneODE(masses, c["stiffness"], c["boundary_stiffness"], om, M, phi, c["velocity"])


# ----------------------------------------------------------------------------
# granrs runs
# ----------------------------------------------------------------------------


def with_solver(scene, method, dt=None, tol=None, output=None):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in scene.items()}
    d["solver"] = {"method": method, "max_energy_error": 1.0}
    if dt is not None:
        d["solver"]["dt"] = dt
    if tol is not None:
        d["solver"]["tolerance"] = tol
    d["output"] = output
    return granrs.Scene.from_dict(d)


def timed(fn, repeat, inner=None):
    """Best of `repeat` calls (one if a call takes over 1 s): (seconds by
    perf_counter, inner seconds by `inner(result)` or None, result)."""
    best, best_inner, out = math.inf, math.inf, None
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
        if inner is not None:
            best_inner = min(best_inner, inner(out))
        if best > 1.0:
            break
    return best, (best_inner if inner is not None else None), out


def ejected_fraction(granules, n, e_in, masses):
    t_end = granules["t"].max()
    last = granules.filter((pl.col("t") == t_end) & (pl.col("granule") >= n - EJECT_LAST)).sort("granule")
    v = last["v"].to_numpy()
    return 0.5 * float(masses[-EJECT_LAST:] @ (v * v)) / e_in


def last_history(res, name, model):
    """t, v, a, jerk of the last granule at every recorded step."""
    n = model.n
    g = res.granules.filter(pl.col("granule") >= n - 2).sort(["t", "granule"])
    t = g.filter(pl.col("granule") == n - 1)["t"].to_numpy()
    prev = g.filter(pl.col("granule") == n - 2)
    last = g.filter(pl.col("granule") == n - 1)
    u1, v1, f1 = (prev[c].to_numpy() for c in ("u", "v", "force"))
    u2, v2, fb = (last[c].to_numpy() for c in ("u", "v", "force"))
    k = model.k
    dfa = 1.5 * k * np.sqrt(np.maximum(u1 - u2, 0.0)) * (v1 - v2)
    if name == "membrane":
        it = res.interface.sort("t")
        assert np.array_equal(it["t"].to_numpy(), t)
        db, wd = it["overlap"].to_numpy(), it["w_velocity"].to_numpy()
        dfb = 1.5 * model.kb * np.sqrt(np.maximum(db, 0.0)) * (v2 - wd)
    else:
        fb = np.zeros_like(fb)
        dfb = np.zeros_like(fb)
    m = model.m[-1]
    return t, v2, (f1 - fb) / m, (dfa - dfb) / m


def granrs_fraction(name, res, model):
    if name == "membrane":
        return res.summary["transmitted_fraction"]
    return ejected_fraction(res.granules, model.n, model.e_in, model.m)


def run_granrs(name, scene, model, method, dt, tol, repeat):
    """Timed run (final state only), then an untimed run with the history."""
    timing_out = {"every": 10**9, "energy": False, "interface": False, "granules": name == "chain"}
    sc = with_solver(scene, method, dt, tol, timing_out)
    try:
        call, core, res = timed(lambda: granrs.simulate(sc), repeat, lambda r: r.summary["wall_seconds"])
    except granrs.RunError as err:
        return {"status": f"failed: {err}"[:200]}
    s = res.summary
    # adaptive and the graded methods: steps of varying length, every one recorded
    every = 1 if method in ("adaptive", "graded4", "graded6") else max(1, int(round(GRID / dt)))
    hist_out = {"every": every, "energy": False, "interface": name == "membrane", "granules": False}
    if name == "chain":
        hist_out["granules"] = True
    hres = granrs.simulate(with_solver(scene, method, dt, tol, hist_out))
    if name == "membrane":
        it = hres.interface.sort("t")
        t, v = it["t"].to_numpy(), it["last_velocity"].to_numpy()
    else:
        last = hres.granules.filter(pl.col("granule") == model.n - 1).sort("t")
        t, v = last["t"].to_numpy(), last["v"].to_numpy()
    return {
        "status": "ok",
        # see --granrs-time: the stepping loop as the core times it, or the call
        "wall_seconds": core if GRANRS_TIME == "core" else call,
        "call_seconds": call,
        "core_seconds": core,
        "steps": int(s["steps"]),
        "rejected_steps": int(s.get("rejected_steps") or 0),
        "energy_error": s["energy_error"],
        "fraction": granrs_fraction(name, res, model),
        "t": t,
        "v": v,
    }


REF_DT = 0.1 / 2**6


def reference(name, scene, model):
    sc = with_solver(
        scene, "graded6", REF_DT, None, {"every": 1, "energy": False, "interface": name == "membrane", "granules": True}
    )
    t0 = time.perf_counter()
    res = granrs.simulate(sc)
    wall = time.perf_counter() - t0
    t, v, a, j = last_history(res, name, model)
    interp = BPoly.from_derivatives(t, np.stack([v, a, j], axis=1))
    frac = granrs_fraction(name, res, model)
    return {
        "interp": interp,
        "fraction": frac,
        "energy_error": res.summary["energy_error"],
        "wall_seconds": wall,
        "steps": int(res.summary["steps"]),
        "t": t,
        "v": v,
    }


# ----------------------------------------------------------------------------
# scipy runs
# ----------------------------------------------------------------------------


def scipy_options(name, model, method):
    if method == "Radau":
        jac = model.jac_sparse if name == "chain" else (lambda t, y: _csc(model.jac(t, y)))
        return {"jac": jac}, "analytic Jacobian, sparse CSC"
    if method == "LSODA":
        if name == "chain":
            return {
                "jac": model.jac_banded,
                "lband": model.lband,
                "uband": model.uband,
            }, "analytic Jacobian, packed band (l=3, u=1)"
        return {"jac": model.jac}, "analytic Jacobian, dense (rank-one modal block)"
    return {}, "no Jacobian needed"


def _csc(J):
    import scipy.sparse as sps

    return sps.csc_matrix(J)


def run_scipy(name, model, t_end, method, rtol, cap, repeat, atol_cap=False):
    grid = np.arange(0.0, t_end + 0.5 * GRID, GRID)
    grid[-1] = t_end
    scale = model.scales()
    atol = rtol * (np.minimum(scale, 1.0) if atol_cap else scale)
    opts, _ = scipy_options(name, model, method)

    def call():
        model.arm(cap)
        return solve_ivp(model.rhs, (0.0, t_end), model.y0(), method=method, rtol=rtol, atol=atol, t_eval=grid, **opts)

    try:
        wall, _, sol = timed(call, repeat)
    except sm.RHSBudget:
        return {"status": "capped", "wall_seconds": cap}
    if sol.status != 0:
        return {"status": f"failed: {sol.message}"[:200]}
    Y = sol.y
    e = model.energy(Y)
    if name == "membrane":
        frac = float(model.boundary_energy(Y[:, -1:])[0]) / model.e_in
    else:
        frac = model.end_energy(Y[:, -1], EJECT_LAST) / model.e_in
    return {
        "status": "ok",
        "wall_seconds": wall,
        "steps": int(sol.t.size),
        "nfev": int(sol.nfev),
        "njev": int(sol.njev),
        "energy_error": float(np.max(np.abs(e - e[0]))) / model.e_in,
        "fraction": frac,
        "t": sol.t,
        "v": model.last_velocity(Y),
    }


# ----------------------------------------------------------------------------
# analysis
# ----------------------------------------------------------------------------


def time_to_reach(rows, level):
    """Least wall time at which a method's best error so far is <= level,
    interpolated log-log between its runs; None if never reached."""
    pts = sorted((r["wall_seconds"], r["err"]) for r in rows if r["err"] is not None and np.isfinite(r["err"]))
    best = math.inf
    prev = None
    for t, e in pts:
        if e <= level:
            if prev is None or prev[1] <= e:
                return t
            # interpolate between prev (error above level) and this run
            lt0, lt1 = math.log(prev[0]), math.log(t)
            le0, le1 = math.log(max(prev[1], 1e-300)), math.log(max(e, 1e-300))
            frac = (math.log(level) - le0) / (le1 - le0)
            return math.exp(lt0 + frac * (lt1 - lt0))
        if e < best:
            best = e
            prev = (t, e)
    return None


def ratios(df, scene, measure, levels):
    """At each error level: the least time any granrs scheme needs, the least
    any scipy method needs, and their ratio. When no scipy run reached the
    level, a lower bound: every scipy method would need more than its most
    expensive run that still missed it (error falls with cost)."""
    out = []
    sub = df.filter((pl.col("scene") == scene) & (pl.col("status") == "ok"))

    def rows_of(m):
        return [
            {"wall_seconds": r["wall_seconds"], "err": r[measure]}
            for r in sub.filter(pl.col("method") == m).iter_rows(named=True)
        ]

    for level in levels:
        best = {}
        for fam, methods in (("granrs", GRANRS), ("scipy", SCIPY)):
            cand = [(time_to_reach(rows_of(m), level), m) for m in methods]
            cand = [c for c in cand if c[0] is not None]
            best[fam] = min(cand) if cand else (None, None)
        g_t, g_m = best["granrs"]
        s_t, s_m = best["scipy"]
        bound = None
        if g_t and not s_t:
            spent = [max(r["wall_seconds"] for r in rows_of(m)) for m in SCIPY if rows_of(m)]
            capped = df.filter((pl.col("scene") == scene) & (pl.col("status") == "capped"))
            spent += [float(x) for x in capped["wall_seconds"].to_list()]
            bound = min(spent) / g_t if spent else None
        out.append(
            {
                "scene": scene,
                "measure": measure,
                "level": level,
                "granrs_method": g_m,
                "granrs_seconds": g_t,
                "scipy_method": s_m,
                "scipy_seconds": s_t,
                "ratio": (s_t / g_t) if (g_t and s_t) else None,
                "ratio_lower_bound": bound,
            }
        )
    return out


def plot(df, floors, path, granrs_time):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granrs.plots import JOURNAL_RC

    # fonts >= 9 pt at the saved size, as every granrs figure
    matplotlib.rcParams.update(JOURNAL_RC)

    scenes = [s for s in ("membrane", "chain") if s in df["scene"].unique().to_list()]
    shown = ("energy_error", "fraction_error")
    fig, axes = plt.subplots(len(scenes), len(shown), figsize=(10, 3.9 * len(scenes)), squeeze=False)
    style = {
        "splitting": ("C1", "s", "-"),
        "splitting4": ("C2", "^", "-"),
        "graded4": ("C8", "P", "-"),
        "graded6": ("C9", "*", "-"),
        "adaptive": ("C3", "D", "-"),
        "DOP853": ("C4", "v", "--"),
        "RK45": ("C5", "<", "--"),
        "Radau": ("C6", ">", "--"),
        "LSODA": ("C7", "x", "--"),
    }
    for i, scene in enumerate(scenes):
        sub = df.filter((pl.col("scene") == scene) & (pl.col("status") == "ok"))
        for j, meas in enumerate(shown):
            ax = axes[i][j]
            for m, (c, mk, ls) in style.items():
                r = sub.filter(pl.col("method") == m).sort("setting", descending=True)
                if r.height == 0:
                    continue
                e = np.maximum(r[meas].to_numpy(), 1e-16)
                ax.loglog(
                    r["wall_seconds"].to_numpy(),
                    e,
                    ls,
                    color=c,
                    marker=mk,
                    ms=4,
                    lw=1,
                    label=("granrs " if m in GRANRS else "scipy ") + m,
                )
            # the reference's own floor, drawn but left out of the legend
            # (a fraction's: the energy error is each run's own, not a
            # difference to the reference)
            fl = floors.get((scene, meas, "self")) if meas == "fraction_error" else None
            if fl:
                ax.axhline(max(fl, 1e-16), color="k", ls=":", lw=0.8)
                ax.annotate(
                    "reference floor",
                    (0.99, max(fl, 1e-16)),
                    xycoords=("axes fraction", "data"),
                    ha="right",
                    va="bottom",
                    fontsize=8,
                )
            ax.set_xlabel(f"wall time [s] ({'whole calls' if granrs_time == 'call' else 'granrs: stepping loop'})")
            lab = MEASURE_LABEL[meas] if meas != "fraction_error" else FRACTION_NAME[scene] + " error"
            ax.set_ylabel(lab)
            ax.set_title(f"{scene}: {lab}")
            ax.grid(True, which="major", alpha=0.3)
    handles = {}
    for ax in np.ravel(axes):
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=4, frameon=False)
    fig.tight_layout(rect=(0, 0.08 if len(scenes) > 1 else 0.14, 1, 1))
    fig.savefig(path, dpi=80)
    plt.close(fig)


# ----------------------------------------------------------------------------


def main(argv=None):
    global GRANRS_TIME
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps/tolerances, --cap 20")
    ap.add_argument("--scenes", nargs="+", default=["membrane", "chain"], choices=["membrane", "chain"])
    ap.add_argument("--modes", nargs=2, type=int, default=[32, 32], help="membrane scene mode counts")
    ap.add_argument("--t-end", type=float, default=150.0)
    ap.add_argument(
        "--cap", type=float, default=None, help="wall-time cap of one scipy run [s] (default 120, quick 20)"
    )
    ap.add_argument("--repeat", type=int, default=3, help="best of N for calls under 1 s")
    ap.add_argument(
        "--granrs-time",
        choices=["core", "call"],
        default="call",
        help="granrs wall time: perf_counter around granrs.simulate (the whole call, as scipy's; default) or "
        "the core's own stepping-loop timer (summary wall_seconds)",
    )
    ap.add_argument("--out", default="results/work_precision")
    ap.add_argument(
        "--replot",
        action="store_true",
        help="only redraw the PNG and reprint the ratios from the Parquet files in --out",
    )
    args = ap.parse_args(argv)
    GRANRS_TIME = args.granrs_time
    cap = args.cap if args.cap is not None else (20.0 if args.quick else 120.0)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        report(
            pl.read_parquet(out / "work_precision.parquet"),
            pl.read_parquet(out / "reference_checks.parquet"),
            out,
            args,
            cap,
            write_png=args.granrs_time == "call",
        )
        return

    if args.quick:
        dts = [0.1 / 2**j for j in (0, 2, 4, 6)]
        tols = [1e-4, 1e-6, 1e-8, 1e-10]
        rtols = {
            "DOP853": [1e-4, 1e-6, 1e-8, 1e-10],
            "RK45": [1e-4, 1e-6, 1e-8],
            "Radau": [1e-3, 1e-5, 1e-7],
            "LSODA": [1e-4, 1e-6, 1e-8, 1e-10],
        }
        cross_rtols = [1e-12]
    else:
        dts = [0.1 / 2**j for j in range(8)]
        tols = [10.0**-e for e in range(4, 12)]
        rtols = {
            "DOP853": [10.0**-e for e in range(3, 12)],
            "RK45": [10.0**-e for e in range(3, 11)],
            "Radau": [10.0**-e for e in range(3, 11)],
            "LSODA": [10.0**-e for e in range(3, 12)],
        }
        cross_rtols = [1e-12, 1e-13]
    self_dt = 0.1 / 2**8

    rows = []
    cross = []
    for name in args.scenes:
        scene = membrane_scene(args.modes, args.t_end) if name == "membrane" else chain_scene(args.t_end)
        model = numpy_model(name, scene)
        print(
            f"\n=== scene {name}: {model.size} ODE unknowns" + (f", {model.K} modes" if name == "membrane" else ""),
            flush=True,
        )
        ref = reference(name, scene, model)
        print(
            f"reference granrs graded6 dt {REF_DT:.3g}: {ref['steps']} steps, {ref['wall_seconds']:.2f} s, "
            f"energy error {ref['energy_error']:.2e}, {FRACTION_NAME[name]} {ref['fraction']:.12f}",
            flush=True,
        )

        def against_reference(label, chk):
            """The differences of a check run to the reference, kept as a row."""
            dv = float(np.max(np.abs(chk["v"] - ref["interp"](chk["t"]))))
            df_ = abs(chk["fraction"] - ref["fraction"])
            cross.append(
                {
                    "scene": name,
                    "check": label,
                    "fraction_diff": df_,
                    "velocity_diff": dv,
                    "energy_error": chk["energy_error"],
                    "seconds": chk["wall_seconds"],
                    "ref_energy_error": ref["energy_error"],
                    "ref_fraction": ref["fraction"],
                    "ref_seconds": ref["wall_seconds"],
                }
            )
            return df_, dv

        # independent check inside granrs: fixed-step splitting4, no event location
        chk = run_granrs(name, scene, model, "splitting4", self_dt, None, 1)
        df_, dv = against_reference(f"granrs splitting4 dt={self_dt:.6g}", chk)
        print(
            f"self-check granrs splitting4 dt {self_dt:.3g}: |fraction diff| {df_:.2e}, max |velocity diff| {dv:.2e}, energy error {chk['energy_error']:.2e}"
        )
        chk = run_granrs(name, scene, model, "adaptive", None, 1e-12, 1)
        df_, dv = against_reference("granrs adaptive tol=1e-12", chk)
        print(
            f"cross-check granrs adaptive tol 1e-12: |fraction diff| {df_:.2e}, max |velocity diff| {dv:.2e}, energy error {chk['energy_error']:.2e}"
        )
        for rt in cross_rtols:
            chk = run_scipy(name, model, args.t_end, "DOP853", rt, max(cap, 600.0), 1, atol_cap=True)
            if chk["status"] != "ok":
                print(f"cross-check DOP853 rtol {rt:g}: {chk['status']}")
                continue
            df_, dv = against_reference(f"scipy DOP853 rtol={rt:g}", chk)
            print(
                f"cross-check scipy DOP853 rtol {rt:g}: {chk['wall_seconds']:.1f} s, {chk['nfev']} f-evals, energy error {chk['energy_error']:.2e}, "
                f"|fraction diff| {df_:.2e}, max |velocity diff| {dv:.2e}",
                flush=True,
            )

        def record(family, method, kind, setting, r, note=""):
            row = {
                "scene": name,
                "family": family,
                "method": method,
                "setting_kind": kind,
                "setting": setting,
                "status": r["status"],
                "wall_seconds": r.get("wall_seconds"),
                "call_seconds": r.get("call_seconds"),
                "core_seconds": r.get("core_seconds"),
                "steps": r.get("steps"),
                "rejected_steps": r.get("rejected_steps"),
                "nfev": r.get("nfev"),
                "njev": r.get("njev"),
                "energy_error": None,
                "fraction": None,
                "fraction_error": None,
                "velocity_error": None,
                "note": note,
            }
            if r["status"] == "ok":
                row["energy_error"] = r["energy_error"]
                row["fraction"] = r["fraction"]
                row["fraction_error"] = abs(r["fraction"] - ref["fraction"])
                row["velocity_error"] = float(np.max(np.abs(r["v"] - ref["interp"](r["t"]))))
            rows.append(row)
            if r["status"] == "ok":
                print(
                    f"  {family:6s} {method:10s} {kind}={setting:<9.3g} {row['wall_seconds']:9.4f} s  E {row['energy_error']:.2e}  "
                    f"frac {row['fraction_error']:.2e}  v {row['velocity_error']:.2e}",
                    flush=True,
                )
            else:
                print(f"  {family:6s} {method:10s} {kind}={setting:<9.3g} {r['status']}", flush=True)

        for method in ("iterative", "splitting", "splitting4", "graded4", "graded6"):
            for dt in dts:
                record("granrs", method, "dt", dt, run_granrs(name, scene, model, method, dt, None, args.repeat))
        for tol in tols:
            record(
                "granrs",
                "adaptive",
                "tolerance",
                tol,
                run_granrs(name, scene, model, "adaptive", None, tol, args.repeat),
            )
        for method in SCIPY:
            _, what = scipy_options(name, model, method)
            for rtol in rtols[method]:
                r = run_scipy(name, model, args.t_end, method, rtol, cap, args.repeat)
                record("scipy", method, "rtol", rtol, r, what)
                if r["status"] == "capped":
                    break

    df = pl.DataFrame(rows, infer_schema_length=None)
    df.write_parquet(out / "work_precision.parquet")
    pl.DataFrame(cross).write_parquet(out / "reference_checks.parquet")
    report(df, pl.DataFrame(cross), out, args, cap)


def floors_from(cross):
    floors = {}
    for r in cross.iter_rows(named=True):
        name = r["scene"]
        if r["check"].startswith("granrs splitting4"):
            floors[(name, "fraction_error", "self")] = r["fraction_diff"]
            floors[(name, "velocity_error", "self")] = r["velocity_diff"]
            floors[(name, "energy_error", "self")] = r["ref_energy_error"]
        elif r["check"] == "scipy DOP853 rtol=1e-12":
            floors[(name, "fraction_error", "dop")] = r["fraction_diff"]
            floors[(name, "velocity_error", "dop")] = r["velocity_diff"]
            floors[(name, "energy_error", "dop")] = r["energy_error"]
    return floors


def report(df, cross, out, args, cap, write_png=True):
    # the granrs time column follows --granrs-time (also when replotting)
    col = "core_seconds" if args.granrs_time == "core" else "call_seconds"
    df = df.with_columns(
        pl.when(pl.col("family") == "granrs").then(pl.col(col)).otherwise(pl.col("wall_seconds")).alias("wall_seconds")
    )
    if write_png:
        plot(df, floors_from(cross), out / "work_precision.png", args.granrs_time)
    scenes = [s for s in ("membrane", "chain") if s in df["scene"].unique().to_list()]
    print(f"\nReference checks (differences to granrs graded6 at dt {REF_DT:.3g}):")
    for r in cross.iter_rows(named=True):
        print(
            f"  {r['scene']:8s} {r['check']:30s} |fraction diff| {r['fraction_diff']:.2e}  max |velocity diff| {r['velocity_diff']:.2e}  "
            f"its energy error {r['energy_error']:.2e}  {r['seconds']:.2f} s"
        )
    print(
        f"\nWhat scipy got: a vectorised numpy RHS (scipy_model.py); atol = rtol x component scale; cap {cap:g} s per run."
    )
    for name in scenes:
        model = numpy_model(
            name, membrane_scene(args.modes, args.t_end) if name == "membrane" else chain_scene(args.t_end)
        )
        for m in SCIPY:
            print(f"  {name:8s} {m:7s} {scipy_options(name, model, m)[1]}")
    capped = df.filter(pl.col("status") == "capped")
    for r in capped.iter_rows(named=True):
        print(
            f"  capped: {r['scene']} {r['method']} at rtol {r['setting']:g} (> {cap:g} s); tighter tolerances not tried"
        )
    print(
        f"granrs time: {'the core stepping-loop timer (summary wall_seconds)' if args.granrs_time == 'core' else 'perf_counter around granrs.simulate'}"
    )
    levels = {
        "energy_error": [1e-3, 1e-5, 1e-7, 1e-9],
        "fraction_error": [1e-3, 1e-5, 1e-7, 1e-9],
        "velocity_error": [1e-2, 1e-4, 1e-6, 1e-8],
    }
    rat = []
    for name in scenes:
        for meas in MEASURES:
            rat.extend(ratios(df, name, meas, levels[meas]))
    rdf = pl.DataFrame(rat, infer_schema_length=None)
    rdf.write_parquet(out / ("ratios.parquet" if args.granrs_time == "core" else "ratios_call.parquet"))
    print("\nWall-time ratio (fastest scipy) / (best granrs) at equal error:")
    print(f"{'scene':9s} {'measure':15s} {'error':>7s}  {'best granrs':>22s}  {'fastest scipy':>22s}  {'ratio':>8s}")
    for r in rat:
        g = f"{r['granrs_method']} {r['granrs_seconds']:.4f}s" if r["granrs_seconds"] else "not reached"
        s_ = f"{r['scipy_method']} {r['scipy_seconds']:.3f}s" if r["scipy_seconds"] else "not reached"
        if r["ratio"]:
            ratio = f"{r['ratio']:.0f}x"
        elif r["ratio_lower_bound"]:
            ratio = f">{r['ratio_lower_bound']:.0f}x"
        else:
            ratio = "-"
        print(f"{r['scene']:9s} {r['measure']:15s} {r['level']:7.0e}  {g:>22s}  {s_:>22s}  {ratio:>8s}")
    print(
        f"\nwrote ratios to {out / ('ratios.parquet' if args.granrs_time == 'core' else 'ratios_call.parquet')}"
        + (
            ""
            if getattr(args, "replot", False)
            else f"; runs to {out / 'work_precision.parquet'}, {out / 'reference_checks.parquet'}"
        )
        + (
            ""
            if (getattr(args, "replot", False) and args.granrs_time != "core")
            else f"; figure {out / 'work_precision.png'}"
        )
    )


if __name__ == "__main__":
    main()
