"""Smoke test of ``bench/sweep_throughput.py`` on a tiny sweep: it runs for real and its
figures are consistent (counts add up, ratios are of the figures beside them); no timing is
asserted."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench import sweep_throughput  # noqa: E402

pytestmark = pytest.mark.slow


def test_the_sweep_benchmark_measures_one_and_two_workers_on_the_same_sweep():
    res = sweep_throughput.measure(seeds=1, duration=0.1, big=None, say=lambda _: None,
                                   ceiling=False, default_roads=False)
    n = len(sweep_throughput.CONTROLLERS) * len(sweep_throughput.ROADS)
    assert res["runs"] == res["serial"]["runs"] == n
    for key in ("workers_1", "workers_2"):
        w = res[key]
        assert (w["runs"], w["failed"]) == (n, 0)
        assert w["runs_per_s"] == pytest.approx(n / w["wall_s"], rel=0.01)
        assert w["in_task_ms_per_run"] >= 0 and w["worker_idle_ms_per_run"] >= 0
    assert res["speedup_2_vs_1"] == pytest.approx(
        res["workers_2"]["runs_per_s"] / res["workers_1"]["runs_per_s"], abs=0.01)
    reuse = res["plant_reuse_ms_per_run"]
    assert reuse["saved_percent"] == pytest.approx(
        100 * (1 - reuse["reused"] / reuse["opened per run"]), abs=0.1)
    assert "1 worker(s):" in sweep_throughput.report(res)
