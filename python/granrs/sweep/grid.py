"""The grid of a sweep: its points (the cartesian product of the swept
values, last key fastest), each point's scene, and the check that refuses
a sweep that cannot be what was meant before any point runs. The grid goes
to the core as the base scene and one list of values per key
(:class:`Grid`): the core applies and validates each point's edits, so no
Python runs per point."""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from functools import cached_property
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import polars as pl

from .. import _core
from ..folder.files import json_safe
from ..scene import Scene, SceneError, SceneLike, _checked, as_scene, error_key
from .table import _polars_column

__all__ = ["Grid", "sweep_points", "prepare_points", "check_sweep"]


def _plain(value: Any) -> Any:
    """A numpy scalar or array as the matching Python value."""
    tolist = getattr(value, "tolist", None)
    return tolist() if callable(tolist) else value


def sweep_points(params: Mapping[str, Iterable[Any]]) -> list[dict[str, Any]]:
    """The grid (cartesian product, last key fastest) as ``{key: value}``
    dicts, in point-index order."""
    keys, columns = _columns(params)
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


#: What the core reads as "this value cannot be set" (a value JSON cannot
#: hold, such as NaN): the point is refused with the message.
_REFUSED_VALUE = "__granrs_refused__"


def _columns(params: Mapping[str, Iterable[Any]]) -> tuple[list[str], list[list[Any]]]:
    """The swept keys and each one's values as plain Python values."""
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
    return keys, columns


def _for_core(key: str, value: Any) -> Any:
    try:
        return _checked(value, key)
    except SceneError as err:
        text = str(err)
        return {_REFUSED_VALUE: text[len(key) + 2 :] if text.startswith(f"{key}: ") else text}


@dataclass(frozen=True)
class Grid:
    """A sweep's grid as the core takes it: the base scene (the keys given
    and its normalized JSON) and the values of each swept key. Point ``i``
    takes, for key ``k``, value ``digits(i)[k]``; the cartesian product,
    last key fastest. Plain data: it pickles to a dask worker."""

    given: str
    normalized: str
    keys: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]

    @classmethod
    def of(cls, base: Scene, params: Mapping[str, Iterable[Any]]) -> Grid:
        keys, columns = _columns(params)
        return cls(
            json.dumps(base.to_dict(defaults=False)),
            base.to_json(),
            tuple(keys),
            tuple(tuple(c) for c in columns),
        )

    def __len__(self) -> int:
        return int(np.prod([len(v) for v in self.values], dtype=np.int64)) if self.values else 1

    @cached_property
    def values_json(self) -> str:
        return json.dumps([[_for_core(k, v) for v in vs] for k, vs in zip(self.keys, self.values)])

    def core_args(self) -> tuple[str, str, list[str], str]:
        return self.given, self.normalized, list(self.keys), self.values_json

    def digits(self, points: np.ndarray) -> list[np.ndarray]:
        """The value index of each key at each of ``points``."""
        out: list[np.ndarray] = []
        stride = 1
        for values in reversed(self.values):
            out.append((points // stride) % len(values))
            stride *= len(values)
        return out[::-1]

    @cached_property
    def _value_series(self) -> tuple[pl.Series, ...]:
        # typed once: every chunk gathers from them (typing the values
        # anew for each chunk cost 7% of a sweep of 0.4 ms points)
        return tuple(_polars_column(key, [json_safe(v) for v in values]) for key, values in zip(self.keys, self.values))

    def columns(self, points: np.ndarray) -> list[pl.Series]:
        """The swept values at ``points``, one typed column per key."""
        # gathered by polars from index lists: a numpy array handed to
        # polars imports numpy.ma on first use (30 ms, 3% of a 1 s sweep)
        return [series.gather(d.tolist()) for series, d in zip(self._value_series, self.digits(points))]

    def expressions(self, taken: Sequence[str] = ()) -> list[pl.Expr]:
        """The swept values as polars expressions of a ``point`` column (a
        key named like a column in ``taken`` is called ``swept.<key>``):
        lazy, and in the frame's own row order."""
        exprs = []
        stride = 1
        for key, series in reversed(list(zip(self.keys, self._value_series))):
            index = (pl.col("point") // stride) % len(series)
            exprs.append(pl.lit(series).gather(index).alias(f"swept.{key}" if key in taken else key))
            stride *= len(series)
        return exprs[::-1]

    def point_at(self, positions: np.ndarray) -> np.ndarray:
        """The points that run at ``positions``: the ``boundary.*`` keys vary
        slowest, so that a boundary's points run together and share its
        response kernel (as the core's ``Grid::point_at``)."""
        order = sorted(range(len(self.keys)), key=lambda k: not self.keys[k].startswith("boundary."))
        digits: dict[int, np.ndarray] = {}
        rest = np.asarray(positions, dtype=np.int64)
        for k in reversed(order):
            digits[k] = rest % len(self.values[k])
            rest = rest // len(self.values[k])
        index = np.zeros_like(rest)
        for k, values in enumerate(self.values):
            index = index * len(values) + digits[k]
        return index

    def point_values(self, index: int) -> dict[str, Any]:
        digits = self.digits(np.array([index]))
        return {k: self.values[j][int(digits[j][0])] for j, k in enumerate(self.keys)}

    def point_scene(self, index: int) -> tuple[Scene, list[str]]:
        """Point ``index``'s scene and the keys dropped there (a sweep over
        ``boundary.kind``); SceneError if it is refused."""
        given, dropped = _core.sweep_point(*self.core_args(), index)
        return Scene(json.loads(given)), list(dropped)


def check_sweep(
    base: SceneLike,
    params: Mapping[str, Iterable[Any]],
    values: bool = True,
    *,
    _grid: Grid | None = None,
    _threads: int | None = None,
) -> list[tuple[int, SceneError]]:
    """Refuse a sweep that cannot be what was meant, before any point runs.

    Every point's scene is built and validated in the core (in parallel).
    Raises SceneError (its ``key`` the first swept key at fault) when a
    swept key is refused at every point, each refusal naming that key (a
    misspelt key, an index past the end of a list); and with ``values``,
    when a value of a swept key is refused at every point that has it
    (``chains.0.mass_ratio = -2``, a string for a number). Each problem is
    named once, however many points it spoils. Points refused only in some
    combinations are left to the sweep, as rows with their error. Returns
    the refused points, ``[(index, SceneError)]``.
    """
    grid = _grid if _grid is not None else Grid.of(as_scene(base), params)
    refused = list(_core.sweep_check(*grid.core_args(), threads=_threads))
    total = len(grid)
    if not refused or total == 0:
        return refused
    errors = [e for _, e in refused]
    problems: list[tuple[str, str]] = []
    digits = grid.digits(np.array([i for i, _ in refused], dtype=np.int64))
    for k, key in enumerate(grid.keys):
        if len(errors) == total and all(_names(e, key) for e in errors):
            messages = list(dict.fromkeys(str(e) for e in errors))
            problems.append((key, messages[0] if len(messages) == 1 else "; ".join(messages[:3])))
            continue
        if not values:
            continue
        count = len(grid.values[k])
        per_value = total // count
        hits = np.bincount(digits[k], minlength=count)
        for v in np.flatnonzero(hits == per_value):
            first = errors[int(np.flatnonzero(digits[k] == v)[0])]
            problems.append((key, f"value {grid.values[k][int(v)]!r} is refused at every point: {first}"))
    if problems:
        lines = [f"--set {key}: {message}" if not message.startswith(key) else message for key, message in problems]
        err = SceneError("sweep refused before any point ran:\n  " + "\n  ".join(lines))
        err.key = problems[0][0]  # type: ignore[attr-defined]
        raise err
    return refused
