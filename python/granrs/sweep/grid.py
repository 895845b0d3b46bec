"""The grid of a sweep: its points (the cartesian product of the swept
values), each point's scene, and the check that refuses a sweep that
cannot be what was meant before any point runs."""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ..folder.files import json_safe
from ..scene import Scene, SceneError, SceneLike, as_scene, error_key

__all__ = ["sweep_points", "prepare_points", "check_sweep"]


def _plain(value: Any) -> Any:
    """A numpy scalar or array as the matching Python value."""
    tolist = getattr(value, "tolist", None)
    return tolist() if callable(tolist) else value


def sweep_points(params: Mapping[str, Iterable[Any]]) -> list[dict[str, Any]]:
    """The grid (cartesian product, last key fastest) as ``{key: value}``
    dicts, in point-index order."""
    keys = list(params)
    columns: list[list[Any]] = []
    for key in keys:
        raw = params[key]
        if isinstance(raw, (str, bytes)):
            raise ValueError(f"sweep values of {key!r} must be a sequence of values, not a string")
        values = _plain(raw)
        values = [_plain(v) for v in (values if isinstance(values, list) else list(values))]
        if not values:
            raise ValueError(f"sweep key {key!r} has no values")
        columns.append(values)
    return [dict(zip(keys, combo)) for combo in itertools.product(*columns)]


def prepare_points(base: Scene, points: Sequence[Mapping[str, Any]]) -> list[Scene | SceneError]:
    """Each point's scene, or its refusal."""
    out: list[Scene | SceneError] = []
    for values in points:
        try:
            out.append(base.with_values(values))
        except SceneError as err:
            out.append(err)
    return out


def _names(err: SceneError, key: str) -> bool:
    named = error_key(err)
    return named is not None and (named == key or named.startswith(key + "."))


def check_sweep(
    base: SceneLike,
    params: Mapping[str, Iterable[Any]],
    values: bool = True,
    *,
    _prepared: tuple[list[dict[str, Any]], list[Scene | SceneError]] | None = None,
) -> None:
    """Refuse a sweep that cannot be what was meant, before any point runs.

    Raises SceneError (its ``key`` the first swept key at fault) when a
    swept key is refused at every point, each refusal naming that key (a
    misspelt key, an index past the end of a list); and with ``values``,
    when a value of a swept key is refused at every point that has it
    (``chains.0.mass_ratio = -2``, a string for a number). Each problem is
    named once, however many points it spoils. Points refused only in some
    combinations are left to the sweep, as rows with their error.
    """
    if _prepared is None:
        points = sweep_points(params)
        prepared = prepare_points(as_scene(base), points)
    else:
        points, prepared = _prepared
    if not points:
        return
    problems: list[tuple[str, str]] = []
    errors = [p for p in prepared if isinstance(p, SceneError)]
    for key in points[0] if points else {}:
        if len(errors) == len(prepared) and all(_names(e, key) for e in errors):
            messages = list(dict.fromkeys(str(e) for e in errors))
            problems.append((key, messages[0] if len(messages) == 1 else "; ".join(messages[:3])))
            continue
        if not values:
            continue
        by_value: dict[str, list[Scene | SceneError]] = {}
        shown: dict[str, Any] = {}
        for point, outcome in zip(points, prepared):
            ident = json.dumps(json_safe(point[key]), sort_keys=True)
            by_value.setdefault(ident, []).append(outcome)
            shown.setdefault(ident, point[key])
        for ident, outcomes in by_value.items():
            if all(isinstance(o, SceneError) for o in outcomes):
                first = outcomes[0]
                problems.append((key, f"value {shown[ident]!r} is refused at every point: {first}"))
    if problems:
        lines = [f"--set {key}: {message}" if not message.startswith(key) else message for key, message in problems]
        err = SceneError("sweep refused before any point ran:\n  " + "\n  ".join(lines))
        err.key = problems[0][0]  # type: ignore[attr-defined]
        raise err
