"""ISO 2631-1 comfort metrics against the standard's own table and signals of known value.

Source of the weighting factors: ISO 2631-1:1997, Table 3 "Principal frequency weightings in
one-third octaves", column W_k (factor x 1000) at the nominal band frequencies 0.1 to 80 Hz
(bands -10 to 19). The values were read from two public transcriptions of the table that
agree digit for digit. The table is computed at the nominal frequencies (0.16 Hz, not
10^-0.8 = 0.158 Hz), so the test evaluates there too.

Tolerances: the table gives three significant figures, so the analogue weighting must match
it to 0.5 %; the digital filter at the bench's sampling rates to 2 % (0.17 dB), a good deal
tighter than the one-decibel scale an instrument's weighting is held to.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import spectrogram

from hil.config import RunConfig
from hil.record.comfort import ComfortError, comfort_metrics, wk_response, wk_weight
from hil.record.metrics import METRIC_KEYS, summarize
from hil.record.spectra import (
    MIN_SEGMENTS,
    band_rms,
    run_spectra,
    suspension_bands,
    welch_psd,
    welch_segments,
)
from hil.run import execute

NOMINAL_HZ = [0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0,
              2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0,
              63.0, 80.0]
WK_X1000 = [31.2, 48.6, 79.0, 121, 182, 263, 352, 418, 459, 477, 482, 484, 494, 531, 631, 804,
            967, 1039, 1054, 1036, 988, 902, 768, 636, 513, 405, 314, 246, 186, 132]
TABLE = dict(zip(NOMINAL_HZ, np.array(WK_X1000) / 1000.0, strict=True))


def test_analogue_wk_matches_iso_2631_table_3():
    f = np.array(NOMINAL_HZ)
    ratio = wk_weight(f) / np.array(list(TABLE.values()))
    detail = dict(zip(NOMINAL_HZ, np.round(ratio, 4), strict=True))
    assert np.max(np.abs(ratio - 1.0)) < 0.005, detail


@pytest.mark.parametrize("fs", [500.0, 1000.0, 2000.0, 10000.0])
def test_digital_wk_matches_the_table_up_to_fs_over_12_5(fs):
    f = np.array([x for x in NOMINAL_HZ if x <= fs / 12.5])
    ratio = wk_response(f, fs) / np.array([TABLE[x] for x in f])
    assert np.max(np.abs(ratio - 1.0)) < 0.02, dict(zip(f, np.round(ratio, 4), strict=True))


@pytest.mark.parametrize("freq", [0.5, 4.0, 6.3, 16.0])
def test_sine_of_known_weighted_rms_vdv_crest_and_mtvv(freq):
    """A sine faded in over 10 s (so that the filter does not ring at the switch-on): its
    weighted amplitude is W_k(f) times its amplitude, whatever the fade."""
    fs, amp, dur, fade = 1000.0, 1.3, 120.0, 10.0
    t = np.arange(int(dur * fs)) / fs
    env = np.where(t < fade, 0.5 * (1 - np.cos(np.pi * t / fade)), 1.0)
    m = comfort_metrics(amp * env * np.sin(2 * np.pi * freq * t), fs)
    b = TABLE[freq] * amp  # weighted amplitude
    assert m["body_acc_wk_rms"] == pytest.approx(b * math.sqrt(np.mean(env**2) / 2), rel=0.01)
    # VDV of a sine of amplitude B e(t): (B^4 * 3/8 * integral e^4 dt)^(1/4)
    vdv = b * (3 / 8 * np.sum(env**4) / fs) ** 0.25
    assert m["body_acc_vdv"] == pytest.approx(vdv, rel=0.01)
    # MTVV: the largest 1 s running mean of B^2 sin^2(w t) is B^2 (1/2 + |sin w| / (2 w))
    w = 2 * np.pi * freq * 1.0
    mtvv = b * math.sqrt(0.5 + abs(math.sin(w)) / (2 * w))
    assert m["body_acc_mtvv"] == pytest.approx(mtvv, rel=0.005)
    crest = math.sqrt(2) / math.sqrt(np.mean(env**2))
    assert m["body_acc_crest"] == pytest.approx(crest, rel=0.01)


def test_two_tones_add_in_power():
    fs = 1000.0
    t = np.arange(int(100 * fs)) / fs
    acc = 0.8 * np.sin(2 * np.pi * 1.0 * t) + 0.5 * np.sin(2 * np.pi * 10.0 * t + 1.0)
    expect = math.sqrt((TABLE[1.0] * 0.8) ** 2 / 2 + (TABLE[10.0] * 0.5) ** 2 / 2)
    assert comfort_metrics(acc, fs)["body_acc_wk_rms"] == pytest.approx(expect, rel=0.01)


def test_a_shock_has_a_high_crest_factor_and_mtvv_above_rms():
    fs = 1000.0
    acc = np.zeros(int(30 * fs))
    acc[10000:10100] = 20.0 * np.sin(np.linspace(0, np.pi, 100))  # a 0.1 s half sine at 10 s
    m = comfort_metrics(acc, fs)
    assert m["body_acc_crest"] > 9  # ISO 2631-1 6.2.1: the basic method is not enough
    assert m["body_acc_mtvv"] > 1.5 * m["body_acc_wk_rms"]


def test_summarize_gives_the_comfort_keys():
    fs = 1000.0
    t = np.arange(1, 20001) / fs
    ch = {"t": t, "body_acc": np.sin(2 * np.pi * 4.0 * t), "tire_load": 0 * t,
          "susp_defl": 0 * t}
    s = summarize(ch)
    assert set(s) == set(METRIC_KEYS)
    assert s["body_acc_wk_rms"] == pytest.approx(TABLE[4.0] / math.sqrt(2), rel=0.02)
    assert s["body_acc_wk_rms"] < s["body_acc_rms"]


def test_welch_psd_band_rms_of_a_sine_and_the_quarter_car_bands():
    fs = 1000.0
    t = np.arange(int(60 * fs)) / fs
    f, p = welch_psd(2.0 * np.sin(2 * np.pi * 1.2 * t), fs)
    assert band_rms(f, p, 0.8, 1.7) == pytest.approx(2.0 / math.sqrt(2), rel=0.02)
    bands = suspension_bands({"ms": 317.5, "mu": 45.4, "ks": 20000.0, "ku": 192000.0})
    # undamped natural frequencies of the paper's quarter car: 1.20 Hz and 10.9 Hz
    assert bands["body"]["f_hz"] == pytest.approx(1.202, abs=0.002)
    assert bands["wheel_hop"]["f_hz"] == pytest.approx(10.88, abs=0.01)
    assert bands["body"]["from_hz"] * 2 == pytest.approx(bands["body"]["to_hz"], rel=1e-3)
    with pytest.raises(ComfortError):
        band_rms(f, p, 100.0, 100.01)


def test_psd_integrates_to_the_variance():
    rng = np.random.default_rng(3)
    fs = 1000.0
    t = np.arange(1, 60001) / fs
    x = rng.normal(0.0, 0.7, t.size)
    spectra = run_spectra({"t": t, "body_acc": x, "tire_load": 100 * x, "susp_defl": x / 50})
    df = spectra["f"][1] - spectra["f"][0]
    assert np.sum(spectra["body_acc"]) * df == pytest.approx(np.var(x), rel=0.02)
    assert np.sum(spectra["tire_load"]) * df == pytest.approx(1e4 * np.var(x), rel=0.02)


def test_random_road_run_reports_band_rms_and_writes_psd_csv(tmp_path):
    out = tmp_path / "c"
    s = execute(RunConfig(road="iso8608", offline=True, duration=20.0, out=out, plots=False,
                          quiet=True), say=lambda _: None)
    psd = s["psd"]
    assert psd["bands"]["body"]["from_hz"] < 1.2 < psd["bands"]["body"]["to_hz"]
    body = psd["band_rms"]["body_acc"]["body"]
    assert body["run"] > 0 and body["passive_damper"] > 0
    assert body["change_percent"] == pytest.approx(100 * (body["run"] / body["passive_damper"]
                                                          - 1))
    table = np.loadtxt(out / "psd.csv", delimiter=",", skiprows=1)
    header = (out / "psd.csv").read_text().splitlines()[0]
    assert header.startswith("f [Hz],body_acc PSD") and "passive damper tire_load PSD" in header
    assert table.shape[1] == 7 and table[-1, 0] <= 100.0
    # the body band's RMS is the PSD of the table integrated over the band
    f, p = table[:, 0], table[:, 1]
    b = psd["bands"]["body"]
    assert band_rms(f, p, b["from_hz"], b["to_hz"]) == pytest.approx(body["run"], rel=1e-3)
    # and no more than the whole signal's RMS
    assert body["run"] < s["metrics"]["body_acc_rms"]


@pytest.mark.parametrize("seconds", [0.5, 8.0, 10.0, 36.0, 60.0, 61.3])
def test_welch_segments_are_those_scipy_cuts(seconds):
    """The count the summary reports is the number of segments scipy's own segmentation
    (a spectrogram with the same segment and overlap) cuts from the record."""
    fs = 1000.0
    x = np.random.default_rng(3).normal(size=int(seconds * fs))
    n, count = welch_segments(x.size, fs)
    assert count == spectrogram(x, fs=fs, nperseg=n, noverlap=n // 2)[1].size


@pytest.mark.parametrize("duration, segments", [(10.0, 1), (36.0, 8), (60.0, 14)])
def test_a_random_road_psd_says_how_many_segments_and_warns_when_few(tmp_path, duration,
                                                                      segments):
    s = execute(RunConfig(road="iso8608", offline=True, duration=duration, compare=None,
                          out=tmp_path / "r", plots=False, quiet=True), say=lambda _: None)
    psd = s["psd"]
    assert psd["segments"] == segments and psd["segment_s"] == 8.0
    assert f"{segments} averaged" in psd["method"]
    if segments < MIN_SEGMENTS:
        assert psd["warning"].startswith(f"the PSD averages {segments} Welch segment(s)")
        assert "about 100 %" in psd["warning"] and "need 36 s" in psd["warning"]
        assert psd["warning"] in s["warnings"]
    else:
        assert "warning" not in psd and psd.get("warning") not in s.get("warnings", [])
