"""The progress bars of granrs, on stderr - the only place that draws
them: a run (:class:`RunProgress`) and a sweep's points
(:class:`SweepProgress`).

Both draw one line through :class:`Line`: on a terminal it is redrawn in
place; otherwise a line is printed at every tenth of the work, so that
logs stay short. The Rust core draws nothing: a run streamed into a folder
is polled by :func:`granrs.solve.simulate_stream`, and a run kept in memory
(``granrs.simulate(scene)`` without ``out``; also ``_core.simulate_many``)
calls the ``progress(done, total)`` it is given - :meth:`RunProgress.report`
- every 50 ms from the thread that waits for it, while it checks for
Ctrl-C.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

__all__ = ["Line", "RunProgress", "SweepProgress", "clock", "default_progress"]


def default_progress() -> bool:
    """Show a progress bar only when someone is watching stderr."""
    stream = sys.stderr
    try:
        return stream is not None and stream.isatty()
    except (AttributeError, ValueError):
        return False


def clock(seconds: float) -> str:
    """``mm:ss`` or ``h:mm:ss``; ``--:--`` for an unknown time."""
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes:02d}:{secs:02d}"


class Line:
    """One progress line on ``stream`` (default stderr)."""

    def __init__(self, enabled: bool, stream: Any = None) -> None:
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False
        self._last_tenth = -1
        self._drawn = False

    def show(self, text: str, tenth: int, force: bool = False) -> None:
        """Draw ``text``, the state at ``tenth`` tenths of the work: in place
        on a terminal, else as a new line when ``tenth`` moved on (or
        ``force``)."""
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + text + " ")
            self._drawn = True
        else:
            if not force and tenth == self._last_tenth:
                return
            self._last_tenth = tenth
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line drawn in place."""
        if self.enabled and self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()


class RunProgress:
    """The bar of one run: the fraction of its time span done, the time
    elapsed and an ETA, shown once the run has taken ``delay`` seconds.

    With a ``unit`` (``"points"``), :meth:`report` shows ``done/total unit``
    in place of the percentage.
    """

    def __init__(self, enabled: bool, stream: Any = None, delay: float = 2.0, unit: str = "") -> None:
        self.line = Line(enabled, stream)
        self.delay = delay
        self.unit = unit
        self.start = time.perf_counter()

    @property
    def enabled(self) -> bool:
        return self.line.enabled

    def due(self) -> bool:
        """Whether the bar is shown now (enabled, and the run has taken
        longer than ``delay``)."""
        return self.line.enabled and time.perf_counter() - self.start > self.delay

    def update(self, fraction: float, count: str | None = None) -> None:
        """Draw the bar at ``fraction`` of the run done (when it is due);
        ``count`` replaces the percentage."""
        elapsed = time.perf_counter() - self.start
        if not self.line.enabled or elapsed <= self.delay:
            return
        eta = elapsed * (1 - fraction) / fraction if fraction > 0 else float("nan")
        filled = int(30 * fraction)
        if count is None:
            count = f"{100 * fraction:5.1f}%"
        text = f"[{'#' * filled}{'.' * (30 - filled)}] {count}  {elapsed:6.1f}s elapsed, ETA {eta:6.1f}s"
        self.line.show(text, int(10 * fraction))

    def report(self, done: int, total: int) -> None:
        """``done`` of ``total`` (parts of a run, or points) finished: the
        ``progress`` callable of ``_core.simulate`` and
        ``_core.simulate_many``."""
        fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        self.update(fraction, f"{done}/{total} {self.unit}" if self.unit else None)

    def close(self) -> None:
        self.line.close()


class SweepProgress:
    """The bar of a sweep: points done of all, with an ETA.

    The ETA is the mean wall time per point finished in this call (skipped
    points excluded) times the points still to run.
    """

    def __init__(self, enabled: bool, total: int, skipped: int, refused: int = 0, stream: Any = None) -> None:
        self.line = Line(enabled and total > 0, stream)
        self.total = total
        self.skipped = skipped
        self.refused = refused
        self.done = skipped + refused
        self.failed = refused
        #: points of the chunk running now finished so far (not yet in done)
        self.running = 0
        self.start = time.monotonic()

    @property
    def enabled(self) -> bool:
        return self.line.enabled

    def update(self, failed: bool = False) -> None:
        self.advance(1, int(failed))

    def advance(self, count: int, failed: int = 0) -> None:
        """``count`` more points finished, ``failed`` of them failed."""
        self.done += count
        self.failed += failed
        self.running = 0
        self.draw()

    def chunk(self, done: int, total: int = 0) -> None:
        """``done`` points of the running chunk finished: the core's
        ``progress(done, total)``."""
        self.running = done
        self.draw()

    def text(self) -> str:
        done = min(self.total, self.done + self.running)
        ran = done - self.skipped - self.refused
        todo = self.total - done
        elapsed = time.monotonic() - self.start
        eta = elapsed * todo / ran if ran > 0 else math.nan
        frac = done / self.total
        bar = "#" * int(round(30 * frac))
        extra = []
        if self.skipped:
            extra.append(f"{self.skipped} done before")
        if self.failed:
            extra.append(f"{self.failed} failed")
        note = f" ({', '.join(extra)})" if extra else ""
        return (
            f"granrs sweep [{bar:<30}] {done}/{self.total} points{note}  "
            f"elapsed {clock(elapsed)}  ETA {clock(eta if todo else 0.0)}"
        )

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        self.line.show(self.text(), (10 * min(self.total, self.done + self.running)) // self.total, force)

    def close(self) -> None:
        self.line.close()
