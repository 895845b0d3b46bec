"""granrs: strongly nonlinear waves in granular chains striking flexible
boundaries. A Rust core (``granrs._core``) with this thin Python layer.

>>> import granrs
>>> res = granrs.simulate(granrs.Scene.reference())
>>> res.summary["transmitted_fraction"]
>>> res.write("out/run")
>>> granrs.load("out/run").energy
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from . import accuracy, chains, folder, metrics, spectra
from ._core import RunError, SceneError
from .folder import ResultFolder
from .result import Result, granrs_version
from .scene import Scene, builtin_scenes
from .solve import simulate
from .sweep import SweepResult, sweep
from .sweep.layout import SWEEP_FILE


def load(directory: str | os.PathLike[str]) -> Any:
    """Read a result folder back: a :class:`Result` for a run (``granrs
    run``, :meth:`Result.write`, a sweep point), a
    :class:`granrs.sweep.SweepResult` for a sweep folder."""
    root = Path(directory)
    if (root / SWEEP_FILE).is_file():
        return SweepResult.read(root)
    return Result.read(root)


__version__: str = granrs_version()

__all__ = [
    "Scene",
    "Result",
    "ResultFolder",
    "load",
    "simulate",
    "sweep",
    "SceneError",
    "RunError",
    "builtin_scenes",
    "accuracy",
    "chains",
    "folder",
    "metrics",
    "spectra",
    "__version__",
]
