"""The response representation against the modal one, measured in one run.

    python benchmarks/bench_response.py            # everything (~ several minutes)
    python benchmarks/bench_response.py --quick    # skip the 1024 x 1024 modal run and the 1e6-step run

Prints, for the reference scene (dt = 0.01, t_end = 150): the transmitted
fraction and time of the exact response (kernel included, and with the
kernel cached), of modal runs at 128 x 128 (the default) ... 1024 x 1024
counts; a 46-point mass-ratio sweep with the shared kernel against modal
counts of comparable accuracy; the cost of 1e4, 1e5, 1e6 response steps
(time ratio per decade); the kernel's time and bytes.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import granrs


def reference(**values: object) -> granrs.Scene:
    base = granrs.Scene.reference().with_values({"output.granules": False, "output.interface": False})
    return base.with_values(values) if values else base


def response_scene(**values: object) -> granrs.Scene:
    d = reference().to_dict(defaults=False)
    b = d["boundary"]
    b.pop("modes", None)
    b["representation"] = "response"
    b["kernel"] = "exact"
    scene = granrs.Scene.from_dict(d)
    return scene.with_values(values) if values else scene


def timed(scene: granrs.Scene) -> tuple[dict, float]:
    t0 = time.perf_counter()
    res = granrs.simulate(scene, progress=False)
    return res.summary, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()

    print("== reference scene, dt = 0.01, t_end = 150")
    s, t_cold = timed(response_scene())
    s2, t_warm = timed(response_scene())
    exact = s["transmitted_fraction"]
    print(
        f"exact response     tf = {exact:.10f}  {t_cold:7.3f} s (kernel {s['kernel_seconds']:.3f} s, "
        f"run {s['wall_seconds']:.3f} s)  cached kernel: {t_warm:.3f} s  energy error {s['energy_error']:.2e}"
        f"  kernel error {s['kernel_error']:.1e}, {s['kernel_images']} sources"
    )
    counts = [128, 256, 512] + ([] if args.quick else [1024])
    modal_times = {}
    for n in counts:
        m, t = timed(reference(**{"boundary.modes": [n, n]}))
        modal_times[n] = t
        print(
            f"modal {n:4d} x {n:<4d}  tf = {m['transmitted_fraction']:.10f}  {t:7.3f} s  ({m['modes']} modes)"
            f"  |tf - exact| = {abs(m['transmitted_fraction'] - exact):.2e}   time / exact {t / t_cold:6.1f}x"
        )

    print("== time-step convergence of the exact response (no modes; dt = contact time / n)")
    contact = 1.8052625504572353
    fractions = {}
    for n in (200, 400, 800, 1600):
        s, t = timed(response_scene(**{"solver.dt": contact / n}))
        fractions[n] = s["transmitted_fraction"]
        print(
            f"n = {n:4d}  tf = {s['transmitted_fraction']:.12f}  energy error {s['energy_error']:.2e}  "
            f"kernel error {s['kernel_error']:.1e}  {t:.3f} s"
        )
    limit = (4 * fractions[1600] - fractions[800]) / 3
    print(f"Richardson limit (n = 800, 1600; second order): tf = {limit:.10f}, the untruncated value at dt -> 0")
    for a, b in ((200, 400), (400, 800)):
        order = np.log2(abs(fractions[a] - limit) / abs(fractions[b] - limit))
        print(f"  observed order of the fraction error, n = {a} -> {b}: {order:.2f}")

    print("== 46-point mass-ratio sweep (eps 0.1 .. 1)")
    eps = np.linspace(0.1, 1.0, 46)
    t0 = time.perf_counter()
    table = granrs.sweep(response_scene(), {"chains.0.mass_ratio": eps}, progress=False)
    t_resp = time.perf_counter() - t0
    print(f"response, shared kernel: {t_resp:.2f} s for {table.height} points")
    for n in (256, 512):
        t0 = time.perf_counter()
        mt = granrs.sweep(reference(**{"boundary.modes": [n, n]}), {"chains.0.mass_ratio": eps}, progress=False)
        t_mod = time.perf_counter() - t0
        diff = np.max(np.abs(mt["transmitted_fraction"].to_numpy() - table["transmitted_fraction"].to_numpy()))
        print(
            f"modal {n} x {n}:          {t_mod:.2f} s  (max |tf - exact| over the sweep {diff:.1e})  ratio {t_mod / t_resp:.1f}x"
        )

    print("== cost growth of the response path (unbounded membrane, no output but energy every 1000 steps)")
    steps = [10_000, 100_000] + ([] if args.quick else [1_000_000])
    last = None
    for n in steps:
        d = response_scene().to_dict(defaults=False)
        d["boundary"].pop("size")
        d["boundary"]["unbounded"] = True
        d["chains"][0].pop("at", None)
        d["t_end"] = n * 0.01
        d["output"]["every"] = 1000
        s, t = timed(granrs.Scene.from_dict(d))
        info = granrs.Scene.from_dict(d).info()
        per = s["wall_seconds"] / n * 1e9
        ratio = "" if last is None else f"  x{t / last:.1f} per decade"
        print(
            f"{n:>9d} steps: {t:8.2f} s (kernel {s['kernel_seconds']:.2f} s, run {s['wall_seconds']:.2f} s = {per:.0f} ns/step)"
            f"  kernel + history {info['memory_modes'] / 1e6:.1f} MB{ratio}"
        )
        last = t


if __name__ == "__main__":
    main()
