"""Smoke tests of the benchmark scripts on tiny sizes: each runs for real and prints figures.

Figures are checked for consistency (counts add up, percentiles ordered, ticks = duration x
rate), never against machine-dependent values.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench import (  # noqa: E402
    bus_latency,
    fmu_cost,
    offline_breakdown,
    offline_process,
    peers,
    platform_latency,
    realtime_quality,
    report,
    soak,
    wakeup_cost,
)
from bench.common import ProcSampler, hist_log_us, machine_info  # noqa: E402

pytestmark = pytest.mark.realtime
RESULTS: dict = {}


def ordered(stats: dict) -> bool:
    return stats["p50"] <= stats["p99"] <= stats["p999"] <= stats["max"]


def test_sustainable_rate_is_the_highest_rate_within_the_floor_rule():
    def run(rate, overruns, floor, failsafe=0, ecu_entries=0, status="completed"):
        return {"rate_hz": rate, "cpu_hog": False, "status": status,
                "overruns_per_10k": overruns, "floor": {"overruns_per_10k": floor},
                "failsafe_ticks": failsafe, "ecu_failsafe_entries": ecu_entries}

    runs = [run(1000, 3.0, 2.0), run(2000, 4.0, 3.0), run(5000, 3.5, 2.0),
            run(10000, 0.5, 0.0, status="aborted")]
    assert realtime_quality.sustainable_rate(runs) == 2000  # 5 kHz: 1.5 above its floor
    runs[1]["ecu_failsafe_entries"] = 1  # the ECU went to failsafe once: not sustainable
    assert realtime_quality.sustainable_rate(runs) == 1000
    runs[0]["failsafe_ticks"] = 2
    assert realtime_quality.sustainable_rate(runs) is None
    assert realtime_quality.sustainable_rate(runs, hog=True) is None
    # each strategy has its own sustainable rate; a run without the key is a queueing one
    runs.append({**run(5000, 2.0, 2.0), "overrun_strategy": "skip"})
    assert realtime_quality.sustainable_rate(runs, strategy="skip") == 5000
    assert realtime_quality.sustainable_rate(runs) is None
    # degraded by its overruns alone (hil-run's own limit) on a machine whose floor is higher:
    # the floor judges it; degraded by anything else (or not known), it fails
    noisy = {**run(1000, 186.0, 529.0, status="degraded"), "overrun_strategy": "skip",
             "degraded_besides_overruns": []}
    assert realtime_quality.sustainable_rate([noisy], strategy="skip") == 1000
    for besides in (["3 failsafe ticks"], None):
        noisy["degraded_besides_overruns"] = besides
        assert realtime_quality.sustainable_rate([noisy], strategy="skip") is None


def test_log_histogram_keeps_every_value():
    h = hist_log_us([0, 500, 5_000, 10**12], bins=10)  # ns: below, inside, above the range
    assert sum(h["counts"]) == 4 and len(h["edges_us"]) == 11
    assert h["counts"][0] == 1 and h["counts"][-1] == 1


def test_proc_sampler_sees_this_process_cpu_and_memory():
    import os

    s = ProcSampler(os.getpid())
    s.sample()
    sum(i * i for i in range(300_000))
    s.sample()
    track = s.tracks[os.getpid()]
    assert track.role == "bench" and track.rss[-1] > 1_000_000
    assert track.cpu[-1] >= track.cpu[0]


def test_realtime_quality_one_short_run(tmp_path, capsys):
    out = tmp_path / "rt.json"
    assert realtime_quality.main(["--rates", "1000", "--duration", "0.3", "--hog", "off",
                                  "--overrun-strategies", "queue,skip",
                                  "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    run, skipping = res["runs"]
    assert (run["overrun_strategy"], skipping["overrun_strategy"]) == ("queue", "skip")
    assert skipping["skipped_instants"] == skipping["overruns"] and skipping["ticks"] == 300
    assert set(res["sustainable_rate_hz_by_strategy"]) == {"queue", "skip"}
    assert run["status"] in ("completed", "degraded") and run["ticks"] == 300  # a shared machine
    assert ordered(run["lateness_us"]) and 0 <= run["overruns"] <= run["ticks"]
    assert run["floor"]["ticks"] == 300 and run["failsafe_ticks"] >= 0  # measured, not absent
    assert run["cmd_age_us"]["p50"] <= run["cmd_age_us"]["p99"]
    assert sum(run["lateness_hist"]["counts"]) == run["ticks"]
    # the steal of the bench's CPU in the run and in its floor windows, printed beside them
    steal = (run["platform_s"]["bench"]["steal"], run["floor"]["steal_s"])
    assert min(steal) >= 0.0
    printed = capsys.readouterr().out
    assert f"steal run/floor {steal[0]:g} / {steal[1]:g} s" in printed
    assert res["goal_1k"]["steal_run_floor"] == f"{steal[0]:g} / {steal[1]:g}"
    assert "sustainable rate" in printed
    RESULTS["realtime_quality"] = res


def test_realtime_quality_with_own_cpu_hog(tmp_path):
    r = realtime_quality.measure_run(1000, 0.3, True, tmp_path / "hog")
    assert r["status"] in ("completed", "degraded")  # degraded: the hog competes for the CPU
    assert r["ticks"] == 300 and r["hog_mode"] == "own"


@pytest.mark.slow
def test_peers_tiny(tmp_path):
    res = peers.measure(1000.0, 0.3, 0.5, tmp_path, repeats=1, say=print)
    plain = res["realtime"]["fmpy loop, plain"]
    assert plain["ticks"] == 300 and ordered(plain["lateness_us"])
    assert res["offline"]["fmpy.simulate_fmu (open loop)"]["rows"] == 501
    assert res["offline"]["hil-run --offline (closed loop)"]["steps_per_s"] > 0
    cosim = res["realtime"]["libcosim real-time"]
    if "skipped" in cosim:
        assert "libcosim" in cosim["skipped"]
    else:
        assert cosim["ticks"] == 300 and cosim["lateness_us"]["p50"] >= 0
    ratio = res["ratios"]["ours / fmpy.simulate_fmu (open loop)"]
    assert res["goal_offline_met"] == (ratio >= 1)
    RESULTS["peers"] = res


def test_bus_round_trip_udp():
    res = bus_latency.measure_udp(count=40, period_s=0.002)
    assert res["answered"] + res["lost"] == 40 and res["answered"] >= 30
    assert 0 < res["rtt_us"]["min"] <= res["rtt_us"]["p50"] <= res["rtt_us"]["max"]
    RESULTS["bus_latency"] = {"udp_multicast": res}


def test_wakeup_cost_times_each_receiver_and_gives_the_process_back():
    cpus, policy = os.sched_getaffinity(0), os.sched_getscheduler(0)
    res = wakeup_cost.measure(frames=200, gap_us=200.0)
    assert os.sched_getaffinity(0) == cpus and os.sched_getscheduler(0) == policy
    for how in wakeup_cost.RECEIVERS:
        q = res[how]
        assert 0 < q["p50"] <= q["p90"] <= q["p99"]
    RESULTS["wakeup_cost"] = res


@pytest.mark.slow
def test_soak_tiny():
    res = soak.measure(duration=2.0, settle_s=0.5)
    assert res["status"] in ("completed", "degraded") and res["realtime"]["ticks"] == 2000
    assert res["frames"]["Sensors"]["sent"] >= 2000
    assert set(res["memory"]) == {"bench", "ecu"}
    RESULTS["soak"] = res


def test_fmu_cost_tiny():
    res = fmu_cost.measure(steps=500, fmpy_steps=200)
    assert set(res["modes"]) == {"passive", "ideal", "mr"}
    assert all(m["c_cpu_us"] > 0 and m["fmpy_us"] > 0 for m in res["modes"].values())
    RESULTS["fmu_cost"] = res


def test_offline_breakdown_parts_are_cheaper_than_the_whole_tick():
    res = offline_breakdown.measure(steps=300)
    whole = res["PlantLoop.tick with the in-process ECU (hil-run --offline --offline-loop python)"]
    assert 0 < res["ECU core step (estimation + mixed + inverse MR)"] < whole
    assert 0 < res["hil FmuPlant write/do_step/read, FMU logging off"] < whole
    assert 0 < res["ECU core step compiled (ecu.compiled, one ctypes call a step)"] < whole
    assert 0 < res["the same ticks compiled (hil-run --offline)"] < whole
    RESULTS["offline_breakdown"] = res


def test_offline_process_times_both_whole_processes(capsys):
    assert offline_process.main(["--duration", "0.2", "--repeats", "2"]) == 0
    assert "ratio simulate_fmu wall / ours" in capsys.readouterr().out
    res = offline_process.measure(duration=0.2, repeats=1, say=print)
    ours = res["hil-run --offline (closed loop, whole process)"]
    theirs = res["fmpy.simulate_fmu (open loop, whole process)"]
    assert res["steps"] == 200 and ours["all_wall_s"] == [ours["wall_s"]]
    assert ours["steps_per_s"] == pytest.approx(200 / ours["wall_s"], rel=1e-3)
    ratio = res["ratio simulate_fmu wall / ours"]
    assert ratio == pytest.approx(theirs["wall_s"] / ours["wall_s"], abs=1e-3)
    assert res["goal_met"] == (ours["wall_s"] <= theirs["wall_s"])
    RESULTS["offline_process"] = res


def test_platform_latency_bare_loop():
    res = platform_latency.measure(rate=1000.0, duration=0.3)
    if "skipped" in res:
        pytest.skip(res["skipped"])
    assert res["ticks"] == 300 and ordered(res["lateness_us"])
    assert res["lateness_us"]["p50"] >= 0 and 0 <= res["overruns"] <= 300


def test_report_renders_what_the_runs_measured(tmp_path):
    if "realtime_quality" not in RESULTS:
        pytest.skip("needs the real-time smoke run")
    res = dict(RESULTS, machine=machine_info(), mode="smoke")
    text = report.render(res, tmp_path)
    assert "## Real-time quality" in text and "## Machine" in text
    assert "steal on the bench CPU, run / floor [s]" in text
    assert "; steal on the bench CPU, run / floor: " in text  # beside the 1 kHz goal
    assert (tmp_path / "bench_lateness.png").stat().st_size > 1000
    if "peers" in res:
        assert (tmp_path / "bench_throughput.png").exists()
    if "wakeup_cost" in res:
        assert "### What a frame costs its sender" in text


@pytest.mark.slow
@pytest.mark.guest
@pytest.mark.timeout(1800)  # may build the guest's image first, then boots it (300 s to run)
def test_bus_round_trip_in_guest():
    res = bus_latency.measure_guest(count=10, period_s=0.02, timeout_s=300)
    if "skipped" in res:
        pytest.skip(res["skipped"])
    assert res["emulated"] and res["answered"] + res["lost"] == 10
