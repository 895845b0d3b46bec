"""Running one scene."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, Protocol

from . import _core
from .folder import ResultFolder
from .progress import RunProgress, default_progress
from .result import Result, streamed_result
from .scene import Scene, SceneLike, _refuse, as_scene


class Sink(Protocol):
    """Where a streamed run goes (:class:`granrs.folder.StreamSink`)."""

    def batch(self, table: str, batch: Any) -> None: ...
    def checkpoint(self, blob: bytes, rows: Mapping[str, int] | None = None) -> None: ...


__all__ = ["simulate", "simulate_stream", "stream_into", "default_progress"]


def simulate(
    scene: SceneLike,
    progress: bool | None = None,
    *,
    out: str | os.PathLike[str] | None = None,
    overwrite: bool = False,
) -> Result:
    """Run a scene (a Scene, a scene dict or a path to a TOML/JSON file).

    The core releases the GIL while it runs; Ctrl-C raises KeyboardInterrupt.
    ``progress=None`` shows a progress bar on stderr for long runs when
    stderr is a terminal. Raises SceneError for a refused scene and RunError
    for a failed run.

    Without ``out`` the tables are kept in memory (a run whose tables would
    not fit in ``output.max_memory`` is refused). With ``out`` they are
    streamed into that result folder as the run goes (bounded memory, with
    checkpoints every ``output.checkpoint_every`` steps), the folder appears
    complete or not at all, and the Result reads its tables from it: it is
    the Result :func:`granrs.load` gives for ``out``.
    """
    scene = as_scene(scene)
    if progress is None:
        progress = default_progress()
    if out is None:
        if scene.get("output.checkpoint_every", None) is not None:
            raise _refuse(
                "output.checkpoint_every",
                "checkpoints are written into a result folder: give out= (or use granrs run --out)",
            )
        bar = RunProgress(bool(progress))
        try:
            tables, stats = _core.simulate(scene.to_json(), bar.report if bar.enabled else None)
        finally:
            bar.close()
        return Result(tables, stats, scene)
    with ResultFolder(out, overwrite=overwrite) as folder:
        # First, as granrs run does: a killed run's partial folder holds it.
        folder.write_text("scene.toml", scene.to_toml())
        stream_into(folder, scene, progress=progress).describe_into(folder, scene_toml=False)
    return Result.committed(folder, scene)


def stream_into(
    folder: ResultFolder, scene: Scene, checkpoint: bytes | None = None, progress: bool | None = None
) -> Result:
    """Stream a run into an open result folder (:func:`simulate_stream`) and
    return its Result, summarised from the rows written (see
    :func:`granrs.result.streamed_result`)."""
    stats = simulate_stream(scene, folder.sink(), checkpoint=checkpoint, progress=progress)
    return streamed_result(folder, stats, scene)


#: Rows per table the core holds before it hands them to the sink.
STREAM_ROWS = 65536


def simulate_stream(
    scene: SceneLike,
    sink: Sink,
    checkpoint: bytes | None = None,
    progress: bool | None = None,
    checkpoint_every: int | None = None,
) -> dict[str, Any]:
    """Run a scene with its tables streamed to ``sink`` as they are
    recorded (a chunk of at most ``STREAM_ROWS`` rows per table at a time),
    so that a run of any length needs memory for its model and one chunk
    only. Every ``checkpoint_every`` steps (default: the scene's
    ``output.checkpoint_every``) the sink receives the run's state, after
    every row before it; ``checkpoint`` (such a state) continues a run, and
    the sink then receives only the rows after it. Returns the core's
    statistics; raises SceneError, RunError or KeyboardInterrupt (Ctrl-C),
    after which the rows handed over stay with the sink.
    """
    scene = as_scene(scene)
    if checkpoint_every is None:
        checkpoint_every = scene.get("output.checkpoint_every", None)
    if progress is None:
        progress = default_progress()
    run = _core.start_run(scene.to_json(), STREAM_ROWS, checkpoint_every, checkpoint)
    bar = RunProgress(bool(progress))
    try:
        while True:
            try:
                event = run.next(0.1)
            except KeyboardInterrupt:
                run.cancel()
                raise
            if event is None:
                if bar.due():
                    bar.update(run.progress())
                continue
            if event[0] == "rows":
                for name, table in event[1].items():
                    sink.batch(name, table)
            elif event[0] == "checkpoint":
                sink.checkpoint(event[1], dict(event[3]))
            else:
                return dict(event[1])
    finally:
        bar.close()
