"""Type stubs of the compiled core, ``granrs._core`` (Rust, PyO3).

Every function takes scenes as JSON text so that the Rust side owns parsing
and validation; the Python layer only converts to and from dicts.
"""

from collections.abc import Callable, Sequence
from typing import Any, Literal, final

__all__ = [
    "ArrowTable",
    "assign_values",
    "RunError",
    "Run",
    "SceneError",
    "builtin_scenes",
    "compile_scene",
    "normalize_scene",
    "scene_reference",
    "scene_to_toml",
    "simulate",
    "simulate_many",
    "start_run",
    "sweep_check",
    "sweep_chunk",
    "sweep_point",
    "METRICS",
    "__version__",
]

__version__: str
#: The summary rules' constants and key lists (granrs.metrics reads them).
METRICS: dict[str, Any]

class SceneError(ValueError):
    """A refused scene: ``key`` is the dotted key (``chains.0.at.1``),
    ``value`` what the scene holds there, ``allowed`` what it may hold (each
    None when not known), ``message`` the text after the key."""

    key: str | None
    value: str | None
    allowed: str | None
    message: str | None

class RunError(RuntimeError):
    """A run that had to stop: ``t`` is the scene time (None if it had not
    started) and ``reason`` a short name (``non_finite``, ``energy_bound``,
    ``contact``, ``step_too_small``, ``internal``, ``output``, ``memory``)."""

    t: float | None
    reason: str | None

def normalize_scene(scene_json: str) -> str:
    """Validate a scene; return it as JSON with the plain defaults filled in
    (optional keys that were not given, e.g. ``heavy_mass``, stay absent).

    Raises SceneError.
    """

def assign_values(given_json: str, reference_json: str, values_json: str) -> str:
    """The given scene with dotted keys set (``values_json``: a list of
    [key, value] pairs), as JSON; ``reference_json`` is its normalized form.
    Raises SceneError naming the key."""

def scene_to_toml(scene_json: str) -> str:
    """The TOML text of a scene."""

def builtin_scenes() -> dict[str, str]:
    """Built-in scenes: name -> TOML text (always has ``"reference"``)."""

def scene_reference() -> str:
    """The key tables of docs/scene.md, generated from the schema."""

def compile_scene(scene_json: str) -> dict[str, Any]:
    """Model facts without running: method, dt, steps, modes (kept),
    modes_considered, modes_merged, chains, granules, contact_time,
    patch_radius, records, the memory plan (memory_modes, memory_field,
    memory_tables, max_memory, tables: rows and bytes of each) and the unit
    scales (length_unit, time_unit, mass_unit, energy_unit).

    Raises SceneError.
    """

def simulate(
    scene_json: str, progress: Callable[[int, int], object] | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run one scene in memory; return ``(tables, stats)``.

    ``tables`` maps the names of the recorded tables (among ``energy``,
    ``interface``, ``granules``, ``field``) to Arrow tables that expose
    ``__arrow_c_stream__``. The GIL is released during the run; Ctrl-C raises
    KeyboardInterrupt. ``progress(done, total)``, when given, is called
    every 50 ms while the run goes, with its parts per million done
    (``total`` is 1_000_000); it draws nothing here (see
    :meth:`granrs.progress.RunProgress.report`), and an exception it raises
    stops the run and is raised in its place. Raises TypeError for a
    ``progress`` that is not callable, SceneError (also for a plan over
    ``output.max_memory``) or RunError.
    """

def simulate_many(
    scene_jsons: Sequence[str], progress: Callable[[int, int], object] | None = None
) -> list[tuple[dict[str, Any], dict[str, Any]] | SceneError | RunError]:
    """Run many scenes in parallel over all cores (GIL released).

    A point that is refused or fails gives its exception object in its
    place. Ctrl-C raises KeyboardInterrupt. ``progress(done, total)``, when
    given, is called every 50 ms with the points finished of all, as for
    :func:`simulate`.
    """

def sweep_check(
    given: str, normalized: str, keys: Sequence[str], values: str, threads: int | None = None
) -> list[tuple[int, SceneError]]:
    """Build and validate every point of a sweep's grid (in parallel, on
    ``threads`` threads or one per core): the refused points, by index.

    ``given`` is the base scene's given keys and ``normalized`` its
    normalized form (JSON); ``values`` a JSON list of each key's values.
    Point ``i`` is the cartesian product's ``i``-th, last key fastest.
    """

def sweep_point(given: str, normalized: str, keys: Sequence[str], values: str, index: int) -> tuple[str, list[str]]:
    """Point ``index``'s scene (the given keys with its edits, JSON) and the
    keys dropped there by a sweep over ``boundary.kind``; SceneError if it
    is refused."""

def sweep_chunk(
    given: str,
    normalized: str,
    keys: Sequence[str],
    values: str,
    start: int,
    stop: int,
    threads: int | None = None,
    tables: Sequence[str] | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> tuple[Any, dict[str, list[Any]]]:
    """Run the points at run positions ``start`` to ``stop`` of the grid
    (``boundary.*`` keys vary slowest), GIL released, on ``threads``
    threads (None: one per core). Returns the Arrow table of one row per
    point (``point``, the summary fields, ``dropped`` in a sweep over
    ``boundary.kind``, ``status``, ``error``) and {table: [Arrow table]} of
    the tables named in ``tables`` (None: every recorded one), each led by a
    ``point`` column. ``progress(done, total)`` is called every 50 ms with
    the points finished; Ctrl-C raises KeyboardInterrupt.
    """

def start_run(
    scene_json: str,
    stream_rows: int = 65536,
    checkpoint_every: int | None = None,
    checkpoint: bytes | None = None,
) -> Run:
    """Start a streamed run on its own thread (see :class:`Run`);
    ``checkpoint`` continues one. Raises SceneError."""
@final
class ArrowTable:
    """An Arrow table of the core: record batches of one schema, taken
    zero-copy by polars (``pl.DataFrame(t)``) and pyarrow (``pa.table(t)``)
    through the Arrow PyCapsule interface."""

    def __arrow_c_stream__(self, requested_schema: object | None = None) -> object:
        """The table as an Arrow C stream in a PyCapsule ("arrow_array_stream")."""

    @property
    def num_rows(self) -> int:
        """Rows over every batch."""

    @property
    def column_names(self) -> list[str]:
        """The column names, in order."""

    def __len__(self) -> int: ...

@final
class Run:
    """A streamed run in progress: its rows, checkpoints and end arrive
    through :meth:`next` (at most two chunks are in flight, so the run waits
    for a slow writer)."""

    def next(
        self, timeout: float = 0.05
    ) -> (
        tuple[Literal["rows"], dict[str, Any]]
        | tuple[Literal["checkpoint"], bytes, float, dict[str, int]]
        | tuple[Literal["done"], dict[str, Any]]
        | None
    ):
        """The next event, or None after ``timeout`` seconds: ``("rows",
        {table: arrow table})``, ``("checkpoint", blob, t, {table: rows})``,
        ``("done", stats)``. A failed run raises its error (KeyboardInterrupt
        after :meth:`cancel`)."""

    def cancel(self) -> None:
        """Ask the run to stop at its next step."""

    def progress(self) -> float:
        """Fraction of the run done."""
