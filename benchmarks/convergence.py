"""Observed order of every granrs scheme (issue 3, item 2), and the data for
the accuracy presets.

    python benchmarks/convergence.py            # reference scene + chain scene (~2 min)
    python benchmarks/convergence.py --quick    # fewer steps (~30 s)

Scenes
  reference  the built-in `paper` scene's system (dimer N = 20 on the
             200 x 200 membrane, 128 x 128 modes -> 1464 kept, disk load,
             t_end = 150); its solver keys dropped. On this scene also the
             response path (the same membrane on its exact contact
             responses, no modes): `iterative` on it, and the presets'
             Richardson extrapolation of it, both against the untruncated
             limit RESPONSE_LIMIT.
  chain      N = 100 homogeneous chain, free end, V0 = 1, t_end = 150: the
             same schemes without a boundary (iterative and splitting are
             then the same velocity Verlet).
  collision  two equal granules (m = k = 1), free end, V0 = 1, t_end = 6:
             one Hertz impact whose exact outcome is known (granule 0 stops,
             granule 1 leaves at V0); the "fraction" error is
             |v_0| + |v_1 - V0| at t_end. The cleanest view of the order lost
             at contact onset and release.

For each fixed-step scheme (iterative, splitting, splitting4, and the
graded graded4 and graded6 up to GRADED_MAX steps per contact) the step is
dt = contact_time / n for n steps per fastest contact (contact_time from the
model's estimate, summary['contact_time'] = 1.805 on the reference scene), n
from 10 to 1500. Measured per run: the relative energy error max|E - E0|/E_in
(the core's own, every step), the transmitted-fraction error (chain:
ejected fraction, kinetic energy of the last 10 granules at t_end / E_in)
against granrs `adaptive` at tolerance 1e-12, and the stepping-loop wall time
(summary wall_seconds, best of 2 below 1 s). `adaptive` is run at tolerances
1e-4 .. 1e-11 for its error-versus-tolerance slope; in the figure it sits
at its mean steps per contact (steps x contact_time / t_end).

Observed order: the least-squares slope of log(error) on log(dt) over the
points whose error is > 30x the error floor - all of them, the coarse half
(n <= 200) and the fine half (n >= 200) - and the local slopes between
successive steps. Where the Hertz 3/2 law's non-smoothness at contact onset
and release lowers the order (splitting4: ~2.5 instead of 4), these show it;
the local slopes of splitting4 scatter because each dt puts the contact
events at a different phase of the step.

Output: results/convergence/convergence.parquet (one row per run),
orders.parquet, presets.parquet, convergence.png.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import polars as pl

import granrs

SCHEMES = ("iterative", "splitting", "splitting4", "graded4", "graded6")
#: the graded methods reach the error floor long before this many steps per
#: contact, and cost most of the run beyond it
GRADED_MAX = 300
#: each scene's t_end, for adaptive's mean steps per contact
T_END = {"reference": 150.0, "chain": 150.0, "collision": 6.0}
#: the reference scene's transmitted fraction without mode truncation, the
#: dt -> 0 limit of the response path (docs/numerics.md, Extrapolated runs)
RESPONSE_LIMIT = 0.37741115132
RESPONSE_STEPS = (25, 50, 100, 200, 400, 800, 1600)
EJECT_LAST = 10
FLOOR_FACTOR = 30.0


def reference_scene():
    d = granrs.Scene.builtin("paper").to_dict(defaults=False)
    d.pop("solver", None)
    d["name"] = "convergence-reference"
    d["output"] = {"every": 10**9, "energy": False, "interface": False, "granules": False}
    return d


def response_rows(scene, tc, steps):
    """The reference scene's membrane on its exact contact responses:
    `iterative` at Tc/n, and the presets' extrapolation from Tc/n (and its
    twins at half and twice the step), errors against RESPONSE_LIMIT."""
    base = {k: (dict(v) if isinstance(v, dict) else v) for k, v in scene.items()}
    b = {k: v for k, v in base["boundary"].items() if k not in ("modes", "omega_max")}
    base["boundary"] = {**b, "representation": "response"}
    rows = []
    for label, accuracy in (("response", None), ("response extrapolated", "balanced")):
        for n in steps:
            d = dict(base)
            d["solver"] = {"dt": tc / n, "max_energy_error": 1.0}
            if accuracy:
                d["solver"]["accuracy"] = accuracy
            else:
                d["solver"]["method"] = "iterative"
            r = granrs.simulate(granrs.Scene.from_dict(d), progress=False).summary
            rows.append(
                {
                    "scene": "reference",
                    "method": label,
                    "steps_per_contact": n,
                    "dt": tc / n,
                    "tolerance": None,
                    "wall_seconds": r["wall_seconds"],
                    "energy_error": r["energy_error"],
                    "fraction": r["transmitted_fraction"],
                    "steps": int(r["steps"]),
                    "contact_time": r["contact_time"],
                    "rejected_steps": None,
                    "fraction_error": abs(r["transmitted_fraction"] - RESPONSE_LIMIT),
                }
            )
            print(
                f"  {label:22s} n={n:5d}  E {r['energy_error']:.3e}  frac err {rows[-1]['fraction_error']:.3e}  {r['wall_seconds']:.4f} s",
                flush=True,
            )
    return rows


def chain_scene():
    return {
        "units": "scaled",
        "name": "convergence-chain",
        "t_end": 150.0,
        "boundary": {"kind": "free"},
        "chains": [{"kind": "homogeneous", "granules": 100, "heavy_mass": 1.0, "stiffness": 1.0, "velocity": 1.0}],
        "output": {"every": 10**9, "energy": False, "interface": False, "granules": True},
    }


def collision_scene():
    return {
        "units": "scaled",
        "name": "convergence-collision",
        "t_end": 6.0,
        "boundary": {"kind": "free"},
        "chains": [{"kind": "homogeneous", "granules": 2, "heavy_mass": 1.0, "stiffness": 1.0, "velocity": 1.0}],
        "output": {"every": 10**9, "energy": False, "interface": False, "granules": True},
    }


def run(scene, method, dt=None, tol=None, repeat=2):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in scene.items()}
    d["solver"] = {"method": method, "max_energy_error": 1.0}
    if dt is not None:
        d["solver"]["dt"] = dt
    if tol is not None:
        d["solver"]["tolerance"] = tol
    sc = granrs.Scene.from_dict(d)
    best, res = math.inf, None
    for _ in range(repeat):
        res = granrs.simulate(sc)
        best = min(best, res.summary["wall_seconds"])
        if best > 1.0:
            break
    s = res.summary
    if scene["name"] == "convergence-collision":
        g = res.granules
        v = g.filter(pl.col("t") == g["t"].max()).sort("granule")["v"].to_numpy()
        frac = abs(v[0]) + abs(v[1] - 1.0)
    elif scene["boundary"]["kind"] == "free":
        g = res.granules
        n = scene["chains"][0]["granules"]
        last = g.filter((pl.col("t") == g["t"].max()) & (pl.col("granule") >= n - EJECT_LAST))
        frac = 0.5 * float(np.sum(last["v"].to_numpy() ** 2)) / s["e_in"]  # unit masses
    else:
        frac = s["transmitted_fraction"]
    return {
        "wall_seconds": best,
        "energy_error": s["energy_error"],
        "fraction": frac,
        "steps": int(s["steps"]),
        "contact_time": s["contact_time"],
        "rejected_steps": s.get("rejected_steps"),
    }


def slope(dts, errs):
    dts, errs = np.asarray(dts, float), np.asarray(errs, float)
    if len(dts) < 3:
        return float("nan")
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


def fit_order(n, dts, errs, floor):
    """Slopes of log(err) on log(dt) over the points whose error is above
    FLOOR_FACTOR x floor: all of them, the coarse half (n <= 200 steps per
    contact) and the fine half (n >= 200); plus the local slopes between
    neighbours (fine -> coarse). Events (contact onset/release) falling at a
    different phase of the step for every dt scatter the local slopes of
    splitting4, so the fits over many points are the measured orders."""
    n, dts, errs = (np.asarray(x, float) for x in (n, dts, errs))
    o = np.argsort(dts)
    n, dts, errs = n[o], dts[o], errs[o]
    ok = errs > FLOOR_FACTOR * floor
    local = [
        math.log(errs[i + 1] / errs[i]) / math.log(dts[i + 1] / dts[i])
        if errs[i] > 0 and errs[i + 1] > 0
        else float("nan")
        for i in range(len(dts) - 1)
    ]
    fits = {
        "all": slope(dts[ok], errs[ok]),
        "coarse": slope(dts[ok & (n <= 200)], errs[ok & (n <= 200)]),
        "fine": slope(dts[ok & (n >= 200)], errs[ok & (n >= 200)]),
    }
    used = n[ok]
    return (
        fits,
        (float(used.min()) if used.size else float("nan"), float(used.max()) if used.size else float("nan")),
        local,
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument(
        "--scenes", nargs="+", default=["reference", "chain", "collision"], choices=["reference", "chain", "collision"]
    )
    ap.add_argument("--out", default="results/convergence")
    ap.add_argument(
        "--replot", action="store_true", help="only redraw convergence.png from convergence.parquet in --out"
    )
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        plot(pl.read_parquet(out / "convergence.parquet"), out / "convergence.png")
        return
    per_contact = (
        [10, 20, 50, 100, 200, 500, 1000]
        if args.quick
        else [10, 15, 20, 30, 50, 70, 100, 150, 200, 300, 500, 700, 1000, 1500]
    )
    tols = [1e-4, 1e-6, 1e-8, 1e-10] if args.quick else [10.0**-e for e in range(4, 12)]

    rows, orders = [], []
    for name in args.scenes:
        scene = {"reference": reference_scene, "chain": chain_scene, "collision": collision_scene}[name]()
        ref = run(scene, "adaptive", tol=1e-12, repeat=1)
        if name == "collision":
            ref["fraction"] = 0.0  # the "fraction" is already the error against the exact outcome
        tc = ref["contact_time"]
        # floor of the fraction error: the reference against an independent fine run
        fine = run(scene, "splitting4", dt=tc / 4000, repeat=1)
        floor_f = max(abs(fine["fraction"] - ref["fraction"]), 1e-15)
        print(
            f"\n=== {name}: contact_time {tc:.4f}; reference adaptive 1e-12: fraction {ref['fraction']:.12f}, energy error {ref['energy_error']:.2e}, "
            f"{ref['wall_seconds']:.2f} s; splitting4 at {4000} steps/contact differs by {floor_f:.1e}",
            flush=True,
        )
        for method in SCHEMES:
            for n in per_contact:
                if method.startswith("graded") and n > GRADED_MAX:
                    continue
                r = run(scene, method, dt=tc / n)
                rows.append(
                    {
                        "scene": name,
                        "method": method,
                        "steps_per_contact": n,
                        "dt": tc / n,
                        "tolerance": None,
                        **r,
                        "fraction_error": abs(r["fraction"] - ref["fraction"]),
                    }
                )
                print(
                    f"  {method:10s} n={n:5d} dt={tc / n:.5f}  E {r['energy_error']:.3e}  frac err {rows[-1]['fraction_error']:.3e}  {r['wall_seconds']:.4f} s",
                    flush=True,
                )
        for tol in tols:
            r = run(scene, "adaptive", tol=tol)
            rows.append(
                {
                    "scene": name,
                    "method": "adaptive",
                    "steps_per_contact": None,
                    "dt": None,
                    "tolerance": tol,
                    **r,
                    "fraction_error": abs(r["fraction"] - ref["fraction"]),
                }
            )
            print(
                f"  adaptive   tol={tol:.0e}  E {r['energy_error']:.3e}  frac err {rows[-1]['fraction_error']:.3e}  {r['wall_seconds']:.4f} s  "
                f"{r['steps']} steps, {r['rejected_steps']} rejected",
                flush=True,
            )

        if name == "reference":
            rows += response_rows(scene, tc, RESPONSE_STEPS[:-2] if args.quick else RESPONSE_STEPS)
        df = pl.DataFrame([r for r in rows if r["scene"] == name], infer_schema_length=None)
        print(
            f"\nobserved orders on {name}: slope of log error on log dt over the points above {FLOOR_FACTOR:g}x the error floor "
            f"(all | n <= 200 steps per contact | n >= 200), and the local slopes fine -> coarse:"
        )
        fitted = SCHEMES + (("response", "response extrapolated") if name == "reference" else ())
        for method in fitted:
            sub = df.filter(pl.col("method") == method)
            for meas, floor in (("energy_error", max(ref["energy_error"], 1e-14) / 10), ("fraction_error", floor_f)):
                fits, used, local = fit_order(
                    sub["steps_per_contact"].to_numpy(), sub["dt"].to_numpy(), sub[meas].to_numpy(), floor
                )
                orders.append(
                    {
                        "scene": name,
                        "method": method,
                        "measure": meas,
                        "order": fits["all"],
                        "order_coarse": fits["coarse"],
                        "order_fine": fits["fine"],
                        "n_min": used[0],
                        "n_max": used[1],
                        "local_slopes": local,
                    }
                )
                loc = " ".join(f"{x:4.1f}" for x in local)
                print(
                    f"  {method:10s} {meas:15s} order {fits['all']:5.2f} | {fits['coarse']:5.2f} | {fits['fine']:5.2f}  "
                    f"(n {used[0]:.0f}..{used[1]:.0f}); local: {loc}"
                )
        sub = df.filter(pl.col("method") == "adaptive")
        for meas in ("energy_error", "fraction_error"):
            t, e = sub["tolerance"].to_numpy(), sub[meas].to_numpy()
            ok = e > 0
            p = np.polyfit(np.log(t[ok]), np.log(e[ok]), 1)[0]
            orders.append(
                {
                    "scene": name,
                    "method": "adaptive",
                    "measure": meas,
                    "order": float(p),
                    "order_coarse": None,
                    "order_fine": None,
                    "n_min": None,
                    "n_max": None,
                    "local_slopes": [],
                }
            )
            print(f"  adaptive   {meas:15s} error ~ tolerance^{p:.2f}")

    df = pl.DataFrame(rows, infer_schema_length=None)
    df.write_parquet(out / "convergence.parquet")
    pl.DataFrame(orders, infer_schema_length=None).write_parquet(out / "orders.parquet")

    # preset candidates on the reference scene
    if "reference" in args.scenes:
        ref_df = df.filter(pl.col("scene") == "reference")
        pres = ref_df.filter(
            pl.col("steps_per_contact").is_in([20, 50, 100, 200, 500, 1000]) | (pl.col("method") == "adaptive")
        )
        pres = pres.select(
            [
                "method",
                "steps_per_contact",
                "tolerance",
                "dt",
                "energy_error",
                "fraction_error",
                "wall_seconds",
                "steps",
            ]
        )
        pres.write_parquet(out / "presets.parquet")
        print("\npreset candidates on the reference scene (1464 modes, t_end 150):")
        print(
            f"{'method':10s} {'steps/contact':>13s} {'tol':>7s} {'dt':>8s} {'energy err':>10s} {'frac err':>9s} {'wall s':>7s}"
        )
        for r in pres.iter_rows(named=True):
            spc = f"{r['steps_per_contact']}" if r["steps_per_contact"] else "-"
            tol = f"{r['tolerance']:.0e}" if r["tolerance"] else "-"
            dt = f"{r['dt']:.5f}" if r["dt"] else "-"
            print(
                f"{r['method']:10s} {spc:>13s} {tol:>7s} {dt:>8s} {r['energy_error']:10.2e} {r['fraction_error']:9.2e} {r['wall_seconds']:7.3f}"
            )

    plot(df, out / "convergence.png")
    print(f"\nwrote {out / 'convergence.parquet'}, {out / 'orders.parquet'}, {out / 'convergence.png'}")


def plot(df, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granrs.plots import JOURNAL_RC

    # fonts >= 9 pt at the saved size, as every granrs figure
    matplotlib.rcParams.update(JOURNAL_RC)

    scenes = df["scene"].unique(maintain_order=True).to_list()
    fig, axes = plt.subplots(len(scenes), 2, figsize=(10, 3.8 * len(scenes)), squeeze=False)
    # iterative and splitting give nearly the same errors: iterative is
    # drawn dashed with open markers so that both stay visible
    style = {
        "iterative": dict(color="C0", marker="o", ls="--", mfc="none"),
        "splitting": dict(color="C1", marker="s", ls="-"),
        "splitting4": dict(color="C2", marker="^", ls="-"),
        "graded4": dict(color="C3", marker="v", ls="-"),
        "graded6": dict(color="C4", marker="D", ls="-"),
        "adaptive": dict(color="C5", marker="*", ls="-"),
        "response": dict(color="C7", marker="x", ls="-."),
        "response extrapolated": dict(color="k", marker="P", ls="-."),
    }
    for i, scene in enumerate(scenes):
        sub = df.filter(pl.col("scene") == scene)
        tc = sub["contact_time"].drop_nulls()[0]
        for j, (meas, lab) in enumerate(
            (
                ("energy_error", "relative energy error"),
                (
                    "fraction_error",
                    {
                        "reference": "transmitted-fraction error",
                        "chain": "ejected-fraction error",
                        "collision": "outgoing-velocity error (exact)",
                    }[scene],
                ),
            )
        ):
            ax = axes[i][j]
            for m, st in style.items():
                r = sub.filter(pl.col("method") == m)
                if r.height == 0:
                    continue
                if m == "adaptive":
                    # no fixed step: its mean steps per contact time
                    x = r["steps"].to_numpy() * tc / T_END[scene]
                    order = np.argsort(x)
                    x, y = x[order], r[meas].to_numpy()[order]
                    label = "adaptive (mean steps)"
                else:
                    r = r.sort("dt")
                    x, y = r["steps_per_contact"].to_numpy(), r[meas].to_numpy()
                    label = {"response": "response (no modes)", "response extrapolated": "response, extrapolated"}.get(
                        m, m
                    )
                ax.loglog(x, np.maximum(y, 1e-16), ms=4, lw=1, label=label, **st)
            # guides from splitting4's coarsest point: the nominal order 4 and the measured ~2.5
            r = sub.filter(pl.col("method") == "splitting4").sort("dt", descending=True)
            xc, yc = float(r["steps_per_contact"][0]), float(r[meas][0])
            x0 = np.array([xc, float(r["steps_per_contact"][-1])])
            for p, ls in ((4, "--"), (2.5, ":")):
                ax.loglog(x0, yc * (x0 / xc) ** (-p), ls, color="grey", lw=0.9, label=f"slope {p:g}")
            ax.set_xlabel(f"steps per fastest contact (dt = {tc:.3f} / n)")
            ax.set_ylabel(lab)
            ax.set_title(f"{scene}: {lab}")
            ax.grid(True, which="major", alpha=0.3)
            if scene == "reference" and j == 1:
                ax.text(
                    0.98,
                    0.98,
                    "modes: vs adaptive 1e-12 on the same modes\nresponse: vs the untruncated limit",
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=8,
                )
    # one legend for every panel, below them: inside, it hid the graded
    # and adaptive points
    handles = {}
    for ax in np.ravel(axes):
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=5, frameon=False)
    fig.tight_layout(rect=(0, 0.06 if len(scenes) > 1 else 0.12, 1, 1))
    fig.savefig(path, dpi=80)
    plt.close(fig)


if __name__ == "__main__":
    main()
