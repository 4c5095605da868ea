"""uavsim.plot.race_summary and training_row: interceptions against arrivals, and the training
table's row, of a log; checked on logs whose answers follow from how they are built (no server
needed)."""

import json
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


def _train_rows(outcomes):
    """Training-log rows as uavsim.train writes them: 4096 frames and 1.5 s per episode."""
    rows = []
    for i, o in enumerate(outcomes):
        rows.append(
            {
                "outcome": o,
                "frames": str(4096 * (i + 1)),
                "wall_time_s": str(1.5 * (i + 1)),
                "success": str(int(o == "reached")),
                "intercepted": str(int(o == "intercepted")),
                "crashed": str(int(o == "evader_out_of_bounds")),
            }
        )
    return rows


def test_training_table_row(tmp_path):
    """uavsim.plot.training_row (`--table`): the log's own figures, and the updates, wall time and
    stop reason of the run's summary.json, found by the log's name without its role."""
    # 2,000 arrivals, then 100 interceptions and 100 crashes: the last 200 hold no arrival.
    rows = _train_rows(["reached"] * 2000 + ["intercepted"] * 100 + ["evader_out_of_bounds"] * 100)
    t = plot.training_summary(rows)
    assert t["episodes"] == 2200 and t["frames"] == 2200 * 4096 and t["wall_min"] == 2200 * 1.5 / 60
    assert (t["success_last"], t["intercepted_last"], t["crashed_last"]) == (0.0, 0.5, 0.5)
    assert t["success_first"] == 1.0
    csv_path = str(tmp_path / "intercept-td3-single-evader-s2.csv")
    assert plot.training_row(csv_path, "evader", rows) == (
        "| intercept-td3-single-evader-s2 (evader) | 2200 | 9,011,200 | - | 55.0 | 0.000 | 1.000 | 0.500 | 0.500 | - |"
    )
    run = tmp_path / "runs" / "intercept-td3-single-s2"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(
        json.dumps(
            {
                "updates": {"evader": 12345, "interceptor": 1},
                "segment": 2,
                "wall_time_s": 3600.0,
                "stop_reason": "max_wall_minutes",
            }
        )
    )
    assert plot.training_row(csv_path, "evader", rows, tmp_path / "runs") == (
        "| intercept-td3-single-evader-s2 (evader) | 2200 | 9,011,200 | 12,345 | 60.0 | 0.000 | 1.000 | 0.500 | "
        "0.500 | max_wall_minutes (2 resumes) |"
    )


def test_summary_cli_after_an_episode(tmp_path, capsys):
    """`--summary --after-episode K` reads only the episodes after K and numbers them as the log does."""
    path = tmp_path / "log.csv"
    fields = ["episode", "scenario", "role", "algo", "seed", "outcome"]
    lines = [",".join(fields)]
    for i, o in enumerate(["intercepted"] * 300 + ["reached"] * 200):
        lines.append(f"{i + 1},intercept,evader,td3,2,{o}")
    path.write_text("\n".join(lines) + "\n")
    assert plot.main(["--summary", "--after-episode", "300", "--csv", str(path)]) == 0
    out = capsys.readouterr().out
    assert "200 episodes after episode 300;" in out
    assert "episodes 301-1300 0.0% vs 100.0%, all 0.0% vs 100.0%" in out
    assert "arrivals ahead from episode 500" in out
    assert plot.main(["--summary", "--csv", str(path)]) == 0
    out = capsys.readouterr().out
    assert "500 episodes;" in out and "all 60.0% vs 40.0%" in out and "arrivals ahead from episode 410" in out


def test_gzip_logs_read_as_plain_ones(tmp_path, capsys):
    """A ``.csv.gz`` log (as results/csv keeps them) gives the same rows, name, summary and
    table row as the same log uncompressed."""
    import gzip

    fields = [
        "episode",
        "scenario",
        "role",
        "algo",
        "seed",
        "outcome",
        "frames",
        "wall_time_s",
        "success",
        "intercepted",
        "crashed",
    ]
    lines = [",".join(fields)]
    for i, o in enumerate(["intercepted"] * 300 + ["reached"] * 200):
        lines.append(
            f"{i + 1},intercept,evader,td3,2,{o},{4096 * (i + 1)},{1.5 * (i + 1)},"
            f"{int(o == 'reached')},{int(o == 'intercepted')},0"
        )
    text = "\n".join(lines) + "\n"
    plain = tmp_path / "plain" / "intercept-td3-single-evader-s2.csv"
    packed = tmp_path / "packed" / "intercept-td3-single-evader-s2.csv.gz"
    plain.parent.mkdir()
    packed.parent.mkdir()
    plain.write_text(text)
    with gzip.open(packed, "wt", newline="") as fh:
        fh.write(text)
    assert plot.log_name(packed) == plot.log_name(plain) == "intercept-td3-single-evader-s2"
    ((kp, rp),) = plot.read_csvs([str(plain)]).items()
    ((kz, rz),) = plot.read_csvs([str(tmp_path / "packed" / "*.csv.gz")]).items()
    assert kp[:4] == kz[:4] == ("intercept", "evader", "td3", "2") and kz[4] == str(packed)
    assert rp == rz and len(rz) == 500
    assert plot.training_row(str(packed), "evader", rz) == plot.training_row(str(plain), "evader", rp)
    assert plot.training_row(str(packed), "evader", rz).startswith("| intercept-td3-single-evader-s2 (evader) | 500 |")
    run = tmp_path / "runs" / "intercept-td3-single-s2"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(
        json.dumps({"updates": {"evader": 777}, "wall_time_s": 60.0, "stop_reason": "max_episodes"})
    )
    assert "| 777 | 1.0 |" in plot.training_row(str(packed), "evader", rz, tmp_path / "runs")
    assert plot.main(["--summary", "--csv", str(packed)]) == 0
    out = capsys.readouterr().out
    assert "500 episodes;" in out and "all 60.0% vs 40.0%" in out and "arrivals ahead from episode 410" in out
