"""The compile notice: a line that counts the seconds while numba compiles, on a terminal."""

from __future__ import annotations

import io
import re
import time

from ftsmc_pin.progress import CompileTicker, Reporter


def test_the_ticker_counts_up_and_ends_with_the_time_it_took():
    """Enabled, the line is redrawn in place (carriage return) with a growing elapsed time,
    then ends with 'compiled in T s' and a newline; a second stop writes nothing more."""
    stream = io.StringIO()
    ticker = CompileTicker(stream, enabled=True).start()
    time.sleep(6 * CompileTicker.INTERVAL)
    ticker.stop()
    ticker.stop()
    text = stream.getvalue()
    counted = [float(x) for x in re.findall(r"compiling \.\.\. ([0-9.]+) s", text)]
    assert len(counted) >= 3 and counted == sorted(counted) and counted[-1] > counted[0]
    assert text.count("\r") == len(counted) + 1  # each redraw goes back to the line's start
    (done,) = re.findall(r"compiled in ([0-9.]+) s\x1b\[K\n$", text)
    assert float(done) >= counted[-1]


def test_a_disabled_ticker_writes_nothing():
    """Not a terminal (or --quiet): nothing, and no thread left running."""
    stream = io.StringIO()
    ticker = Reporter(stream=stream, enabled=False).compiling().start()
    time.sleep(2 * CompileTicker.INTERVAL)
    ticker.stop()
    assert stream.getvalue() == ""


def test_the_run_bar_stops_the_ticker_at_its_first_step():
    """The first progress call of a run (everything compiled by then) stops the ticker before
    the bar is drawn, so the two never share the line."""
    stream = io.StringIO()
    reporter = Reporter(stream=stream, enabled=True)
    ticker = reporter.compiling().start()
    bar = reporter.run_bar("ftsmc", before_first=ticker.stop)
    time.sleep(2 * CompileTicker.INTERVAL)
    bar(0, 10)
    bar(10, 10)
    text = stream.getvalue()
    assert text.index("compiled in") < text.index("ftsmc")
    assert text.count("compiled in") == 1
