"""Scenes: validated, immutable descriptions of one simulation.

A :class:`Scene` keeps two dicts: the values it was *given* and the
*normalized* scene that ``_core.normalize_scene`` returns (plain defaults
filled in; optional keys such as ``heavy_mass`` stay absent until given). Queries and serialisation use the normalized scene;
:meth:`Scene.with_values` edits the given values and validates again, so that
defaults derived from other keys (an accuracy preset, the mode set, SI-derived
stiffnesses) are derived anew instead of being frozen at their old values.
"""

from __future__ import annotations

import copy
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Union

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from . import _core
from ._core import SceneError

__all__ = ["Scene", "SceneLike", "as_scene", "builtin_descriptions", "builtin_scenes", "error_key"]

#: Anything :func:`as_scene` accepts: a Scene, a scene dict or a path to a
#: TOML (or ``.json``) scene file.
SceneLike = Union["Scene", Mapping[str, Any], str, "os.PathLike[str]"]


#: The top-level keys of a scene: a message prefix starting with one of
#: them is a dotted key.
_SECTIONS = ("units", "t_end", "name", "boundary", "chains", "solver", "output")


def error_key(err: BaseException) -> str | None:
    """The dotted key a SceneError names: its ``key`` attribute when the
    core sets one, else the message's prefix before ``": "`` when that is a
    key - a path from a top-level key, or the unknown key the message
    quotes (which may hold spaces: ``tension ``)."""
    key = getattr(err, "key", None)
    if isinstance(key, str) and key:
        return key
    head, sep, rest = str(err).partition(": ")
    if not sep or not head:
        return None
    parts = head.split(".")
    if parts[0] in _SECTIONS or f"`{parts[-1]}`" in rest:
        return head
    return None


def _refuse(key: str, message: str) -> SceneError:
    err = SceneError(f"{key}: {message}" if key else message)
    if key:
        err.key = key  # type: ignore[attr-defined]
    return err


def _plain_json(value: Any, key: str = "") -> Any:
    """``value`` as JSON-ready Python values (numpy scalars and arrays via
    ``tolist``, tuples and sets as lists), refusing what JSON cannot hold
    with the dotted key where it sits - the core would only see a message
    without a place."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise _refuse(key, f"= {value}: must be a finite number")
        return float(value)
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for name, item in value.items():
            if not isinstance(name, str):
                where = f"{key}.{name}" if key else str(name)
                raise _refuse(where, f"key {name!r} is of type {type(name).__name__}, not a string")
            if not name.strip():
                # A dotted key cannot hold an empty part: name it as TOML quotes it.
                where = f'{key}."{name}"' if key else f'"{name}"'
                raise _refuse(where, "a key needs a name")
            out[name] = _plain_json(item, f"{key}.{name}" if key else name)
        return out
    if isinstance(value, (list, tuple)):
        return [_plain_json(item, f"{key}.{i}" if key else str(i)) for i, item in enumerate(value)]
    if isinstance(value, (set, frozenset)):
        try:
            ordered = sorted(value)
        except TypeError:
            ordered = list(value)
        return _plain_json(ordered, key)
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        plain = tolist()
        if plain is value or type(plain) is type(value):
            raise _refuse(key, f"value of type {type(value).__name__} is not a number, string, list or table")
        return _plain_json(plain, key)
    raise _refuse(key, f"value {value!r} of type {type(value).__name__} is not a number, string, list or table")


def _checked(data: Any, key: str = "") -> Any:
    try:
        return _plain_json(data, key)
    except RecursionError as err:
        raise _refuse(key, "nested too deeply") from err


def _dumps(data: Any) -> str:
    return json.dumps(data, allow_nan=False)


def _split_key(key: str) -> list[str | int]:
    if not isinstance(key, str) or not key or any(part == "" for part in key.split(".")):
        raise _refuse(str(key), "not a dotted scene key such as 'chains.0.mass_ratio'")
    return [int(part) if part.lstrip("-").isdigit() else part for part in key.split(".")]


def _lookup(data: Any, key: str) -> Any:
    node = data
    for part in _split_key(key):
        if isinstance(part, int) and isinstance(node, list):
            if not -len(node) <= part < len(node):
                raise KeyError(f"{key}: index {part} out of range (the list has {len(node)} entries)")
            node = node[part]
        elif isinstance(node, dict) and str(part) in node:
            node = node[str(part)]
        else:
            raise KeyError(f"{key}: no such key in the scene")
    return node


def _read_text(path: str | os.PathLike[str]) -> str:
    """A scene file's text: UTF-8 (TOML and JSON both are), or a SceneError
    that says where it is not."""
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SceneError(
            f"{path}: not UTF-8 text (byte 0x{data[err.start]:02x} at offset {err.start}); save the scene as UTF-8"
        ) from err


class Scene:
    """A validated scene. Construct from a dict, TOML or JSON; never mutated.

    >>> s = Scene.reference()
    >>> s2 = s.with_values({"chains.0.mass_ratio": 0.3})
    """

    __slots__ = ("_given", "_data", "_json")

    def __init__(self, data: Mapping[str, Any]) -> None:
        """Validate ``data`` with the core; raises SceneError if it is refused."""
        if isinstance(data, Scene):
            data = data._given
        if not isinstance(data, Mapping):
            raise SceneError(f"a scene is a table of keys, not {type(data).__name__}")
        given = _checked(dict(data))
        normalized = _core.normalize_scene(_dumps(given))
        self._given: dict[str, Any] = given
        self._json: str = normalized
        self._data: dict[str, Any] = json.loads(normalized)

    # -- construction -------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scene:
        """A scene from a dict with the structure of the TOML file."""
        return cls(data)

    @classmethod
    def from_toml_str(cls, text: str, origin: str | None = None) -> Scene:
        """A scene from TOML text; malformed TOML raises SceneError (naming
        ``origin``, e.g. the file, when given)."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            where = f"{origin}: " if origin else ""
            raise SceneError(f"{where}not valid TOML: {err}") from err
        return cls(data)

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Scene:
        """A scene from a TOML file (OSError if it cannot be read; SceneError
        if it is not UTF-8 text)."""
        return cls.from_toml_str(_read_text(path), origin=str(path))

    @classmethod
    def from_json(cls, text_or_path: str | os.PathLike[str]) -> Scene:
        """A scene from JSON text (starting with ``{``) or a JSON file."""
        if isinstance(text_or_path, str) and text_or_path.lstrip().startswith("{"):
            text, origin = text_or_path, "scene"
        else:
            text, origin = _read_text(text_or_path), str(text_or_path)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise SceneError(f"{origin}: not valid JSON: {err}") from err
        return cls(data)

    @classmethod
    def builtin(cls, name: str) -> Scene:
        """A built-in scene by name (see :func:`builtin_scenes`)."""
        scenes = builtin_scenes()
        if name not in scenes:
            raise SceneError(f"no built-in scene {name!r}; built-in scenes: {', '.join(sorted(scenes))}")
        return cls.from_toml_str(scenes[name])

    @classmethod
    def reference(cls) -> Scene:
        """The built-in reference scene (a dimer chain on a membrane)."""
        return cls.builtin("reference")

    # -- queries ------------------------------------------------------------

    def to_dict(self, defaults: bool = True) -> dict[str, Any]:
        """A copy of the scene; ``defaults=False`` gives only the values given."""
        return copy.deepcopy(self._data if defaults else self._given)

    def to_json(self, defaults: bool = True, indent: int | None = None) -> str:
        """The scene as JSON text (normalized unless ``defaults=False``)."""
        if indent is None and defaults:
            return self._json
        return json.dumps(self._data if defaults else self._given, indent=indent)

    def to_toml(self, defaults: bool = True) -> str:
        """The scene as TOML text, written by the core."""
        return _core.scene_to_toml(self._json if defaults else _dumps(self._given))

    def write_toml(self, path: str | os.PathLike[str], defaults: bool = True) -> Path:
        """Write :meth:`to_toml` to ``path``; returns the path."""
        target = Path(path)
        target.write_text(self.to_toml(defaults), encoding="utf-8")
        return target

    def get(self, key: str, default: Any = ...) -> Any:
        """The value at a dotted key, e.g. ``"chains.0.mass_ratio"``.

        Integer parts index lists. A missing key (including an optional one
        the scene leaves to the core, e.g. ``chains.0.heavy_mass``) raises
        KeyError unless a ``default`` is given.
        """
        try:
            return copy.deepcopy(_lookup(self._data, key))
        except KeyError:
            if default is ...:
                raise
            return default

    def with_values(self, values: Mapping[str, Any]) -> Scene:
        """A new validated scene with dotted keys set, e.g.
        ``{"chains.0.mass_ratio": 0.3, "boundary.foundation": 0.01}``.

        Raises SceneError naming the key if a path cannot be set or the new
        scene is refused.
        """
        # the core sets them, by the rule every sweep point uses: missing
        # tables are created, an integral float becomes an int where the
        # normalized scene holds an int (np.linspace can sweep a count)
        pairs = []
        for key, value in values.items():
            if not isinstance(key, str):
                raise _refuse(str(key), "not a dotted scene key such as 'chains.0.mass_ratio'")
            pairs.append([key, _checked(value, key)])
        given = _core.assign_values(_dumps(self._given), self._json, _dumps(pairs))
        return Scene(json.loads(given))

    def on_boundary(self, boundary: Mapping[str, Any], values: Mapping[str, Any] | None = None) -> Scene:
        """The same chains on another boundary: ``boundary`` replaces the
        whole ``[boundary]`` table, and the chain keys the new boundary does
        not take are dropped with it (``at`` off a membrane, plate or string;
        ``boundary_stiffness``, ``boundary_gap`` and ``output.interface`` on a
        free end) - every
        other key stays, and ``values`` (dotted keys) are set after.
        """
        given = copy.deepcopy(self._given)
        given["boundary"] = json.loads(_dumps(dict(boundary)))
        kind = given["boundary"].get("kind", "free")
        stale = set()
        if kind not in ("membrane", "plate", "string"):
            stale.add("at")
        if kind == "free":
            stale |= {"boundary_stiffness", "boundary_gap"}
        for chain in given.get("chains", []):
            for key in stale:
                chain.pop(key, None)
        if kind == "free":
            given.get("output", {}).pop("interface", None)
        out = Scene(given)
        return out.with_values(values) if values else out

    def info(self) -> dict[str, Any]:
        """Model facts from the core without running: modes kept and
        considered, dt, method, steps, chains, granules, ..."""
        return dict(_core.compile_scene(self._json))

    @property
    def name(self) -> str | None:
        """The scene's ``name`` key, if it has one."""
        name = self._data.get("name")
        return name if isinstance(name, str) else None

    # -- protocol -----------------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        return self._data == other._data

    def __hash__(self) -> int:
        return hash(json.dumps(self._data, sort_keys=True))

    def __repr__(self) -> str:
        boundary = self._data.get("boundary", {})
        kind = boundary.get("kind") if isinstance(boundary, dict) else None
        chains = self._data.get("chains", [])
        label = f"{self.name!r}, " if self.name else ""
        return f"Scene({label}boundary={kind!r}, chains={len(chains) if isinstance(chains, list) else '?'})"

    def __reduce__(self) -> tuple[Any, ...]:
        # Pickle the given values, so unpickling validates once more.
        return (Scene, (self._given,))


def builtin_scenes() -> dict[str, str]:
    """Built-in scenes: name -> TOML text."""
    return dict(_core.builtin_scenes())


def builtin_descriptions() -> dict[str, str]:
    """Built-in scenes: name -> what the scene is, in one line (the first
    line of its TOML text, a comment)."""
    out = {}
    for name, text in builtin_scenes().items():
        first = text.split("\n", 1)[0].strip()
        out[name] = first.lstrip("#").strip() if first.startswith("#") else ""
    return out


def as_scene(scene: SceneLike) -> Scene:
    """A Scene from a Scene, a dict, or a path to a ``.toml``/``.json`` file."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, Mapping):
        return Scene(scene)
    if isinstance(scene, (str, os.PathLike)):
        path = Path(scene)
        if path.suffix.lower() == ".json":
            return Scene.from_json(path)
        return Scene.from_toml(path)
    raise TypeError(f"expected a Scene, a dict or a path, not {type(scene).__name__}")
