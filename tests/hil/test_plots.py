"""The figures of a run: what they are zoomed on, which spans they shade, and that a bump
run, a random-road run and a fault run produce them at report size.

The figures themselves were looked at (docs/hil.md shows the ones of 2026-12-15); these
tests hold what can be held without eyes: the x-range, the spans, the files and sizes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from hil.config import RunConfig
from hil.record.channels import load_channels
from hil.record.plots import _figure_module
from hil.record.run_events import focus_window, headline, run_spans
from hil.record.timing_plot import plot_lateness, wake_lateness_us
from hil.run import execute

REPO = Path(__file__).resolve().parents[2]


def _bump_channels(fs=1000.0, dur=5.0):
    t = np.arange(1, int(dur * fs) + 1) / fs
    zr = np.where(t < 0.5, 0.05 * (1 - np.cos(2 * np.pi * t / 0.5)), 0.0)
    acc = np.where(t > 0.1, 5.0 * np.exp(-(t - 0.1) / 0.4) * np.sin(2 * np.pi * 1.2 * t), 0.0)
    return {"t": t, "zr": zr, "body_acc": acc, "tire_load": 300 * acc, "susp_defl": acc / 100,
            "failsafe": np.zeros(t.size)}


def test_a_bump_is_shown_from_the_road_to_the_settling():
    ch = _bump_channels()
    (lo, hi), what = focus_window(ch, [], random_road=False)
    # the decay e^(-t/0.4) falls below 5 % of its peak after 0.4 ln 20 = 1.2 s
    assert lo == pytest.approx(0.0, abs=0.01)
    assert 1.2 < hi < 1.2 + 0.1 + 0.3 + 0.05
    assert "settling" in what


def test_fault_spans_widen_the_window_and_are_found(tmp_path):
    ch = _bump_channels()
    ch["failsafe"][(ch["t"] > 2.02) & (ch["t"] <= 2.6)] = 1.0
    summary = {"faults": {"events": [{"t": 2.0, "fault": "ECU process killed"},
                                     {"t": 2.5, "fault": "ECU process restarted"}]}}
    spans = run_spans(ch, summary, tmp_path)
    kinds = {(s.kind, round(s.t0, 3), round(s.t1, 3)) for s in spans}
    assert kinds == {("ecu_down", 2.0, 2.5), ("failsafe", 2.02, 2.6)}
    (lo, hi), _ = focus_window(ch, spans, random_road=False)
    assert hi == pytest.approx(2.6 + 0.3)


def test_whole_run_when_the_event_fills_it():
    ch = _bump_channels(dur=1.5)
    assert focus_window(ch, [], random_road=False) is None


def test_headline_carries_the_change_against_passive():
    s = {"metrics": {"body_acc_rms": 1.25, "body_acc_wk_rms": 0.72, "sws_rms": 0.0151},
         "baseline": {"change_percent": {"body_acc_rms": -20.0, "sws_rms": -22.8}}}
    assert headline(s) == ["body acc. RMS 1.250 m/s² (-20.0 %)", "W_k 0.720 m/s²",
                           "working space RMS 15.1 mm (-22.8 %)"]


def _png_size(path):
    h, w = mpimg.imread(path).shape[:2]
    return w, h


def test_offline_bump_and_random_road_figures_at_report_size(tmp_path):
    execute(RunConfig(offline=True, out=tmp_path / "bump", quiet=True), say=lambda _: None)
    execute(RunConfig(offline=True, road="iso8608", duration=20.0, out=tmp_path / "c",
                      quiet=True), say=lambda _: None)
    for name in ("time_histories.png", "time_histories_full.png"):
        w, h = _png_size(tmp_path / "bump" / name)
        assert 700 <= w <= 900 and h <= 1000, (name, w, h)
    assert not (tmp_path / "bump" / "psd.png").exists()
    assert (tmp_path / "c" / "psd.png").exists()
    assert (tmp_path / "c" / "time_histories.png").exists()
    assert not (tmp_path / "c" / "time_histories_full.png").exists()


@pytest.mark.realtime
def test_fault_run_figures_shade_the_dead_ecu_and_the_failsafe(tmp_path):
    out = tmp_path / "kill"
    res = subprocess.run([sys.executable, "-m", "hil.cli", "--quiet", "--compare", "none",
                          "--kill-ecu-at", "2", "--restart-ecu-after", "1", "--out", str(out)],
                         capture_output=True, text=True, timeout=180, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert res.returncode in (0, 3), res.stderr[-2000:]  # 3: degraded, as a fault run is
    summary = json.loads((out / "summary.json").read_text())
    spans = run_spans(load_channels(out), summary, out)
    down = [s for s in spans if s.kind == "ecu_down"]
    assert len(down) == 1 and down[0].t0 == pytest.approx(2.0, abs=0.01)
    assert down[0].t1 == pytest.approx(3.0, abs=0.01)
    failsafe = [s for s in spans if s.kind == "failsafe"]
    assert failsafe and failsafe[0].t0 - down[0].t0 <= 0.020 + 0.002  # the watchdog
    assert (out / "time_histories.png").exists() and (out / "lateness.png").exists()


def test_lateness_plot_of_a_skipping_run_shows_its_dropped_instants(tmp_path):
    n = 1000
    late = np.full(n, 5_000, np.int64)  # 5 us
    dropped = np.zeros(n, np.int32)
    dropped[400] = 7  # a 7 ms stall at 1 kHz, skipped: tick 400 ran for the 8th instant
    np.savez(tmp_path / "timing.npz", lateness_ns=late, exec_ns=late, dropped_instants=dropped)
    wake = wake_lateness_us(np.load(tmp_path / "timing.npz"), 1000.0)
    assert wake[400] == pytest.approx(7005.0) and np.all(np.delete(wake, 400) == 5.0)
    # a file of a queueing run from before the field: its lateness as it is
    assert np.all(wake_lateness_us({"lateness_ns": late}, 1000.0) == 5.0)
    summary = {"realtime": {"rate_hz": 1000.0, "overruns": 7, "overruns_per_10k": 70.0,
                            "lateness_us": {"p99": 5.0, "max": 5.0}}}
    path = plot_lateness(_figure_module(), tmp_path, {"failsafe": np.zeros(n)}, summary)
    assert mpimg.imread(path).shape[0] > 300
