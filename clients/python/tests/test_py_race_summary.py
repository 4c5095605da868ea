"""uavsim.plot.race_summary: interceptions against arrivals along a training log, checked on
logs whose answers follow from how they are built (no server needed)."""

import math

from uavsim import plot


def _log(*runs):
    """Rows with the given outcomes: runs of (outcome, count)."""
    return [{"outcome": o} for o, k in runs for _ in range(k)]


def test_a_log_where_the_evader_overtakes():
    # 300 interceptions, then 200 arrivals. Windows of 200 start every 10 episodes; the one
    # starting at lo holds max(0, lo - 100) arrivals, which outnumber the interceptions
    # first at lo = 210, so the evader is ahead from episode 410.
    r = plot.race_summary(_log(("intercepted", 300), ("reached", 200)))
    assert r["episodes"] == 500
    assert r["first_1000"] == (60.0, 40.0)
    assert r["all"] == (60.0, 40.0)
    assert r["last"] == (0.0, 100.0)
    assert r["peak_intercepted"] == (100.0, 200)
    assert r["evader_ahead_from"] == 410


def test_a_log_the_interceptor_holds():
    # 100 time-outs (neither side), then blocks of three interceptions and one arrival: every
    # window of 200 holds at least three interceptions per arrival.
    rows = _log(("timeout", 100)) + _log(("intercepted", 3), ("reached", 1)) * 100
    r = plot.race_summary(rows)
    assert r["episodes"] == 500
    assert r["first_1000"] == (60.0, 20.0)
    assert r["all"] == (60.0, 20.0)
    assert r["last"] == (75.0, 25.0)
    # The first window without time-outs, [100, 300), is the first at 75 %.
    assert r["peak_intercepted"] == (75.0, 300)
    assert r["evader_ahead_from"] is None


def test_a_log_shorter_than_the_window():
    r = plot.race_summary(_log(("reached", 3), ("intercepted", 1)), window=200)
    assert r["episodes"] == 4
    assert r["last"] == (25.0, 75.0)
    assert r["peak_intercepted"] == (25.0, 4)
    assert r["evader_ahead_from"] == 4
    empty = plot.race_summary([])
    assert math.isnan(empty["all"][0]) and math.isnan(empty["peak_intercepted"][0])
