"""Transmitted fraction of the reference scene versus the mode count, for the
disk load and the point load (issue 3, item 2).

    python benchmarks/mode_convergence.py               # counts 16 .. 512 (~2 min)
    python benchmarks/mode_convergence.py --max 1024    # also 768, 1024 (262144 kept modes; ~+3 min)
    python benchmarks/mode_convergence.py --quick       # counts 16 .. 128

The scene is granrs.Scene.reference() (dimer N = 20, eps = 0.5 on the
200 x 200 membrane, t_end = 150) with boundary.modes = [m, m] and
boundary.load = "disk" (radius 2) or "point". A centred contact excites
only odd-odd modes: (m/2)^2 kept modes for even m.

Time stepping: splitting4 at dt = contact_time / 200 (0.0090); its own
error in the transmitted fraction is ~2e-8 on this scene (see
convergence.py) and nearly the same at every mode count, so it cancels in
the differences between successive counts. That is checked: every count up
to --check-max is also run at dt = contact_time / 400, and the largest
change of a successive difference is printed.

Printed and stored: the transmitted fraction per count, the difference to
the previous count, and over each doubling m -> 2m the change and the rate
log2(|previous change| / |change|) (a power law |change| ~ m^-p shows as a
constant rate p).

Output: results/mode_convergence/mode_convergence.parquet and
mode_convergence.png.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import polars as pl

import granrs

STEPS_PER_CONTACT = 200
# transmitted fraction of the untruncated boundary (docs/accuracy.md, section 2)
EXACT_LIMIT = 0.3774111514


def scene(m, load, per_contact):
    d = granrs.Scene.reference().to_dict()
    d["boundary"]["modes"] = [m, m]
    d["boundary"]["load"] = load
    if load == "point":
        d["boundary"].pop("patch_radius", None)
    d["solver"] = {"method": "splitting4", "dt": 1.8052625504572353 / per_contact}
    d["output"] = {"every": 10**9, "energy": False, "interface": False, "granules": False}
    return granrs.Scene.from_dict(d)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--max", type=int, default=512, help="largest mode count per direction")
    ap.add_argument("--check-max", type=int, default=256, help="largest count also run at half the step")
    ap.add_argument("--out", default="results/mode_convergence")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    counts = [16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024]
    top = 128 if args.quick else args.max
    counts = [c for c in counts if c <= top]

    rows = []
    for load in ("disk", "point"):
        print(f"\n=== load {load}")
        for m in counts:
            for spc in (STEPS_PER_CONTACT, 2 * STEPS_PER_CONTACT):
                if spc != STEPS_PER_CONTACT and (m > args.check_max or args.quick):
                    continue
                sc = scene(m, load, spc)
                res = granrs.simulate(sc)
                s = res.summary
                rows.append(
                    {
                        "load": load,
                        "m": m,
                        "modes": int(s["modes"]),
                        "steps_per_contact": spc,
                        "dt": s["dt"],
                        "transmitted_fraction": s["transmitted_fraction"],
                        "energy_error": s["energy_error"],
                        "wall_seconds": s["wall_seconds"],
                    }
                )
                if spc == STEPS_PER_CONTACT:
                    print(
                        f"  m = {m:5d} ({s['modes']:6d} modes): transmitted fraction {s['transmitted_fraction']:.10f}  "
                        f"energy error {s['energy_error']:.1e}  {s['wall_seconds']:.2f} s",
                        flush=True,
                    )

    df = pl.DataFrame(rows)
    main_df = df.filter(pl.col("steps_per_contact") == STEPS_PER_CONTACT).sort(["load", "m"])
    main_df = main_df.with_columns(
        (pl.col("transmitted_fraction") - pl.col("transmitted_fraction").shift(1).over("load")).alias(
            "diff_to_previous"
        )
    )
    fine = df.filter(pl.col("steps_per_contact") == 2 * STEPS_PER_CONTACT).sort(["load", "m"])
    fine = fine.with_columns(
        (pl.col("transmitted_fraction") - pl.col("transmitted_fraction").shift(1).over("load")).alias("diff_fine")
    )
    main_df = main_df.join(
        fine.select(["load", "m", "diff_fine", pl.col("transmitted_fraction").alias("tf_half_step")]),
        on=["load", "m"],
        how="left",
    )
    main_df.write_parquet(out / "mode_convergence.parquet")

    summary = {}
    for load in ("disk", "point"):
        sub = main_df.filter(pl.col("load") == load)
        print(
            f"\n{load} load: m, kept modes, transmitted fraction, difference to the previous count, (half-step difference)"
        )
        for r in sub.iter_rows(named=True):
            d = f"{r['diff_to_previous']:+.3e}" if r["diff_to_previous"] is not None else ""
            f = f"({r['diff_fine']:+.3e})" if r["diff_fine"] is not None else ""
            print(f"  {r['m']:5d} {r['modes']:7d}  {r['transmitted_fraction']:.10f}  {d:>11s} {f}")
        chk = sub.filter(pl.col("diff_fine").is_not_null() & pl.col("diff_to_previous").is_not_null())
        if chk.height:
            dd = (chk["diff_fine"] - chk["diff_to_previous"]).abs().max()
            print(f"  largest change of a successive difference when dt is halved: {dd:.1e}")
            summary[f"{load}_dt_sensitivity"] = dd
        m = list(sub["m"].to_numpy())
        tf = sub["transmitted_fraction"].to_numpy()
        # differences over doublings m -> 2m (a constant ratio, so a power law shows as a constant rate)
        dbl = [(a, tf[m.index(2 * a)] - tf[m.index(a)]) for a in m if 2 * a in m]
        print(
            "  over doublings m -> 2m: change of the transmitted fraction (relative), rate log2(|change over m/2 -> m| / |change over m -> 2m|)"
        )
        rates = []
        by_start = dict(dbl)
        for a, d in dbl:
            prev = by_start.get(a // 2) if a % 2 == 0 else None
            rate = math.log2(abs(prev) / abs(d)) if prev and d != 0 else float("nan")
            if math.isfinite(rate):
                rates.append(rate)
            print(f"    {a:4d} -> {2 * a:4d}: {d:+.4e} ({100 * d / tf[m.index(a)]:+.4f}%)  rate {rate:5.2f}")
        summary[f"{load}_doubling_rates"] = rates
    pl.DataFrame([{"key": k, "value": (v if isinstance(v, list) else [v])} for k, v in summary.items()]).write_parquet(
        out / "mode_convergence_rates.parquet"
    )
    plot(main_df, out / "mode_convergence.png")
    print(f"\nwrote {out / 'mode_convergence.parquet'}, {out / 'mode_convergence.png'}")


def plot(df, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granrs.plots import JOURNAL_RC

    # fonts >= 9 pt at the saved size, as every granrs figure
    matplotlib.rcParams.update(JOURNAL_RC)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for load, c, mk in (("disk", "C0", "o"), ("point", "C3", "s")):
        sub = df.filter(pl.col("load") == load).sort("m")
        axes[0].semilogx(
            sub["m"].to_numpy(), sub["transmitted_fraction"].to_numpy(), "-", marker=mk, color=c, label=f"{load} load"
        )
        d = np.abs(np.diff(sub["transmitted_fraction"].to_numpy()))
        m = sub["m"].to_numpy()
        axes[1].loglog(np.sqrt(m[1:] * m[:-1]), np.maximum(d, 1e-16), "-", marker=mk, color=c, label=f"{load} load")
    for load, c in (("disk", "C0"), ("point", "C3")):
        sub = df.filter(pl.col("load") == load).sort("m")
        m = list(sub["m"].to_numpy())
        tf = sub["transmitted_fraction"].to_numpy()
        pts = [(math.sqrt(2) * a, abs(tf[m.index(2 * a)] - tf[m.index(a)])) for a in m if 2 * a in m]
        if pts:
            x, y = np.array(pts).T
            axes[1].loglog(
                x, np.maximum(y, 1e-16), ":", marker="x", color=c, lw=1, label=f"{load}: over doublings m -> 2m"
            )
    # the untruncated value: the exact-kernel response run extrapolated to
    # dt -> 0 (python benchmarks/bench_response.py, time-step section)
    axes[0].axhline(EXACT_LIMIT, color="k", ls="--", lw=0.8, label=f"no modes (exact kernel): {EXACT_LIMIT:.7f}")
    axes[0].set_xlabel("modes per direction m (modes = [m, m]; kept (m/2)^2)")
    axes[0].set_ylabel("transmitted fraction at t_end = 150")
    axes[0].set_title("reference scene: transmitted fraction vs mode count")
    axes[1].set_xlabel("m (geometric mean of successive counts)")
    axes[1].set_ylabel("|difference between successive counts|")
    axes[1].set_title("successive differences")
    for ax in axes:
        ax.grid(True, which="major", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


if __name__ == "__main__":
    main()
