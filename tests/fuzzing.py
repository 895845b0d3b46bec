"""Scene fuzzing shared by tests/test_fuzz.py (small, in CI) and
benchmarks/fuzz.py (large, outside CI).

A case is a small base scene and a few mutations of it: wrong types,
NaN/inf, huge and tiny values, missing and extra keys, keys of another
kind, kinds swapped, tables made scalars. Each case runs in a worker
process - so that a hang, an abort or an allocation failure is an outcome
and not the end of the fuzzing - through ``Scene`` (validation), ``info``
(compile), ``simulate``, and ``Result.write`` / ``granrs.load``, and is
classified:

* ``refused`` - SceneError naming a dotted key;
* ``run_error`` - RunError;
* ``ran`` - finished, every float in every table finite, written and read
  back;
* ``long`` - valid, but more work than the caller's ``max_work`` (only
  when one is given; the CI suite uses it to stay fast);
* ``BAD`` - anything else: another exception (PanicException included), a
  refusal without a key, a non-finite value in a table, a worker that died
  (abort, allocation failure) or went over the time budget.

Mutations are drawn from a ``random.Random``: seeded for the benchmark, a
hypothesis ``randoms()`` for the tests (which then shrinks them).
"""

from __future__ import annotations

import copy
import json
import math
import multiprocessing
import os
import re
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from functools import cache
from random import Random
from typing import Any

from scenes import chain_scene, membrane_scene

Path_ = tuple[str | int, ...]
Mutation = tuple[str, Path_, Any]

BAD = "BAD"
CLASSES = ("refused", "run_error", "ran", "long", BAD)


# -- the bases --------------------------------------------------------------


def base_scenes() -> dict[str, dict[str, Any]]:
    """Small scenes to mutate: each runs in milliseconds as given."""
    import granrs

    reference = granrs.Scene.reference().to_dict(defaults=False)
    reference["t_end"] = 6.0
    reference["chains"][0]["granules"] = 4

    wall = chain_scene()
    wall["t_end"] = 10.0
    free = chain_scene("free")
    free["t_end"] = 10.0

    membrane = membrane_scene(granules=True)
    membrane["t_end"] = 10.0
    two = membrane_scene(chains=2)
    two["t_end"] = 10.0

    plate = copy.deepcopy(membrane)
    plate["boundary"] = {
        "kind": "plate",
        "size": [20.0, 20.0],
        "density": 1.0,
        "bending_stiffness": 1.0,
        "foundation": 0.0,
        "modes": [6, 6],
        "load": "disk",
        "patch_radius": 0.5,
    }
    string = copy.deepcopy(membrane)
    string["boundary"] = {
        "kind": "string",
        "size": [20.0],
        "density": 1.0,
        "tension": 1.0,
        "foundation": 0.01,
        "modes": [16],
    }
    string["chains"][0]["at"] = [10.0]

    # accuracy presets choose modes, method and step themselves
    preset = membrane_scene()
    preset["t_end"] = 6.0
    del preset["boundary"]["modes"]
    preset["solver"] = {"accuracy": "fast"}

    custom = chain_scene()
    custom["t_end"] = 10.0
    custom["chains"][0] = {
        "kind": "custom",
        "masses": [1.0, 0.5, 1.0, 0.5, 2.0],
        "gaps": [0.0, 0.01, 0.0, 0.0],
        "stiffness": 1.0,
        "boundary_stiffness": 1.0,
        "velocity": 1.0,
    }

    si = {
        "units": "si",
        "t_end": 2e-4,
        "boundary": {
            "kind": "membrane",
            "size": [0.4, 0.4],
            "density": 3.0,
            "tension": 2.0e4,
            "foundation": 5.0e7,
            "modes": [6, 6],
            "patch_radius": 0.002,
            "youngs_modulus": 7.0e10,
            "poisson_ratio": 0.33,
        },
        "chains": [
            {
                "kind": "dimer",
                "granules": 6,
                "velocity": 1.0,
                "radius": 0.01,
                "density": 7800.0,
                "youngs_modulus": 2.0e11,
                "poisson_ratio": 0.3,
                "light_radius": 0.006,
                "at": [0.15, 0.22],
            }
        ],
        "solver": {"dt": 1e-8},
        "output": {"every": 20, "field": True, "field_grid": [4, 4], "field_every": 100},
    }
    adaptive = membrane_scene()
    adaptive["t_end"] = 10.0
    adaptive["solver"] = {"method": "adaptive", "tolerance": 1e-6}
    field_scene = membrane_scene(field=True, field_grid=[8, 8], field_every=50)
    field_scene["t_end"] = 10.0
    return {
        "reference": reference,
        "wall": wall,
        "free": free,
        "membrane": membrane,
        "two_chains": two,
        "plate": plate,
        "string": string,
        "preset": preset,
        "custom": custom,
        "si": si,
        "adaptive": adaptive,
        "field": field_scene,
    }


@cache
def bases() -> dict[str, dict[str, Any]]:
    return base_scenes()


@cache
def section_keys() -> dict[str, list[str]]:
    """Every key the core takes in each section, from its own message for
    an unknown key (so the fuzzing follows the schema as it changes)."""
    import granrs

    out: dict[str, list[str]] = {}
    probe = granrs.Scene(bases()["wall"])
    for section in ("", "boundary", "chains.0", "solver", "output"):
        key = f"{section}.zz_probe" if section else "zz_probe"
        try:
            probe.with_values({key: 1})
        except granrs.SceneError as err:
            out[section.split(".")[0]] = re.findall(r"`([a-z_0-9]+)`", str(err).partition("expected")[2])
    return out


@cache
def typical_values() -> dict[str, list[Any]]:
    """Values each key holds in some base, by key name."""
    seen: dict[str, list[Any]] = {}

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                if not isinstance(v, (dict, list)) or (isinstance(v, list) and v and not isinstance(v[0], dict)):
                    seen.setdefault(k, [])
                    if v not in seen[k]:
                        seen[k].append(v)
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    for scene in bases().values():
        walk(scene)
    return seen


# -- values and mutations ---------------------------------------------------

SPECIAL_FLOATS = [
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1.7976931348623157e308,
    1e300,
    -1e300,
    1e-300,
    -1e-300,
    5e-324,
    0.0,
    -0.0,
    1e-12,
    1e12,
    1e100,
    1e-100,
    -1.0,
    0.5,
    2.0,
    1e6,
    1e-6,
    1e20,
]
SPECIAL_INTS = [
    0,
    1,
    -1,
    2,
    3,
    7,
    64,
    4096,
    10**5,
    10**6,
    10**7,
    2**31 - 1,
    2**31,
    2**32,
    2**53 + 1,
    2**63 - 1,
    2**63,
    2**64,
    -(2**63),
    10**30,
]
WRONG_TYPES: list[Any] = [
    "",
    "abc",
    "1.0",
    "NaN",
    "membrane",
    True,
    False,
    None,
    [],
    [1.0],
    [1.0, 2.0],
    [1.0, 2.0, 3.0],
    {},
    {"a": 1},
    [[1.0]],
    ["a"],
]
KINDS: dict[str, list[str]] = {
    "boundary.kind": ["membrane", "plate", "string", "wall", "free", "Membrane", "rigid"],
    "chains.kind": ["dimer", "homogeneous", "custom", "trimer"],
    "solver.method": ["iterative", "splitting", "splitting4", "adaptive", "euler"],
    "solver.accuracy": ["fast", "balanced", "reference", "best"],
    "units": ["scaled", "si", "SI", "imperial"],
    "boundary.load": ["disk", "point", "ring"],
}
SCALES = [-300, -100, -30, -12, -6, -3, -1, 1, 3, 6, 12, 30, 100, 300]
UNKNOWN_KEYS = ["zz_unknown", "Tension", "tension ", "mass ratio", "t_End", "modes_", ""]


def _number(rng: Random) -> Any:
    pick = rng.random()
    if pick < 0.5:
        return rng.choice(SPECIAL_FLOATS)
    if pick < 0.75:
        return rng.choice(SPECIAL_INTS)
    sign = -1.0 if rng.random() < 0.2 else 1.0
    return sign * 10.0 ** rng.uniform(-20.0, 20.0)


def random_value(rng: Random, old: Any) -> Any:
    """A replacement for ``old``: often of its own kind but extreme, often
    of another kind altogether."""
    pick = rng.random()
    if isinstance(old, list) and old and not isinstance(old[0], dict) and pick < 0.4:
        length = rng.choice([len(old), len(old), 0, 1, len(old) + 1, 3])
        return [_number(rng) if rng.random() < 0.8 else rng.choice(WRONG_TYPES) for _ in range(length)]
    if isinstance(old, (int, float)) and not isinstance(old, bool) and pick < 0.35:
        try:
            return float(old) * 10.0 ** rng.choice(SCALES)
        except OverflowError:
            return math.inf
    if isinstance(old, str) and pick < 0.3:
        for options in KINDS.values():
            if old in options:
                return rng.choice(options)
    if pick < 0.75:
        return _number(rng)
    return copy.deepcopy(rng.choice(WRONG_TYPES))


def _get(node: Any, path: Path_) -> Any:
    for part in path:
        if isinstance(node, dict) and isinstance(part, str) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
        else:
            raise KeyError(path)
    return node


def _paths(node: Any, prefix: Path_ = ()) -> tuple[list[Path_], list[Path_]]:
    """(leaves, tables) of a scene dict; numeric lists count as leaves and
    so do their entries."""
    leaves: list[Path_] = []
    tables: list[Path_] = []
    if isinstance(node, dict):
        tables.append(prefix)
        for key, value in node.items():
            sub_leaves, sub_tables = _paths(value, (*prefix, key))
            leaves += sub_leaves
            tables += sub_tables
    elif isinstance(node, list) and node and isinstance(node[0], dict):
        for index, value in enumerate(node):
            sub_leaves, sub_tables = _paths(value, (*prefix, index))
            leaves += sub_leaves
            tables += sub_tables
    else:
        leaves.append(prefix)
        if isinstance(node, list):
            leaves += [(*prefix, i) for i in range(len(node))]
    return leaves, tables


def _section(path: Path_) -> str:
    return str(path[0]) if path else ""


def _kind_key(path: Path_) -> str | None:
    name = ".".join(str(p) for p in path if not isinstance(p, int))
    return name if name in KINDS else None


def random_mutations(rng: Random, base: dict[str, Any], most: int = 3) -> list[Mutation]:
    """One to ``most`` mutations of ``base``, each applied to the result of
    the one before."""
    scene = copy.deepcopy(base)
    out: list[Mutation] = []
    for _ in range(rng.randint(1, most)):
        leaves, tables = _paths(scene)
        pick = rng.random()
        mutation: Mutation
        if pick < 0.5 and leaves:
            path = rng.choice(leaves)
            kind = _kind_key(path)
            old = _get(scene, path)
            if kind is not None and rng.random() < 0.7:
                value: Any = rng.choice(KINDS[kind])
            else:
                value = random_value(rng, old)
            mutation = ("set", path, value)
        elif pick < 0.62:
            path = rng.choice(leaves + [t for t in tables if t])
            mutation = ("delete", path, None)
        elif pick < 0.85 and tables:
            table = rng.choice(tables)
            known = section_keys().get(_section(table) if table else "", [])
            node = _get(scene, table)
            absent = [k for k in known if k not in node]
            if absent and rng.random() < 0.8:
                name = rng.choice(absent)
                examples = typical_values().get(name)
                value = (
                    copy.deepcopy(rng.choice(examples)) if examples and rng.random() < 0.6 else random_value(rng, 1.0)
                )
            else:
                name, value = rng.choice(UNKNOWN_KEYS), random_value(rng, 1.0)
            mutation = ("set", (*table, name), value)
        else:
            structural = rng.random()
            chains = scene.get("chains")
            if structural < 0.35 and isinstance(chains, list) and chains:
                mutation = ("append", ("chains",), copy.deepcopy(rng.choice(chains)))
            elif structural < 0.5:
                mutation = ("set", ("chains",), rng.choice([[], {}, "dimer", None]))
            elif structural < 0.75 and tables:
                path = rng.choice([t for t in tables if t] or [("boundary",)])
                mutation = ("set", path, copy.deepcopy(rng.choice(WRONG_TYPES + [1.0, 0])))
            else:
                # a whole section of another base scene
                donor = rng.choice(list(bases().values()))
                section = rng.choice([k for k in donor if isinstance(donor[k], (dict, list))])
                mutation = ("set", (section,), copy.deepcopy(donor[section]))
        out.append(mutation)
        scene = apply(scene, [mutation])
    return out


def apply(base: dict[str, Any], mutations: list[Mutation]) -> dict[str, Any]:
    """``base`` with ``mutations`` applied (one whose path is gone is
    skipped)."""
    scene = copy.deepcopy(base)
    for op, path, value in mutations:
        try:
            parent = _get(scene, path[:-1]) if path else None
        except KeyError:
            continue
        last = path[-1] if path else None
        if op == "append":
            target = _get(scene, path) if isinstance(parent, dict) and last in parent else None
            if isinstance(target, list):
                target.append(copy.deepcopy(value))
        elif op == "delete":
            if isinstance(parent, dict) and last in parent:
                del parent[last]
            elif isinstance(parent, list) and isinstance(last, int) and 0 <= last < len(parent):
                del parent[last]
        elif op == "set":
            if isinstance(parent, dict) and isinstance(last, str):
                parent[last] = copy.deepcopy(value)
            elif isinstance(parent, list) and isinstance(last, int) and 0 <= last < len(parent):
                parent[last] = copy.deepcopy(value)
    return scene


def _repr(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, float) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def describe(base_name: str, mutations: list[Mutation]) -> str:
    """A one-line reproducer: ``wall + boundary.tension = 1e308; delete t_end``."""
    parts = []
    for op, path, value in mutations:
        key = ".".join(str(p) for p in path) or "<scene>"
        if op == "set":
            parts.append(f"{key} = {_repr(value)}")
        elif op == "delete":
            parts.append(f"delete {key}")
        else:
            parts.append(f"{op} {key} <- {_repr(value)}")
    return f"{base_name} + " + "; ".join(parts)


def _preset_reference() -> dict[str, Any]:
    scene = copy.deepcopy(bases()["reference"])
    del scene["boundary"]["modes"]
    scene["solver"] = {"accuracy": scene["solver"].get("accuracy", "balanced")}
    return scene


def issue_reproducers() -> list[tuple[str, dict[str, Any], list[Mutation]]]:
    """The reproducers the two reliability issues list, as cases: on the
    reference scene with t_end = 6 and 4 granules unless they say otherwise.
    (The "accepted and ignored" keys run, so they classify as ``ran``.)"""
    ref = bases()["reference"]
    full = copy.deepcopy(ref)
    full["t_end"] = 150.0
    full["chains"][0]["granules"] = 20
    preset = _preset_reference()
    plate = bases()["plate"]
    wall, free, custom = bases()["wall"], bases()["free"], bases()["custom"]
    return [
        ("reference", ref, [("set", ("boundary", "foundation"), 1e308)]),
        ("reference", ref, [("set", ("boundary", "tension"), 1e300)]),
        ("reference", ref, [("set", ("boundary", "density"), 1e-12)]),
        ("reference", ref, [("delete", ("boundary", "modes"), None), ("set", ("boundary", "omega_max"), 1000.0)]),
        ("reference", ref, [("set", ("solver", "method"), "adaptive"), ("set", ("solver", "tolerance"), 1e-300)]),
        ("reference", ref, [("set", ("output", "field"), True), ("set", ("output", "field_grid"), [4096, 4096])]),
        ("full reference", full, [("set", ("t_end",), 1e6), ("set", ("output", "every"), 1)]),
        ("preset reference", preset, [("set", ("boundary", "patch_radius"), 1e-300)]),
        ("preset reference", preset, [("set", ("boundary", "size"), [1e300, 1e300])]),
        ("reference", ref, [("set", ("boundary", "tension"), math.nan)]),
        ("reference", ref, [("set", ("chains", 0, "velocity"), math.inf)]),
        ("plate", plate, [("set", ("boundary", "tension"), 1.0)]),
        ("reference", ref, [("set", ("boundary", "bending_stiffness"), 1.0)]),
        ("wall", wall, [("set", ("boundary", "tension"), -5.0)]),
        ("free", free, [("set", ("chains", 0, "boundary_stiffness"), 3.0)]),
        ("wall", wall, [("set", ("chains", 0, "youngs_modulus"), 2e11)]),
        ("custom", custom, [("set", ("chains", 0, "heavy_mass"), 2.0)]),
        ("wall", wall, [("set", ("solver", "tolerance"), 1e-9)]),
        ("wall", wall, [("set", ("solver", "mollify"), True)]),
        ("wall", wall, [("set", ("output", "field_grid"), [8, 8])]),
        # the second hostile pass (wrong numbers, aborts, hangs)
        ("wall", wall, [("set", ("solver", "method"), "adaptive"), ("set", ("t_end",), 1e-10)]),
        ("wall", wall, [("set", ("solver", "method"), "adaptive"), ("set", ("t_end",), 1e-12)]),
        ("wall", wall, [("set", ("solver", "method"), "graded4"), ("set", ("t_end",), 5e-324)]),
        (
            "wall",
            wall,
            [
                ("set", ("solver", "method"), "adaptive"),
                ("set", ("t_end",), 1e-8),
                ("set", ("chains", 0, "granules"), 1000),
                ("set", ("output", "every"), 1),
            ],
        ),
        ("reference", ref, [("set", ("solver", "iteration_tolerance"), 1e-2)]),
        ("reference", ref, [("set", ("boundary", "load"), "point")]),
        ("reference", ref, [("set", ("output", "breather_granules"), 5)]),
        ("plate", plate, [("set", ("boundary", "density"), 1e-12), ("set", ("solver", "method"), "splitting")]),
    ]


# -- running one case -------------------------------------------------------


@dataclass
class Outcome:
    cls: str
    detail: str = ""
    stage: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def bad(self) -> bool:
        return self.cls == BAD


def _non_finite(result: Any) -> str | None:
    import polars as pl

    for name, frame in result.tables.items():
        floats = [c for c, t in frame.schema.items() if t in (pl.Float32, pl.Float64)]
        if not floats:
            continue
        bad = frame.select([(~pl.col(c).is_finite()).sum().alias(c) for c in floats]).row(0, named=True)
        worst = {c: n for c, n in bad.items() if n}
        if worst:
            return f"table {name}: non-finite values in {worst}"
    return None


def run_case(scene: Any, report: Any = None, max_work: float | None = None, write: bool = True) -> Outcome:
    """Classify one scene in this process (see the module doc). ``report``
    is told each stage before it starts, with the compiled facts."""
    import granrs
    from granrs.scene import error_key

    say = report or (lambda stage, info=None: None)
    stage = "scene"
    info: dict[str, Any] = {}
    try:
        say("scene")
        parsed = granrs.Scene(scene)
        stage = "compile"
        say("compile")
        info = parsed.info()
        if max_work is not None:
            # the core's estimate: steps (adaptive: its fastest kept mode
            # and damped contact) x passes a step x (modes + granules + 1)
            steps = float(info.get("steps_estimate", info.get("steps", 0)))
            work = float(info.get("work_estimate", steps * (info.get("modes", 0) + info.get("granules", 0) + 1)))
            if work > max_work:
                return Outcome("long", f"{steps:.0f} steps x {info.get('modes')} modes, work {work:.3g}", stage, info)
        stage = "run"
        say("run", info)
        result = granrs.simulate(parsed, progress=False)
        stage = "check"
        say("check", info)
        summary = result.summary
        problem = _non_finite(result)
        if problem is not None:
            return Outcome(BAD, problem, stage, info)
        if write:
            stage = "write"
            with tempfile.TemporaryDirectory(prefix="granrs-fuzz-") as tmp:
                out = result.write(os.path.join(tmp, "run"))
                back = granrs.load(out)
                if back.summary.get("steps") != summary.get("steps") or set(back.tables) != set(result.tables):
                    return Outcome(BAD, "the written result does not read back the same", stage, info)
        return Outcome("ran", "", stage, info)
    except granrs.SceneError as err:
        key = error_key(err)
        if key is None:
            return Outcome(BAD, f"refused without a key: {err}", stage, info)
        return Outcome("refused", key, stage, info)
    except granrs.RunError as err:
        return Outcome("run_error", str(err)[:200], stage, info)
    except KeyboardInterrupt:
        raise
    except BaseException as err:  # noqa: BLE001 - PanicException is a BaseException; every escape is a finding
        where = traceback.extract_tb(err.__traceback__)[-1] if err.__traceback__ else None
        spot = f" ({os.path.basename(where.filename)}:{where.lineno})" if where else ""
        return Outcome(BAD, f"{type(err).__name__}: {str(err)[:200]}{spot}", stage, info)


def _worker_main(conn: Any, memory: int | None) -> None:
    if memory:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    import granrs  # noqa: F401 - imported once, before the first case's clock starts

    conn.send(("ready",))
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        if message is None:
            return
        scene, max_work, write = message

        def report(stage: str, info: Any = None) -> None:
            conn.send(("stage", stage, info or {}))

        outcome = run_case(scene, report, max_work, write)
        conn.send(("outcome", outcome))


def _plan(info: dict[str, Any]) -> str:
    """What the compiled scene asked for, when it got that far: it tells a
    long run from a hang, and an oversized table from a leak."""
    if not info:
        return ""
    facts = [
        f"{k} {info[k]:.4g}" if isinstance(info[k], float) else f"{k} {info[k]}"
        for k in ("steps", "modes", "granules", "records", "dt")
        if k in info
    ]
    return " [" + ", ".join(facts) + "]"


class Worker:
    """A process that runs cases one at a time, replaced when a case kills
    it or overruns ``budget`` seconds. ``memory`` (bytes) caps its address
    space, so a runaway allocation fails there instead of in the machine."""

    def __init__(self, budget: float = 20.0, memory: int | None = 4 << 30) -> None:
        self.budget = budget
        self.memory = memory
        self._ctx = multiprocessing.get_context("spawn")
        self._proc: Any = None
        self._conn: Any = None

    def _start(self) -> None:
        parent, child = self._ctx.Pipe()
        self._proc = self._ctx.Process(target=_worker_main, args=(child, self.memory), daemon=True)
        self._proc.start()
        child.close()
        self._conn = parent
        if not parent.poll(120.0):
            raise RuntimeError("the fuzz worker did not start")
        parent.recv()

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.join()
        self._proc = self._conn = None

    def run(self, scene: Any, max_work: float | None = None, write: bool = True) -> Outcome:
        if self._proc is None or not self._proc.is_alive():
            self._start()
        start = time.monotonic()
        stage, info = "send", {}
        try:
            self._conn.send((scene, max_work, write))
        except (BrokenPipeError, OSError, TypeError, ValueError) as err:
            self._kill()
            return Outcome(BAD, f"cannot hand the case to a worker: {err}", stage)
        while True:
            left = self.budget - (time.monotonic() - start)
            try:
                ready = left > 0 and self._conn.poll(left)
                message = self._conn.recv() if ready else None
            except (EOFError, OSError):
                self._proc.join()
                code = self._proc.exitcode
                self._kill()
                how = f"killed by signal {-code}" if code is not None and code < 0 else f"exited with {code}"
                return Outcome(BAD, f"the worker died ({how}){_plan(info)}", stage, info, time.monotonic() - start)
            if message is None:
                self._kill()
                return Outcome(
                    BAD, f"over the {self.budget:g} s budget{_plan(info)}", stage, info, time.monotonic() - start
                )
            if message[0] == "stage":
                stage, info = message[1], message[2] or info
                continue
            outcome: Outcome = message[1]
            outcome.seconds = time.monotonic() - start
            return outcome

    def close(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            try:
                self._conn.send(None)
                self._proc.join(5.0)
            except OSError:
                pass
        self._kill()
