"""The Python progress bars (granrs.progress): in place on a terminal, a
line per tenth of the work elsewhere; the in-memory runs of the core report
(done, total) to them and draw nothing themselves."""

from __future__ import annotations

import _thread
import io
import json
import signal
import threading
import time
from typing import Any

import pytest

import granrs
import granrs.solve
from granrs import _core
from granrs.progress import RunProgress, SweepProgress, clock
from scenes import chain_scene


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_run_bar_waits_then_redraws_in_place_on_a_terminal() -> None:
    out = Terminal()
    bar = RunProgress(True, out, delay=0.0)
    assert bar.due()
    for fraction in (0.25, 0.5):
        bar.update(fraction)
    bar.close()
    text = out.getvalue()
    assert text.startswith("\r[#######.......................]  25.0%") and text.endswith(" \n")
    assert text.count("\r") == 2 and "ETA" in text
    later = RunProgress(True, Terminal(), delay=3600.0)
    assert not later.due()
    later.update(0.5)
    later.close()
    assert later.line.stream.getvalue() == ""


def test_a_run_bar_prints_a_line_per_tenth_elsewhere() -> None:
    out = io.StringIO()
    bar = RunProgress(True, out, delay=0.0)
    for fraction in (0.01, 0.02, 0.15, 0.19, 0.5):
        bar.update(fraction)
    bar.close()
    lines = out.getvalue().splitlines()
    assert [line.split("]")[1].split("%")[0].strip() for line in lines] == ["1.0", "15.0", "50.0"]
    assert "\r" not in out.getvalue()


def test_a_disabled_bar_writes_nothing() -> None:
    out = Terminal()
    bar = SweepProgress(False, 3, 0, stream=out)
    bar.draw(force=True)
    bar.update()
    bar.close()
    assert out.getvalue() == "" and not RunProgress(False, out, delay=0.0).due()


def test_a_sweep_bar_counts_points() -> None:
    out = io.StringIO()
    bar = SweepProgress(True, 4, 1, 1, stream=out)
    bar.draw(force=True)
    bar.update()
    bar.update(failed=True)
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("granrs sweep [") and "2/4 points (1 done before, 1 failed)" in lines[0]
    assert "ETA --:--" in lines[0] and "4/4 points" in lines[-1] and "ETA 00:00" in lines[-1]
    assert clock(3725) == "1:02:05" and clock(float("nan")) == "--:--"


def test_report_is_done_of_total() -> None:
    out = io.StringIO()
    bar = RunProgress(True, out, delay=0.0)
    bar.report(500_000, 1_000_000)
    points = RunProgress(True, out, delay=0.0, unit="points")
    points.report(2, 4)
    points.report(4, 4)
    first, second, third = out.getvalue().splitlines()
    assert first.startswith("[###############...............]  50.0%  ") and "ETA" in first
    assert second.startswith("[###############...............] 2/4 points  ")
    assert third.startswith("[##############################] 4/4 points  ")
    assert not RunProgress(False).enabled and RunProgress(True, out).enabled


def long_scene(t_end: float, every: int = 1000) -> str:
    """A scene run in memory for about ``t_end / 1e5`` seconds."""
    scene = chain_scene(every=every)
    scene["t_end"] = t_end
    return json.dumps(scene)


def test_an_in_memory_run_reports_to_its_callable_and_draws_nothing(capfd: pytest.CaptureFixture[str]) -> None:
    calls: list[tuple[int, int]] = []
    tables, _ = _core.simulate(long_scene(3e4), lambda done, total: calls.append((done, total)))
    assert "energy" in tables
    # every 50 ms from the thread that waits, the parts per million done
    assert calls and {total for _, total in calls} == {1_000_000}
    done = [d for d, _ in calls]
    assert done == sorted(done) and 0 <= done[0] and done[-1] <= 1_000_000
    many: list[tuple[int, int]] = []
    outcomes = _core.simulate_many([long_scene(1.5e4)] * 3, lambda done, total: many.append((done, total)))
    assert len(outcomes) == 3 and all(isinstance(o, tuple) for o in outcomes)
    assert many and {total for _, total in many} == {3} and all(0 <= d <= 3 for d, _ in many)
    # neither the core nor the process's stderr got a bar
    assert capfd.readouterr().err == ""


def test_granrs_simulate_draws_its_bar_through_progress_py(monkeypatch: pytest.MonkeyPatch) -> None:
    out = Terminal()
    bars: list[RunProgress] = []

    def bar(enabled: bool, stream: Any = None, delay: float = 2.0) -> RunProgress:
        bars.append(RunProgress(enabled, out, delay=0.0))
        return bars[-1]

    monkeypatch.setattr(granrs.solve, "RunProgress", bar)
    granrs.simulate(json.loads(long_scene(3e4)), progress=True)
    text = out.getvalue()
    assert len(bars) == 1 and text.startswith("\r[") and text.endswith(" \n")
    assert "%" in text and "s elapsed, ETA" in text
    quiet = Terminal()
    bars.clear()
    monkeypatch.setattr(granrs.solve, "RunProgress", lambda enabled: RunProgress(enabled, quiet, delay=0.0))
    granrs.simulate(json.loads(long_scene(3e4)), progress=False)
    assert quiet.getvalue() == ""


def test_a_progress_callable_that_raises_stops_the_run() -> None:
    def stop(done: int, total: int) -> None:
        raise ValueError("enough")

    start = time.monotonic()
    with pytest.raises(ValueError, match="enough"):
        _core.simulate(long_scene(1e8, 10**7), stop)  # a quarter of an hour
    with pytest.raises(ValueError, match="enough"):
        _core.simulate_many([long_scene(1e8, 10**7)], stop)
    assert time.monotonic() - start < 30.0
    with pytest.raises(TypeError, match="progress must be a callable"):
        _core.simulate(long_scene(30.0), True)  # type: ignore[arg-type]


@pytest.mark.parametrize("with_bar", [False, True])
def test_ctrl_c_stops_an_in_memory_run(with_bar: bool) -> None:
    calls: list[tuple[int, int]] = []
    returned = threading.Event()
    fired: list[float] = []

    def press_ctrl_c() -> None:
        # As SIGINT would. Python may spend one on a finaliser that runs
        # between the core's polls (it reports it as ignored), so keep
        # pressing, as a user would, until the call returns.
        while not returned.wait(0.3):
            fired.append(time.monotonic())
            _thread.interrupt_main()

    # about a minute of stepping: if every press were lost the test fails
    # instead of hanging the suite
    scene = long_scene(6e6, 10**6)
    raised: list[bool] = []

    def once(signum: int, frame: Any) -> None:
        # a press that lands after the call has returned must not stop pytest
        if not raised:
            raised.append(True)
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, once)
    presser = threading.Thread(target=press_ctrl_c, daemon=True)
    start = time.monotonic()
    presser.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            _core.simulate(scene, (lambda d, n: calls.append((d, n))) if with_bar else None)
    finally:
        returned.set()
        presser.join()
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - start < 30.0
    assert fired and fired[0] - start < 1.0
    assert bool(calls) == with_bar
