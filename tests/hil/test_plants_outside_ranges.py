"""A plant whose first samples lie outside the Sensors frame's range and the ECU's (a ball
bouncing from 1 m, as Reference-FMUs' BouncingBall, its height read as the deflection):
``check`` warns, an offline and a real-time run end the same way (saturated, counted,
refused by the ECU, the bench's failsafe, degraded), and the verdict names the signal and the
range the ECU accepts, never "no answer from the ECU"."""

import math
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from can_protocol import FrameCodec
from ecu.factory import build_core
from ecu.node import EcuNode, NodeConfig
from ecu.plausibility import SensorLimits
from hil.check import plant_checks
from hil.ecu_link.bus_link import BusLink
from hil.errors import EcuProcessError
from hil.record.channels import load_channels
from hil.record.verdict import ecu_refusal_reasons, without_out_of_range

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402
from test_verdicts import hil, summary  # noqa: E402

pytest.importorskip("pythonfmu")

MAPPING = '[outputs]\nbody_acc = "der_v"\nwheel_acc = "der_v"\nsusp_defl = "h"\n'
#: The Sensors frame's susp_defl: step [m] and raw range (can_protocol/suspension.dbc).
DEFL_STEP, DEFL_RAW = 1e-5, (-32768, 32767)
LIMIT = SensorLimits().susp_defl  # 0.25 m
WATCHDOG_S, H = 0.02, 1e-3
ARGS = ["--controller", "passive", "--damper", "passive", "--duration", "2", "--quiet",
        "--compare", "none",
        "--no-plots"]


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    d = tmp_path_factory.mktemp("ball")
    mapping = d / "ball.toml"
    mapping.write_text(MAPPING)
    return builders.build_pythonfmu("BouncingBall.py", d), mapping


def _warnings(fmu, mapping, **start):
    c = plant_checks(fmu, mapping, "passive", damper="passive", start_values=start or None)
    assert c.first_error() is None, c.problems
    return c.warnings


def test_check_warns_of_first_values_the_frame_saturates_or_the_ecu_refuses(ball, tmp_path):
    fmu, mapping = ball
    defl = [w for w in _warnings(fmu, mapping) if w.startswith("susp_defl")]
    assert len(defl) == 1 and "the first value 1 m" in defl[0]
    assert "[-0.32768, 0.32767] (saturated to it and counted)" in defl[0]
    assert "the range the ECU accepts, +-0.25 m" in defl[0] and "implausible" in defl[0]
    # inside the frame's range, outside the ECU's: only the ECU's part
    only_ecu = [w for w in _warnings(fmu, mapping, h0=0.3) if w.startswith("susp_defl")]
    assert len(only_ecu) == 1 and "saturated" not in only_ecu[0] and "+-0.25 m" in only_ecu[0]
    assert not [w for w in _warnings(fmu, mapping, h0=0.1) if w.startswith("susp_defl")]
    # an output 0 after initialisation and computed in the step: -g over one step, x100
    stepped = tmp_path / "stepped.toml"
    stepped.write_text(MAPPING.replace('wheel_acc = "der_v"',
                                       'wheel_acc = { name = "a_step", scale = 100.0 }'))
    wheel = [w for w in _warnings(fmu, stepped, h0=0.1) if w.startswith("wheel_acc")]
    assert len(wheel) == 1 and "the value after one step -981 m/s2" in wheel[0]
    assert "[-655.36, 655.34]" in wheel[0] and "+-500 m/s2" in wheel[0]


def _frame_defl(measured):
    """susp_defl as the Sensors frame carries it (rounded to its step, saturated)."""
    raw = np.clip(np.round(measured / DEFL_STEP), *DEFL_RAW)
    return raw * DEFL_STEP, raw != np.round(measured / DEFL_STEP)


def _expected_failsafe(t_next, refused, n_standstill):
    """The failsafe column from the accepted samples alone: tick k (t = k h) applies the
    failsafe when the newest accepted sample sent by then is older than the watchdog."""
    last, out = -math.inf if n_standstill else 0.0, []
    sent_at = np.concatenate([[0.0], t_next[:-1]])  # the sample tick k's command answers
    for k, t in enumerate(sent_at):
        if k > 0 and not refused[k - 1]:
            last = t
        out.append(t - last > WATCHDOG_S + 1e-12)
    return np.array(out)


def _offline(fmu, mapping, out, loop):
    res = hil(["--fmu", fmu, "--map", mapping, *ARGS, "--offline", "--offline-loop", loop,
               "--out", out])
    assert res.returncode == 3, res.stdout[-2000:] + res.stderr[-2000:]  # degraded
    return summary(out)


def test_offline_saturates_counts_refuses_and_holds_the_failsafe_as_the_ecu_would(ball,
                                                                                 tmp_path):
    fmu, mapping = ball
    s = _offline(fmu, mapping, tmp_path / "auto", "auto")
    py = _offline(fmu, mapping, tmp_path / "python", "python")
    a, b = load_channels(tmp_path / "auto"), load_channels(tmp_path / "python")
    assert all(np.array_equal(a[n], b[n], equal_nan=True) for n in a)  # C, then Python
    assert s["offline"]["loop"].startswith("python (from the standstill's sample")
    for key in ("ecu_refused", "can", "verdict"):
        assert s[key] == py[key]
    # the truth from the recording: the deflection each tick sent, as the frame carries it
    defl, saturated = _frame_defl(a["susp_defl_meas"])
    refused = np.abs(defl) > LIMIT
    standstill = 1001  # the start sample and 1 s of the ball held at 1 m, all refused
    assert 0 < refused.sum() < refused.size  # the ball comes below 0.25 m and is answered
    ref = s["ecu_refused"]
    assert ref["frames"] == {"Sensors": standstill + int(refused.sum())}
    assert ref["by_signal"] == {"susp_defl": standstill + int(refused.sum())}
    assert ref["accepted_range"] == {"susp_defl": "+-0.25 m"}
    assert s["can"]["saturated"] == {"Sensors.susp_defl": standstill + int(saturated.sum())}
    expected = _expected_failsafe(a["t"], refused, standstill)
    assert np.array_equal(a["failsafe"] == 1.0, expected)
    assert s["can"]["failsafe_ticks"] == int(expected.sum()) > 0
    assert np.all(a["current"][expected] == 1.0)  # the failsafe current, the run's default
    reasons = s["verdict"]["reasons"]
    assert any(r.startswith(f"{ref['frames']['Sensors']} Sensors frames outside the range the "
                            "ECU accepts (susp_defl beyond +-0.25 m in") for r in reasons)
    assert any("failsafe ticks" in r for r in reasons) and any("saturated" in r for r in reasons)


@pytest.mark.realtime
def test_real_time_ends_as_offline_does_and_says_why_the_ecu_refused(ball, tmp_path):
    fmu, mapping = ball
    off = _offline(fmu, mapping, tmp_path / "off", "auto")
    res = hil(["--fmu", fmu, "--map", mapping, *ARGS, "--out", tmp_path / "rt"], timeout=300)
    assert "no answer from the ECU" not in res.stdout + res.stderr
    assert res.returncode == 3, res.stdout[-2000:] + res.stderr[-2000:]  # degraded, as offline
    rt = summary(tmp_path / "rt")
    assert rt["status"] == off["status"] == "degraded"
    # the same samples refused: offline's, plus the start frame the bench repeats until the
    # ECU's status says it refuses it
    extra = rt["ecu_refused"]["by_signal"]["susp_defl"] - off["ecu_refused"]["by_signal"][
        "susp_defl"]
    assert 0 <= extra < 300
    # the ECU itself refused every one of those frames: as implausible, or first by its E2E
    # check (a refused frame leaves the counter sequence where it was)
    counted = rt["ecu_refused"]["ecu_counted"]["Sensors"]
    assert counted["implausible"] <= rt["ecu_refused"]["frames"]["Sensors"] <= sum(
        counted.values())
    assert rt["can"]["failsafe_ticks"] >= off["can"]["failsafe_ticks"]
    reasons = rt["verdict"]["reasons"]
    assert any("outside the range the ECU accepts (susp_defl beyond +-0.25 m" in r
               and "the ECU counted" in r for r in reasons), reasons
    # the ECU's refusals of those frames are not named again as frames the bus carried wrong
    assert not any("frames refused at the ECU" in r and "implausible" in r for r in reasons)
    # frames the ECU refused leave its counter where it was: that is no second sender
    assert not any("another sender" in r for r in reasons), reasons
    assert rt["can"]["saturated"]["Sensors.susp_defl"] >= off["can"]["saturated"][
        "Sensors.susp_defl"]


def test_the_ecus_refusals_the_bench_explains_are_not_named_again_as_the_buss():
    # 100 frames sent outside the range: the ECU refused 90 as implausible and 10 first by
    # its counter check; 3 more wrong-sequence frames and a CRC error are the bus's
    refused = {"frames": {"Sensors": 100}, "by_signal": {"susp_defl": 100},
               "accepted_range": {"susp_defl": "+-0.25 m"}, "first_at_s": -1.0,
               "last_at_s": 0.5, "ecu_counted": {"Sensors": {
                   "implausible": 90, "repeated": 4, "wrong_sequence": 9, "wrong_crc": 1}}}
    ecu = {"rejected": {"by_message": {"Sensors": refused["ecu_counted"]["Sensors"]},
                        "foreign_ids": {}, "undecodable": 0}}
    left = without_out_of_range([ecu], refused)[0]["rejected"]["by_message"]
    assert left == {"Sensors": {"wrong_sequence": 3, "wrong_crc": 1}}
    assert ecu["rejected"]["by_message"]["Sensors"]["implausible"] == 90  # not changed
    [reason] = ecu_refusal_reasons(refused)
    assert reason.startswith("100 Sensors frames outside the range the ECU accepts (susp_defl "
                             "beyond +-0.25 m in 100; ecu/plausibility.py)")
    assert "t = -1 .. 0.5 s" in reason and "the ECU counted 90 Sensors as implausible" in reason
    assert "refused 14 more first by an earlier check (repeated 4, wrong crc 1, wrong " \
           "sequence 9)" in reason
    assert without_out_of_range([ecu], None) == [ecu] and ecu_refusal_reasons(None) == []


@pytest.fixture
def node_and_link():
    """A real EcuNode running its loop on one end of a virtual bus, the bench's BusLink on
    the other; yields a maker that takes the node's SensorLimits."""
    made = []

    def make(limits=None):
        channel = f"refusals-{uuid.uuid4().hex}"
        node_bus = can.Bus(interface="virtual", channel=channel)
        bench_bus = can.Bus(interface="virtual", channel=channel)
        node = EcuNode(node_bus, FrameCodec(), build_core("passive", "estimated"),
                       NodeConfig(watchdog=WATCHDOG_S), limits=limits)
        stop = threading.Event()
        thread = threading.Thread(target=node.run, args=(stop.is_set,), daemon=True)
        thread.start()
        link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0, WATCHDOG_S)
        made.append((stop, thread, node_bus, bench_bus))
        return node, link

    yield make
    for stop, thread, *bus_pair in made:
        stop.set()
        thread.join(2.0)
        for bus in bus_pair:
            bus.shutdown()


SAMPLE = {"body_acc": 0.5, "wheel_acc": -2.0, "susp_defl": 0.01}


def test_a_start_the_ecu_refuses_as_implausible_begins_on_the_failsafe(node_and_link):
    node, link = node_and_link()
    t0 = time.monotonic()
    link.start({**SAMPLE, "susp_defl": 0.3}, -1.0, timeout_s=10.0)  # the frame carries 0.3 m
    assert time.monotonic() - t0 < 2.0  # the ECU's 10 Hz status said so: no 10 s wait
    assert link.refusals.frames["Sensors"] >= 1 and link.refusals.by_signal == {
        "susp_defl": link.refusals.frames["Sensors"]}
    assert link.command(0.0) is link.failsafe  # nothing held: the failsafe from tick 0
    assert node.summary()["rejected"]["by_message"]["Sensors"]["implausible"] >= 1
    # the first plausible frame is answered, and the bench leaves the failsafe
    link.send(SAMPLE, 0.001)
    assert link.wait_for_answer(1.0)
    assert link.command(0.001) is not link.failsafe
    assert link.stats.failsafe_events == [(0.0, "failsafe entered"), (0.001, "failsafe left")]


def test_an_ecu_that_is_up_but_answers_nothing_is_named_with_its_fault_bits(node_and_link):
    # an ECU whose own range is narrower than the bench knows of (another controller on the
    # bus): the bench does not predict the refusals, waits, and says what the ECU said
    _node, link = node_and_link(SensorLimits(susp_defl=0.001))
    with pytest.raises(EcuProcessError) as err:
        link.start(SAMPLE, -1.0, timeout_s=1.0)
    msg = str(err.value)
    assert "the ECU is up (its EcuStatus frames come)" in msg and "IMPLAUSIBLE" in msg
    assert "is ecu-run started" not in msg
