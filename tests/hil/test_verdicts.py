"""Every way a run can end has one verdict, in summary.json and as the exit code, and the
folder keeps what was recorded up to the end (hil/record/verdict.py). Real runs through
``python -m hil.cli``: the embedded FMU, a PythonFMU third-party car, the ECU process over
UDP multicast."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

import hil.run as hil_run
from hil.cli import main as hil_main
from hil.record.channels import load_channels
from hil.record.verdict import degradation_reasons, lost_command_frames

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402
from test_third_party import MAPPING as TP_MAPPING  # noqa: E402

QUICK = ["--quiet", "--no-plots", "--compare", "none"]


def hil(args, timeout=180):
    return subprocess.run([sys.executable, "-m", "hil.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))


def summary(folder):
    return json.loads((Path(folder) / "summary.json").read_text())


def rows(folder):
    """The recorded rows of a run folder (one per tick, the channels as columns)."""
    return np.column_stack(list(load_channels(Path(folder)).values()))


def one_line_error(res, *words):
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2, res.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("hil-run: error:"), res.stderr[-2000:]
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def tp(tmp_path_factory):
    d = tmp_path_factory.mktemp("tp")
    mapping = d / "map.toml"
    mapping.write_text(TP_MAPPING)
    return builders.build_pythonfmu("ThirdPartyCar.py", d), mapping


@pytest.mark.realtime
def test_a_clean_run_is_completed_with_exit_0(tmp_path):
    out = tmp_path / "ok"
    # 200 Hz and a 200 ms watchdog: slack enough that a shared machine keeps real time
    res = hil(["--road", "bump", "--duration", "1", "--rate", "200", "--watchdog-ms", "200",
               *QUICK, "--out", out])
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    s = summary(out)
    assert s["status"] == "completed" and s["verdict"] == {"status": "completed"}
    assert "run completed" in res.stdout
    assert s["metrics_span"]["partial"] is False and s["ticks_recorded"] == 200
    assert rows(out).shape[0] == 200
    assert len(list(can.LogReader(out / "candump.log"))) == s["can"]["trace_frames"]
    assert isinstance(s["config"]["faults"]["faults"], dict)  # JSON, not a Python repr


@pytest.mark.realtime
def test_an_ecu_on_its_own_faster_clock_is_a_clean_run(tmp_path):
    # the ECU computes every 2.5 ms on the newest sample, the bench steps every 5 ms: two
    # answers to most Sensors frames, from the standstill on; both are genuine
    out = tmp_path / "own"
    # (200 ticks: one pause of this shared VM of 20 ms is 4 overruns, 200 per 10,000, over
    # the limit; overruns are not what this test is about, every other reason is)
    res = hil(["--road", "bump", "--duration", "1", "--rate", "200", "--watchdog-ms", "200",
               "--ecu-period-ms", "2.5", "--accept-degraded", *QUICK, "--out", out])
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    reasons = summary(out)["verdict"].get("reasons", [])
    assert all(" overruns in " in r for r in reasons), reasons
    can_summary = summary(out)["can"]
    refused = can_summary["rejected"]["by_message"]
    # a late answer only after a VM pause: the bench caught up more than 8 ticks back to back
    # while this ECU, on its own clock, answered older frames (failed CI once so, 2026-12-15)
    if summary(out)["realtime"]["overruns"] > 0:
        refused = {m: {k: n for k, n in kinds.items() if k != "late_answer"}
                   for m, kinds in refused.items()}
        refused = {m: kinds for m, kinds in refused.items() if kinds}
    assert refused == {}
    assert can_summary["answers_repeated"] > 200  # of 200 ticks and 200 standstill frames
    assert can_summary["failsafe_ticks"] == 0


@pytest.mark.realtime
def test_overruns_beyond_the_limit_make_a_degraded_run(tmp_path):
    # 20 kHz: a tick that waits for the ECU's answer over the bus cannot keep 50 us
    args = ["--road", "bump", "--duration", "0.05", "--rate", "20000", "--force-bus-load",
            *QUICK]
    res = hil([*args, "--out", tmp_path / "d"])
    assert res.returncode == 3, res.stdout[-2000:] + res.stderr[-2000:]
    s = summary(tmp_path / "d")
    assert s["status"] == "degraded" and s["realtime"]["overruns_per_10k"] > 100
    assert any("overruns" in r for r in s["verdict"]["reasons"])
    assert "run degraded" in res.stdout
    accepted = hil([*args, "--accept-degraded", "--out", tmp_path / "a"])
    assert accepted.returncode == 0, accepted.stderr[-2000:]
    assert summary(tmp_path / "a")["status"] == "degraded"


@pytest.mark.parametrize("mode, words", [(2, "Discard"), (1, "became nan")])
def test_a_plant_that_ends_the_run_stops_it_with_reason_and_time(tmp_path, tp, mode, words):
    fmu, mapping = tp
    out = tmp_path / "stop"
    res = hil(["--fmu", fmu, "--map", mapping, "--damper", "passive", "--controller", "passive",
               "--offline", "--road", "bump", "--duration", "1", "--set", f"FailMode={mode}",
               "--set", "FailAt=0.5", "--quiet", "--no-plots", "--out", out])
    assert res.returncode == 4, res.stderr[-2000:]
    s = summary(out)
    v = s["verdict"]
    assert s["status"] == "stopped" and v["stopped_by"] == "plant" and words in v["reasons"][0]
    assert v["at_s"] == pytest.approx(0.499, abs=0.002)
    assert s["metrics_span"] == {"from_s": pytest.approx(0.001), "to_s": pytest.approx(0.499),
                                 "planned_s": 1.0, "partial": True}
    assert "partial" in res.stdout and "run stopped" in res.stdout
    assert rows(out).shape[0] == s["ticks_recorded"] == 499
    assert s["baseline"]["verdict"]["status"] == "stopped"  # the passive baseline fails too
    assert s["baseline"]["change_percent"]["body_acc_rms"] == 0.0  # passive against passive


@pytest.mark.realtime
def test_a_plant_that_goes_nan_in_real_time_stops_with_the_trace_complete(tmp_path, tp):
    fmu, mapping = tp
    out = tmp_path / "rt"
    res = hil(["--fmu", fmu, "--map", mapping, "--damper", "passive", "--controller", "passive",
               "--road", "bump", "--duration", "1", "--rate", "200", "--set", "FailMode=1",
               "--set", "FailAt=0.5", *QUICK, "--out", out])
    assert res.returncode == 4, res.stderr[-2000:]
    s = summary(out)
    assert s["status"] == "stopped" and "became nan" in s["stop_reason"]
    assert s["verdict"]["at_s"] == pytest.approx(0.5, abs=0.01)
    assert rows(out).shape[0] == s["realtime"]["ticks"]  # the failing tick counts in neither
    assert len(list(can.LogReader(out / "candump.log"))) == s["can"]["trace_frames"] > 100


def test_a_plant_whose_binary_crashes_at_exit_keeps_the_runs_exit_status(tmp_path):
    """The plant's library aborts in its destructor when the process exits (PythonFMU does
    so now and then, CI saw exit -6 after complete runs twice): the run's exit status is still
    its verdict, and the folder is complete."""
    fmu = builders.build_crashing_at_exit(tmp_path / "fmu")
    out = tmp_path / "run"
    res = hil(["--fmu", fmu, "--offline", "--damper", "passive", "--controller", "passive",
               "--road", "bump", "--duration", "0.3", *QUICK, "--out", out])
    assert res.returncode == 0, (res.returncode, res.stderr[-2000:])
    s = summary(out)
    assert s["status"] == "completed" and rows(out).shape[0] == s["ticks_recorded"] == 300


def test_a_profiled_run_still_ends_the_ordinary_way(tmp_path):
    """``hil-run`` ends with ``os._exit`` (above), but not under a profiler: cProfile
    writes its statistics at exit."""
    stats = tmp_path / "run.prof"
    res = subprocess.run(
        [sys.executable, "-m", "cProfile", "-o", str(stats), "-m", "hil.cli", "--offline",
         "--road", "bump", "--duration", "0.2", *QUICK, "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=180, cwd=REPO,
        env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert res.returncode == 0, res.stderr[-2000:]
    assert stats.stat().st_size > 0


@pytest.mark.realtime
@pytest.mark.slow
def test_a_frozen_bench_names_its_own_silence_beside_the_ecus_failsafe_entry(tmp_path):
    """The bench process is stopped for 40 ms mid-run (SIGSTOP/SIGCONT): the ECU had no
    Sensors frame for longer than its 20 ms watchdog and entered failsafe, not held up
    itself; the bench's summary has the silence, between ticks (it was stopped asleep) or in
    one, and the run's output says both."""
    out = tmp_path / "frozen"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "--road", "bump", "--duration", "3", "--no-plots",
         "--compare", "none", "--standstill", "0", "--accept-degraded", "--out", str(out)],
        cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:  # the last line of the real-time set-up: the ticks follow
            if "garbage collector frozen" in line:
                break
        time.sleep(1.5)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(0.040)
        proc.send_signal(signal.SIGCONT)
        rest, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err[-2000:]
    s = summary(out)
    silences = s["realtime"]["silences"]
    assert silences["count"] >= 1 and silences["longest_ms"] >= 35.0, silences
    worst = max(silences["listed"], key=lambda g: g["ms"])
    assert worst["in_tick_ms"] + worst["between_ticks_ms"] == pytest.approx(worst["ms"],
                                                                            abs=0.01)
    assert worst["ran_ms"] < 0.5 * worst["ms"]  # stopped: the loop thread did not run
    assert s["ecu"]["failsafe_entries"] >= 1 and s["ecu"]["failsafe_exits"] >= 1
    line = next(x for x in rest.splitlines() if x.startswith("ECU failsafe entries:"))
    assert f"{silences['count']} time(s)" in line and f"{worst['ms']:g} ms" in line
    assert "held from outside" in line and f"ran {worst['ran_ms']:g} ms" in line


@pytest.mark.parametrize("args, words", [
    (["--set", "mu=abc"], ["mu=abc", "give a number"]),
    (["--set", "nosuch=1"], ["no variable 'nosuch'"]),
    (["--damper", "mrr"], ["--damper", "invalid choice"]),
    (["--speed", "abc"], ["--speed", "invalid float"]),
    (["--interface", "socketcan"], ["SocketCAN"]),
    (["--ecu-receive-spin-us", "-1"], ["--ecu-receive-spin-us", ">= 0"]),
])
def test_a_bad_option_fails_in_the_check_phase_before_any_folder(tmp_path, args, words):
    out = tmp_path / "never"
    res = hil(["--road", "bump", "--duration", "0.2", *args, *QUICK, "--out", out])
    one_line_error(res, *words)
    assert not out.exists()


def hil_with_obstacle(args, obstacle, monkeypatch, capsys):
    """``hil-run args`` in this process with ``obstacle(folder)`` run once the run folder is
    made (a run refuses a folder that is not empty, so the obstacle comes after that check);
    its exit code and stderr as a finished process's."""
    made = hil_run.prepare_folder

    def prepare_then_obstruct(*a, **kw):
        folder = made(*a, **kw)
        obstacle(folder)
        return folder

    monkeypatch.setattr(hil_run, "prepare_folder", prepare_then_obstruct)
    code = hil_main([str(a) for a in args])
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, captured.out, captured.err)


def test_a_failure_in_the_baseline_is_written_with_its_phase(tmp_path, monkeypatch, capsys):
    out = tmp_path / "base"
    res = hil_with_obstacle(
        ["--road", "bump", "--duration", "0.2", "--offline", "--quiet", "--no-plots", "--out",
         out], lambda f: (f / "baseline").write_text("a file where the baseline's folder goes"),
        monkeypatch, capsys)
    one_line_error(res, "baseline")
    s = summary(out)
    assert s["status"] == "failed" and s["verdict"]["phase"] == "baseline"


def test_an_ecu_that_does_not_come_up_fails_the_start_up(tmp_path):
    out = tmp_path / "ecu"
    res = hil(["--road", "bump", "--duration", "0.5", "--ecu-start-timeout", "0.001",
               "--quiet", "--no-plots", "--out", out])
    one_line_error(res, "did not come up")
    s = summary(out)
    assert s["status"] == "failed" and s["verdict"]["phase"] == "start-up"
    assert rows(out / "baseline").shape[0] == 500  # the baseline before it is complete


def test_an_error_during_the_run_is_written_with_its_phase(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    res = hil_with_obstacle(  # the channel file cannot be opened
        ["--road", "bump", "--duration", "0.2", "--offline", "--compare", "none", "--quiet",
         "--no-plots", "--out", out], lambda f: (f / "channels.f64").mkdir(), monkeypatch,
        capsys)
    one_line_error(res, "channels.f64")
    s = summary(out)
    assert s["status"] == "failed" and s["verdict"]["phase"] == "run"


def test_an_error_in_the_write_up_keeps_the_metrics(tmp_path, monkeypatch, capsys):
    out = tmp_path / "plots"
    res = hil_with_obstacle(  # the figure cannot be written
        ["--road", "bump", "--duration", "0.5", "--offline", "--compare", "none", "--quiet",
         "--out", out], lambda f: (f / "time_histories.png").mkdir(), monkeypatch, capsys)
    one_line_error(res, "time_histories.png")
    s = summary(out)
    assert s["status"] == "failed" and s["verdict"]["phase"] == "write-up"
    assert s["metrics"]["body_acc_rms"] > 0 and rows(out).shape[0] == 500


def test_a_run_stopped_at_its_first_tick_still_gets_a_verdict(tmp_path, tp):
    fmu, mapping = tp
    out = tmp_path / "zero"
    res = hil(["--fmu", fmu, "--map", mapping, "--damper", "passive", "--controller", "passive",
               "--offline", "--road", "bump", "--duration", "0.5", "--set", "FailMode=2",
               "--set", "FailAt=0", *QUICK, "--out", out])
    assert res.returncode == 4, res.stderr[-2000:]
    s = summary(out)
    assert s["status"] == "stopped" and s["ticks_recorded"] == 0 and s["metrics"] == {}
    assert s["metrics_span"]["partial"] is True


def test_command_frames_the_bench_read_and_refused_are_named_beside_the_gap():
    """A refused command leaves a gap in the E2E sequence like a lost one, and is named. An
    answer refused as late stays in the sequence (tests/hil/test_links.py): counted and
    named with a gap, alone it degrades nothing."""
    can = {"e2e": {"CurrentCommand": {"lost_frames": 1, "wrong_crc": 0, "repeated": 0}},
           "rejected": {"by_message": {"CurrentCommand": {"late_answer": 3, "implausible": 1}}}}
    assert degradation_reasons({"can": can}, 100) == [
        "command frames lost frames 1 (read and refused: implausible 1, late answer 3)"]
    assert lost_command_frames(can) == 1  # what the paper experiment takes for cross-talk
    can["e2e"]["CurrentCommand"]["lost_frames"] = 0
    can["rejected"]["by_message"]["CurrentCommand"] = {"late_answer": 4}
    assert degradation_reasons({"can": can}, 100) == [] and lost_command_frames(can) == 0
    can["e2e"]["CurrentCommand"]["lost_frames"] = 4
    can["rejected"] = {"by_message": {}}
    assert degradation_reasons({"can": can}, 100) == ["command frames lost frames 4"]
    can["e2e"]["CurrentCommand"]["lost_frames"] = 0
    assert degradation_reasons({"can": can}, 100) == []


def test_failsafe_ticks_name_an_ecu_that_was_held_up():
    """The ECU counts its hold-ups (sensor frames read too late to answer) and the failsafe
    entries they caused (tests/ecu/test_node.py); the bench's verdict names them beside its
    failsafe ticks, and only then."""
    s = {"can": {"failsafe_ticks": 14, "watchdog_trips": 1},
         "ecu": {"failsafe_entries": 1, "failsafe_entries_held_up": 1, "held_up_max_ms": 33.97}}
    assert degradation_reasons(s, 100) == [
        "14 failsafe ticks", "1 watchdog trips",
        "the ECU was held up 1 time(s) (a sensor frame waited up to 34.0 ms in its socket): "
        "its platform, not the bench or the bus"]
    s["ecu"]["failsafe_entries_held_up"] = 0
    assert degradation_reasons(s, 100) == ["14 failsafe ticks", "1 watchdog trips"]
    # the ECU read its late frames before its watchdog decided: no entry, one hold-up
    s["ecu"] = {"failsafe_entries": 0, "held_up": 2, "held_up_max_ms": 41.0}
    assert degradation_reasons(s, 100)[2] == (
        "the ECU was held up 2 time(s) (a sensor frame waited up to 41.0 ms in its socket): "
        "its platform, not the bench or the bus")
    # its process not run 30 ms (a pause of its CPU), which its watchdog did not count
    s["ecu"] = {"failsafe_entries": 0, "not_run": {"count": 1, "total_ms": 30.2,
                                                   "max_ms": 30.2}}
    assert degradation_reasons(s, 100)[2] == (
        "the ECU's process was not run 1 time(s), up to 30.2 ms (its CPU paused; its watchdog "
        "does not count those spans)")
    s["can"] = {}  # no failsafe on the bench's side: nothing degraded, nothing to explain
    assert degradation_reasons(s, 100) == []


@pytest.mark.parametrize("loop", ["auto", "python"])
def test_an_offline_run_whose_frames_saturate_is_degraded_with_the_counts(tmp_path, loop):
    """Offline, every frame goes through the DBC's scaling as on the bus: a value beyond a
    signal's range is saturated there, and the run says so, counted, as a real-time run
    does (a 0.8 m bump at 30 m/s: the deflection leaves the frame's +-0.328 m)."""
    out = tmp_path / loop
    res = hil(["--offline", "--road", "bump", "--height", "0.8", "--speed", "30",
               "--duration", "2", "--offline-loop", loop, *QUICK, "--out", out])
    assert res.returncode == 3, res.stderr[-2000:]
    s = summary(out)
    defl = load_channels(out)["susp_defl"]
    assert s["can"]["saturated"]["Sensors.susp_defl"] == int(np.sum(np.abs(defl) > 0.32767))
    assert s["status"] == "degraded"
    assert any("Sensors.susp_defl" in r for r in s["verdict"]["reasons"])
    # the deflection is beyond what the ECU accepts too: it refuses those frames, and the
    # compiled ticks hand over to the Python ones there
    assert s["offline"]["loop"].startswith("python (from tick " if loop == "auto"
                                           else "python (asked for)")
    assert any("outside the range the ECU accepts (" in r and "susp_defl beyond +-0.25 m in "
               in r for r in s["verdict"]["reasons"])
    assert ("Python ticks (from tick " if loop == "auto" else "Python ticks (asked for)"
            ) in res.stdout
