"""One point of a sweep: :func:`run_point` runs it (on a local worker
thread or a dask worker), writes its result folder and says how it ended
(:class:`PointOutcome`); its signature tells a finished point of the same
scene and values from one to run again."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .. import _core
from .._core import RunError, SceneError
from ..folder import ResultFolder
from ..folder.files import json_safe
from ..result import Result
from ..scene import Scene, error_key
from .table import ERROR_COLUMN, STATUS_COLUMN, summary_row

__all__ = ["PointOutcome", "Measure", "run_point", "point_result", "point_signature", "stored_summary"]


def point_signature(scene: Scene, values: Mapping[str, Any], measure: Any = None) -> dict[str, Any]:
    digest = hashlib.sha256(scene.to_json().encode("utf-8")).hexdigest()
    signature = {"values": json_safe(dict(values)), "scene_sha256": digest}
    if measure is not None:
        # A point measured by another function is not finished for this one.
        signature["measure"] = (
            f"{getattr(measure, '__module__', '?')}.{getattr(measure, '__qualname__', repr(measure))}"
        )
    return signature


def stored_summary(point_dir: Path, signature: Mapping[str, Any]) -> dict[str, Any] | None:
    """The stored summary of a finished point, or None if the point must run
    (no summary.json, or it belongs to another scene / other values)."""
    summary_path = point_dir / "summary.json"
    if not summary_path.is_file():
        return None
    try:
        stored_sig = json.loads((point_dir / "point.json").read_text(encoding="utf-8"))
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if stored_sig != json_safe(dict(signature)) or not isinstance(summary, dict):
        return None
    return summary


@dataclass(frozen=True)
class PointOutcome:
    """How one sweep point ended (:func:`run_point`).

    ``status`` is ``"ok"`` (``summary`` holds the point's summary),
    ``"refused"`` (the scene was refused: ``key`` is the dotted key the
    SceneError named, when known) or ``"failed"`` (the run stopped, or
    building or writing its result raised: ``reason`` is the RunError's
    short name, when it was one). ``message`` is the error's text and
    ``exception`` its class name. Plain data, so that it pickles back from
    a dask worker.
    """

    status: Literal["ok", "refused", "failed"]
    summary: dict[str, Any] | None = None
    message: str | None = None
    exception: str | None = None
    key: str | None = None
    reason: str | None = None
    t: float | None = field(default=None, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def error(self) -> str | None:
        """The sweep table's ``error`` text: None when the point ran, else
        ``"refused: <message>"`` or ``"failed: <message>"``."""
        return None if self.status == "ok" else f"{self.status}: {self.message}"

    @classmethod
    def success(cls, summary: dict[str, Any]) -> PointOutcome:
        return cls("ok", summary=summary)

    @classmethod
    def refusal(cls, err: BaseException) -> PointOutcome:
        return cls("refused", message=str(err), exception=type(err).__name__, key=error_key(err))

    @classmethod
    def failure(cls, err: BaseException | str, *, name_type: bool = False) -> PointOutcome:
        """A failed point. ``name_type``: the message starts with the
        exception's class name (an error of Python code, not the core's)."""
        if isinstance(err, str):
            return cls("failed", message=err)
        text = f"{type(err).__name__}: {err}" if name_type else str(err)
        if isinstance(err, RunError):
            t = getattr(err, "t", None)
            return cls(
                "failed",
                message=text,
                exception=type(err).__name__,
                reason=getattr(err, "reason", None),
                t=float(t) if isinstance(t, (int, float)) else None,
            )
        return cls("failed", message=text, exception=type(err).__name__)

    def row(self, head: Mapping[str, Any]) -> dict[str, Any]:
        """The point's row of the sweep table."""
        if self.status == "ok" and self.summary is not None:
            return summary_row(head, self.summary)
        return {**head, STATUS_COLUMN: self.status, ERROR_COLUMN: self.error}


#: ``measure`` of :func:`sweep`: more summary fields from a point's result.
Measure = Callable[[Result], Mapping[str, Any]]


def run_point(
    scene: Scene | str,
    point_dir: str | os.PathLike[str] | None = None,
    signature: Mapping[str, Any] | None = None,
    measure: Measure | None = None,
    tables: Sequence[str] | None = None,
) -> PointOutcome:
    """Run one sweep point; never raises for a bad point.

    ``scene`` is a Scene or its JSON text. Returns a :class:`PointOutcome`:
    status ``"ok"`` with the point's summary (a JSON-safe dict, see
    :func:`granrs.metrics.summarize`, with the fields ``measure(result)``
    adds), or ``"refused"`` / ``"failed"`` with the error. With ``point_dir``, the point's tables
    (``tables``: all recorded ones when None), ``scene.toml``,
    ``point.json`` (``signature``) and ``summary.json`` are written there
    first, as one atomic result folder (:mod:`granrs.folder`) - by whoever
    runs this function: a local worker thread or a dask worker (which then
    needs the same file system).
    """
    try:
        point_scene = scene if isinstance(scene, Scene) else Scene.from_json(scene)
    except SceneError as err:
        return PointOutcome.refusal(err)
    outcome, result = point_result(point_scene, measure)
    if result is None or point_dir is None:
        return outcome
    try:
        # The point's folder appears complete or not at all; one of an
        # earlier sweep with other values is replaced.
        with ResultFolder(point_dir, overwrite=True, metadata=result.provenance()) as folder:
            folder.write_json("point.json", dict(signature or {}))
            result.write_into(folder, tables=tables)
    except Exception as err:  # noqa: BLE001 - a point that fails is a row, never the end of the sweep
        return PointOutcome.failure(err, name_type=True)
    return outcome


def point_result(scene: Scene, measure: Measure | None = None) -> tuple[PointOutcome, Result | None]:
    """Run one point's scene in the core (on one thread); its outcome (the
    summary with the fields ``measure`` adds) and, when it ran, its Result."""
    outcome = _core.simulate_many([_one_thread(scene)])[0]
    if isinstance(outcome, SceneError):
        return PointOutcome.refusal(outcome), None
    if isinstance(outcome, BaseException):
        return PointOutcome.failure(outcome), None
    raw_tables, stats = outcome
    try:
        result = Result(raw_tables, stats, scene)
        if measure is not None:
            extra = measure(result)
            if not isinstance(extra, Mapping):
                raise TypeError(f"measure returned {type(extra).__name__}, not a mapping of summary fields")
            for key, value in extra.items():
                result.annotate(str(key), value)  # summary.json gets the measured fields too
        summary = json_safe(result.summary)
    except Exception as err:  # noqa: BLE001 - a point that fails is a row, never the end of the sweep
        return PointOutcome.failure(err, name_type=True), None
    return PointOutcome.success(summary), result


def _one_thread(scene: Scene) -> str:
    """The scene's JSON for the core, on one thread unless the scene sets
    ``solver.threads``: a sweep's points already fill the cores. The scene a
    point records stays the one the user wrote."""
    data = json.loads(scene.to_json())
    data.setdefault("solver", {}).setdefault("threads", 1)
    return json.dumps(data)
