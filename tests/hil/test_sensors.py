"""Each sensor effect alone has its signature, measured from the Sensors frames: the front
end's readings encoded into real frames by the codec, decoded with their E2E check, and
analysed (noise PSD level, bias as a mean offset, the -3 dB point, the converter's step,
the range, the jitter's error, a dropout)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from can_protocol import E2EStatus, FrameCodec
from hil.errors import ConfigError
from hil.sensors import PRESETS, ChannelSpec, Dropout, SensorFrontEnd, SensorModel
from hil.sensors import sensor_model as load_model

H = 1e-3
SIGNALS = ("body_acc", "wheel_acc", "susp_defl")


def through_frames(model: SensorModel, true: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The values of every signal as decoded from the Sensors frames the bench would send."""
    tx, rx = FrameCodec(), FrameCodec()
    fe = SensorFrontEnd(model, H)
    n = len(true["body_acc"])
    out = {k: np.empty(n) for k in SIGNALS}
    for i in range(n):
        measured = fe.measure({k: float(true[k][i]) for k in SIGNALS}, (i + 1) * H)
        msg = tx.encode("Sensors", measured, strict=False)
        dec = rx.decode(msg, now=(i + 1) * H)
        assert dec.status is E2EStatus.OK
        for k in SIGNALS:
            out[k][i] = dec.values[k]
    return out


def zeros(n: int) -> dict[str, np.ndarray]:
    return {k: np.zeros(n) for k in SIGNALS}


def one(signal_name: str, **effect: object) -> SensorModel:
    return SensorModel("test", {signal_name: ChannelSpec(**effect)}, seed=5)


def test_noise_psd_level_is_the_density_squared():
    rho = 150e-6 * 9.80665  # typical body accelerometer [m/s2/sqrt(Hz)]
    x = through_frames(one("body_acc", noise_density=rho), zeros(60_000))["body_acc"]
    f, pxx = signal.welch(x, fs=1 / H, nperseg=2048)
    band = (f > 5) & (f < 400)
    assert np.mean(pxx[band]) == pytest.approx(rho**2, rel=0.08)
    assert np.mean(x) == pytest.approx(0.0, abs=3 * rho / math.sqrt(2 * H) / math.sqrt(60_000))


def test_noise_through_the_anti_alias_filter_falls_above_its_bandwidth():
    rho, bw = 1e-2, 100.0
    x = through_frames(one("wheel_acc", noise_density=rho, bandwidth_hz=bw),
                       zeros(60_000))["wheel_acc"]
    f, pxx = signal.welch(x, fs=1 / H, nperseg=2048)
    assert np.mean(pxx[(f > 5) & (f < 30)]) == pytest.approx(rho**2, rel=0.1)
    at_bw = np.mean(pxx[(f > 0.9 * bw) & (f < 1.1 * bw)])
    assert at_bw == pytest.approx(0.5 * rho**2, rel=0.2)  # -3 dB in power
    assert np.mean(pxx[(f > 350) & (f < 450)]) < 0.05 * rho**2


def test_bias_is_a_mean_offset_and_drift_a_slope():
    b, r = 0.196, 0.01
    x = through_frames(one("wheel_acc", bias=b), zeros(2000))["wheel_acc"]
    assert np.mean(x) == pytest.approx(b, abs=0.01)  # one DBC step of wheel_acc is 0.02
    y = through_frames(one("body_acc", bias=b, bias_drift=r), zeros(10_000))["body_acc"]
    t = (np.arange(10_000) + 1) * H
    slope, offset = np.polyfit(t, y, 1)
    assert slope == pytest.approx(r, rel=0.01)
    assert offset == pytest.approx(b, abs=0.002)


def test_bias_walk_grows_as_the_square_root_of_time():
    q = 0.01  # m/s2/sqrt(s)
    runs = np.array([through_frames(SensorModel("w", {"body_acc": ChannelSpec(bias_walk=q)},
                                                seed=s), zeros(4000))["body_acc"]
                     for s in range(40)])
    spread = np.std(runs[:, -1])
    assert spread == pytest.approx(q * math.sqrt(4.0), rel=0.3)


def gain_at(model: SensorModel, name: str, f: float, amp: float) -> float:
    n = int(round(max(20.0 / f, 0.5) / H))
    t = (np.arange(n) + 1) * H
    true = zeros(n)
    true[name] = amp * np.sin(2 * math.pi * f * t)
    y = through_frames(model, true)[name]
    keep = slice(n // 4, None)  # the filter settled
    ref = np.exp(-2j * math.pi * f * t[keep])
    return abs(np.sum(y[keep] * ref)) / abs(np.sum(true[name][keep] * ref))


def test_bandwidth_is_the_minus_3_db_point():
    bw = 145.0  # the worst preset's anti-alias filter
    model = one("body_acc", bandwidth_hz=bw)
    freqs = np.array([20.0, 60.0, 100.0, 130.0, 145.0, 160.0, 200.0])
    gains = np.array([gain_at(model, "body_acc", f, 5.0) for f in freqs])
    assert gains[0] == pytest.approx(1.0, abs=0.01)
    f3 = float(np.interp(1 / math.sqrt(2), gains[::-1], freqs[::-1]))
    assert f3 == pytest.approx(bw, rel=0.02)


def test_quantization_step_of_the_converter():
    lsb = 0.2 / 4096  # deflection sensor: 12 bits over +-0.1 m
    n = 3000
    true = zeros(n)
    true["susp_defl"] = np.linspace(-0.02, 0.02, n)
    y = through_frames(one("susp_defl", resolution=lsb), true)["susp_defl"]
    steps = np.diff(np.unique(np.round(y, 9)))
    assert np.median(steps) == pytest.approx(lsb, abs=1.01e-5)  # the DBC's step is 1e-5 m
    assert np.max(np.abs(y - true["susp_defl"])) <= 0.5 * lsb + 1e-5


def test_range_saturates_and_is_counted():
    model = one("body_acc", range=2 * 9.80665)
    fe = SensorFrontEnd(model, H)
    readings = [fe.measure({"body_acc": a, "wheel_acc": 0.0, "susp_defl": 0.0}, 0.0)["body_acc"]
                for a in (5.0, 30.0, -40.0)]
    assert readings == [5.0, 2 * 9.80665, -2 * 9.80665]
    assert fe.saturated() == {"body_acc": 2}


def test_jitter_error_is_slope_times_the_time_error():
    f, amp, sj = 10.0, 5.0, 50e-6
    n = 20_000
    t = (np.arange(n) + 1) * H
    true = zeros(n)
    true["body_acc"] = amp * np.sin(2 * math.pi * f * t)
    y = through_frames(one("body_acc", jitter_s=sj), true)["body_acc"]
    err = y - true["body_acc"]
    expected = amp * 2 * math.pi * f * sj / math.sqrt(2)
    dbc_step = 0.002  # the frame's own rounding adds step^2 / 12
    assert np.std(err) == pytest.approx(math.hypot(expected, dbc_step / math.sqrt(12)),
                                        rel=0.05)


@pytest.mark.parametrize("mode", ["stuck", "zero"])
def test_dropout_holds_or_zeroes_the_reading(mode):
    n = 1000
    t = (np.arange(n) + 1) * H
    true = zeros(n)
    true["wheel_acc"] = 10.0 * np.sin(2 * math.pi * 3.0 * t)
    model = one("wheel_acc", dropout=Dropout(at_s=0.3, for_s=0.2, mode=mode))
    y = through_frames(model, true)["wheel_acc"]
    out = (t >= 0.3) & (t < 0.5)
    expected = 0.0 if mode == "zero" else y[np.argmax(out) - 1]
    assert np.all(y[out] == expected)
    assert np.allclose(y[~out], true["wheel_acc"][~out], atol=0.011)


def test_presets_and_files(tmp_path):
    assert PRESETS["perfect"].perfect
    for name in ("typical", "worst"):
        PRESETS[name].check(1000.0)
        assert set(PRESETS[name].channels) == set(SIGNALS)
    f = tmp_path / "mine.toml"
    f.write_text('base = "typical"\nseed = 3\n[body_acc]\nbias = 0.5\n'
                 '[wheel_acc]\ndropout = { at_s = 1.0, mode = "zero" }\n')
    m = load_model(str(f))
    assert m.seed == 3 and m.channels["body_acc"].bias == 0.5
    assert m.channels["body_acc"].noise_density == PRESETS["typical"].channels[
        "body_acc"].noise_density
    assert m.channels["wheel_acc"].dropout == Dropout(1.0, None, "zero")


@pytest.mark.parametrize("text, fragment", [
    ('[body_acc]\nnoise = 1.0\n', "unknown key"),
    ('[body_acc]\nbias = "high"\n', "is not a number or a number with a unit"),
    ('base = "best"\n', "unknown base"),
    ('[pitch]\nbias = 1.0\n', "unknown entry"),
    ('[body_acc\n', "is not TOML"),
])
def test_bad_files_give_one_line(tmp_path, text, fragment):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=fragment):
        load_model(str(f))


def test_bad_values_and_names():
    with pytest.raises(ConfigError, match="bandwidth_hz"):
        one("body_acc", bandwidth_hz=600.0).check(1000.0)
    with pytest.raises(ConfigError, match="unknown --sensor-model"):
        load_model("excellent")
    with pytest.raises(ConfigError, match="dropout"):
        one("body_acc", dropout=Dropout(1.0, mode="melted")).check(1000.0)
