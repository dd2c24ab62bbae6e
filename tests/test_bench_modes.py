"""``vcl bench --soak`` and ``--abuse`` in a tiny configuration, through the real command.

Smoke tests: each mode starts its real server, runs two or three sessions for a few seconds
and must print every figure the user guide names. How fast the server is, is not tested here
(a shared machine would make that a coin toss); ``vcl bench`` itself is where speed is measured.
"""

from __future__ import annotations

import json

import pytest

from vcl.bench import ABUSES
from vcl.cli import main

pytestmark = pytest.mark.slow


def test_soak_reports_memory_and_frame_figures(capsys):
    assert main(["bench", "--quick", "--json", "--soak", "--soak-sessions", "2",
                 "--soak-minutes", "0.05"]) == 0
    soak = json.loads(capsys.readouterr().out)["soak"]
    assert soak["sessions"] == 2 and soak["seconds"] >= 2.5
    assert 0 < soak["rss_start"] <= soak["rss_peak"] and soak["rss_end"] <= soak["rss_peak"]
    # Two DC motors (8 columns) record 100 rows a second each: the history only grows.
    assert 0 < soak["history_start"] < soak["history_end"]
    assert soak["history_end"] % (8 * 8) == 0
    assert soak["excess_bytes"] == (soak["rss_end"] - soak["rss_start"]
                                    - soak["history_end"] + soak["history_start"])
    assert soak["growth_percent"] == pytest.approx(100 * soak["excess_bytes"]
                                                   / soak["rss_start"])
    assert soak["frames"] > 0 and soak["errors"] == 0
    assert 0 < soak["gap_p99_ms"] <= soak["gap_max_ms"]
    assert soak["p10"] > 0 and len(soak["samples"]) >= 3
    assert soak["gaps_over_250ms"] >= len(soak["stalls"]) and soak["client_lag_max_ms"] >= 0
    assert len(soak["load_before"]) == 3 and isinstance(soak["ok"], bool)


def test_abuse_reports_each_scenario_against_the_quiet_one(capsys):
    assert main(["bench", "--quick", "--json", "--abuse", "--abuse-victims", "2",
                 "--abuse-seconds", "1.5", "--churn-connections", "20"]) == 0
    abuse = json.loads(capsys.readouterr().out)["abuse"]
    assert abuse["victims"] == 2
    scenarios = abuse["scenarios"]
    assert list(scenarios) == ["quiet", *ABUSES]
    for name, s in scenarios.items():
        assert s["window"] >= 1.0, name
        assert s["p10"] > 0 and 0 < s["gap_p99_ms"] <= s["gap_max_ms"], name
        assert 0 < s["rss_before"] <= s["rss_peak"] and s["rss_after"] > 0, name
        assert s["gaps_over_250ms"] >= len(s["stalls"]), name
        assert "error" not in s["abuser"], (name, s["abuser"])
    assert scenarios["flood"]["abuser"]["answers"] > 0
    assert scenarios["slow_reader"]["abuser"]["requests"] > 0
    churn = scenarios["churn"]["abuser"]
    assert churn["welcome"] + churn["refused"] + churn["failed"] == 20
    assert churn["newcomer_admitted_after_s"] is not None
    assert len(scenarios["fast"]["abuser"]["rates"]) == 6


def test_abuse_runs_only_the_scenarios_asked_for(capsys):
    assert main(["bench", "--quick", "--json", "--abuse", "--abuse-victims", "2",
                 "--abuse-seconds", "1", "--abuse-scenarios", "fast"]) == 0
    assert list(json.loads(capsys.readouterr().out)["abuse"]["scenarios"]) == ["quiet", "fast"]
    assert main(["bench", "--abuse", "--abuse-scenarios", "flood,nope"]) == 2
    assert "nope" in capsys.readouterr().err


def test_bench_refuses_a_soak_of_no_sessions(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--soak", "--soak-sessions", "0"])
    assert "--soak-sessions" in capsys.readouterr().err


def test_engine_mode_compares_the_buffer_with_dm_on_the_same_numbers(capsys):
    """`vcl bench --engine`: the buffered call and the DM call of a period's function give the
    same numbers to the last bit (the figure docs/architecture.md quotes would be void
    otherwise), and a mapped call over the sessions answers for each of them."""
    from vcl.bench_engine import engine_bench

    f = engine_bench(repeats=1, calls=5, sessions=4)
    assert f.identical and f.mapped_identical and f.steps == 50 and f.sessions == 4
    assert min(f.period_us, f.buffer_us, f.dm_us, f.per_session_us, f.mapped_us) > 0
    assert 0 < f.casadi_share < 1
    assert main(["bench", "--engine", "--quick", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["engine"]["identical"] is True and out["machine"]["cpus"]
