"""The Python progress bars (granrs.progress): in place on a terminal, a
line per tenth of the work elsewhere."""

from __future__ import annotations

import io

from granrs.progress import RunProgress, SweepProgress, clock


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
