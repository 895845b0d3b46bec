"""Fuzz the scene schema and the runs behind it, at scale (outside CI).

Every case is a small base scene with a few mutations (see tests/fuzzing.py),
run in a worker process with a time budget and an address-space limit, and
classified: refused with a key / RunError / ran with finite tables / BAD.
Prints the counts by class and every BAD reproducer; --save writes each BAD
case (its full scene as JSON) to a file, one per line.

    python benchmarks/fuzz.py --cases 100000            # the full run
    python benchmarks/fuzz.py --cases 3000 --workers 2 --save bad.jsonl

A case is the same for the same --seed and index, so a reproducer printed
as ``#1234`` is also ``--seed S --only 1234``.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import threading
import time
from collections import Counter, defaultdict
from pathlib import Path
from random import Random

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import fuzzing  # noqa: E402 - after the tests folder is on the path


def case(seed: int, index: int) -> tuple[str, list[fuzzing.Mutation]]:
    rng = Random(f"{seed}-{index}")
    name = rng.choice(sorted(fuzzing.bases()))
    return name, fuzzing.random_mutations(rng, fuzzing.bases()[name])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--budget", type=float, default=20.0, help="seconds a case may take (default 20)")
    parser.add_argument("--memory-gb", type=float, default=4.0, help="address-space limit of a worker (default 4 GB)")
    parser.add_argument(
        "--max-work",
        type=float,
        default=2e7,
        help="classify as 'long' (not run) a valid scene of more work than this: info's work_estimate, steps "
        "(adaptive: its fastest kept mode and damped contact) x passes a step x (modes + granules + 1); "
        "default 2e7, whose runs take seconds; 0 runs every case",
    )
    parser.add_argument("--no-write", action="store_true", help="skip writing and reading back each result")
    parser.add_argument("--only", type=int, action="append", help="run only case INDEX (repeatable)")
    parser.add_argument("--save", type=Path, help="write every BAD case as a JSON line here")
    parser.add_argument(
        "--issue", action="store_true", help="run the reproducers listed in the reliability issue instead"
    )
    args = parser.parse_args()
    if args.issue:
        return issue(args)

    indices = args.only or list(range(args.cases))
    todo: queue.Queue[int] = queue.Queue()
    for index in indices:
        todo.put(index)
    results: dict[int, tuple[str, fuzzing.Outcome]] = {}
    lock = threading.Lock()
    start = time.monotonic()

    def work() -> None:
        worker = fuzzing.Worker(budget=args.budget, memory=int(args.memory_gb * (1 << 30)))
        try:
            while True:
                try:
                    index = todo.get_nowait()
                except queue.Empty:
                    return
                name, mutations = case(args.seed, index)
                scene = fuzzing.apply(fuzzing.bases()[name], mutations)
                outcome = worker.run(scene, args.max_work or None, not args.no_write)
                with lock:
                    results[index] = (fuzzing.describe(name, mutations), outcome)
                    done = len(results)
                    if done % max(1, len(indices) // 20) == 0:
                        bad = sum(1 for _, o in results.values() if o.bad)
                        print(
                            f"  {done}/{len(indices)} cases, {bad} BAD, {time.monotonic() - start:.0f} s",
                            file=sys.stderr,
                            flush=True,
                        )
        finally:
            worker.close()

    threads = [threading.Thread(target=work) for _ in range(max(1, args.workers))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()

    elapsed = time.monotonic() - start
    counts = Counter(o.cls for _, o in results.values())
    print(
        f"{len(results)} cases in {elapsed:.0f} s (seed {args.seed}, budget {args.budget:g} s, {args.memory_gb:g} GB)"
    )
    for cls in fuzzing.CLASSES:
        print(f"  {cls:<10} {counts.get(cls, 0)}")
    stages = Counter((o.cls, o.stage) for _, o in results.values())
    print("by stage reached: " + ", ".join(f"{c}@{s} {n}" for (c, s), n in sorted(stages.items())))

    bad = sorted((i, text, o) for i, (text, o) in results.items() if o.bad)
    groups: dict[str, list[tuple[int, str, fuzzing.Outcome]]] = defaultdict(list)
    for item in bad:
        groups[f"{item[2].stage}: {_family(item[2].detail)}"].append(item)
    if bad:
        print(f"\nBAD: {len(bad)} cases in {len(groups)} families")
    for family, items in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        print(f"\n[{len(items)}] {family}")
        for index, text, outcome in items:
            print(f"  #{index} {text}    -> {outcome.detail[:160]}")
    if args.save and bad:
        with args.save.open("w", encoding="utf-8") as out:
            for index, text, outcome in bad:
                name, mutations = case(args.seed, index)
                scene = fuzzing.apply(fuzzing.bases()[name], mutations)
                row = {"index": index, "case": text, "stage": outcome.stage, "detail": outcome.detail, "scene": scene}
                out.write(json.dumps(row, default=repr) + "\n")
        print(f"\nwrote {len(bad)} BAD cases to {args.save}")
    return 1 if bad else 0


def issue(args: argparse.Namespace) -> int:
    """What each reproducer of the reliability issue does now."""
    worker = fuzzing.Worker(budget=args.budget, memory=int(args.memory_gb * (1 << 30)))
    bad = 0
    try:
        for name, base, mutations in fuzzing.issue_reproducers():
            outcome = worker.run(fuzzing.apply(base, mutations), args.max_work or None, not args.no_write)
            bad += outcome.bad
            text = fuzzing.describe(name, mutations)
            print(f"{outcome.cls:<9} {outcome.stage:<8} {outcome.seconds:7.2f} s  {text}  -> {outcome.detail[:120]}")
    finally:
        worker.close()
    return 1 if bad else 0


def _family(detail: str) -> str:
    """The kind of a BAD outcome, without the numbers that differ per case."""
    import re

    text = re.sub(r"0x[0-9a-f]+", "0x?", detail)
    text = re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "N", text)
    return text[:100]


if __name__ == "__main__":
    raise SystemExit(main())
