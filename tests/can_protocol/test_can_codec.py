"""Frame codec: round trips over every signal's full range, agreement with cantools, E2E."""

from __future__ import annotations

import math

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_protocol import (
    BENCH_STATES,
    CONTROLLER_IDS,
    ECU_STATES,
    E2EStatus,
    FrameCodec,
    SignalRangeError,
    UnknownMessageError,
    load_database,
)

DB = load_database()
CODEC = FrameCodec(DB)
NAMES = [m.name for m in DB.messages]


def _values_strategy(name: str) -> st.SearchStrategy[dict[str, float]]:
    """Physical values anywhere in each signal's declared range."""
    layout = CODEC.layout(name)
    fields = {}
    for sig in layout.signals:
        if sig.integer:
            fields[sig.name] = st.integers(sig.raw_min, sig.raw_max)
        else:
            fields[sig.name] = st.floats(sig.minimum, sig.maximum, allow_nan=False)
    return st.fixed_dictionaries(fields)


def _any_message() -> st.SearchStrategy[tuple[str, dict[str, float]]]:
    return st.sampled_from(NAMES).flatmap(lambda n: st.tuples(st.just(n), _values_strategy(n)))


def test_contract_messages_and_ids() -> None:
    ids = {m.name: m.frame_id for m in DB.messages}
    assert set(ids) == {"CurrentCommand", "Sensors", "SensorsTrueVel", "EcuStatus", "BenchStatus"}
    # lower ID wins arbitration: command, then sensors, then status
    assert ids["CurrentCommand"] < ids["Sensors"] < ids["SensorsTrueVel"]
    assert ids["SensorsTrueVel"] < ids["EcuStatus"] and ids["SensorsTrueVel"] < ids["BenchStatus"]
    for m in DB.messages:
        assert m.length == 8 and not m.is_extended_frame and m.frame_id <= 0x7FF
        assert not m.is_fd
        assert {"crc", "counter"} <= {s.name for s in m.signals}
    assert DB.get_message_by_name("EcuStatus").cycle_time == 100
    assert DB.get_message_by_name("BenchStatus").cycle_time == 100


@pytest.mark.parametrize(
    ("message", "signal", "lo", "hi", "resolution"),
    [
        ("Sensors", "body_acc", -50.0, 50.0, 0.005),
        ("Sensors", "wheel_acc", -500.0, 500.0, 0.05),
        ("Sensors", "susp_defl", -0.25, 0.25, 2e-5),
        ("SensorsTrueVel", "body_vel", -5.0, 5.0, 5e-4),
        ("SensorsTrueVel", "wheel_vel", -5.0, 5.0, 5e-4),
        ("SensorsTrueVel", "defl_vel", -5.0, 5.0, 5e-4),
        ("CurrentCommand", "current", 0.0, 3.5, 1e-3),
        ("CurrentCommand", "c_demand", 0.0, 5000.0, 0.5),
    ],
)
def test_physical_ranges_fit(message: str, signal: str, lo: float, hi: float, resolution: float):
    sig = DB.get_message_by_name(message).get_signal_by_name(signal)
    assert sig.minimum <= lo and sig.maximum >= hi
    assert sig.scale <= resolution
    # the declared range is representable in the raw bits
    n = sig.length
    raw_lo, raw_hi = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if sig.is_signed else (0, (1 << n) - 1)
    assert raw_lo * sig.scale - 1e-12 <= sig.minimum and sig.maximum <= raw_hi * sig.scale + 1e-12


def test_value_tables_match_python_enums() -> None:
    def table(msg: str, sig: str) -> dict[str, int]:
        choices = DB.get_message_by_name(msg).get_signal_by_name(sig).choices
        return {str(v): int(k) for k, v in choices.items()}

    assert table("EcuStatus", "ecu_state") == ECU_STATES
    assert table("CurrentCommand", "ecu_state") == ECU_STATES
    assert table("EcuStatus", "controller_id") == CONTROLLER_IDS
    assert table("BenchStatus", "bench_state") == BENCH_STATES


@settings(max_examples=300)
@given(_any_message(), st.integers(0, 15))
def test_round_trip_every_message_full_range(item: tuple[str, dict], counter: int) -> None:
    name, values = item
    tx, rx = FrameCodec(DB), FrameCodec(DB)
    msg = tx.encode(name, values, counter=counter)
    assert msg.dlc == 8 and msg.arbitration_id == DB.get_message_by_name(name).frame_id
    dec = rx.decode(msg)
    assert dec.name == name and dec.status is E2EStatus.OK and dec.counter == counter
    for sig in tx.layout(name).signals:
        if sig.integer:
            assert dec.values[sig.name] == values[sig.name]
        else:
            assert abs(dec.values[sig.name] - values[sig.name]) <= sig.scale / 2 * (1 + 1e-9)


@settings(max_examples=300)
@given(_any_message(), st.integers(0, 15))
def test_fast_codec_agrees_with_cantools(item: tuple[str, dict], counter: int) -> None:
    name, values = item
    payload = CODEC.encode_payload(name, values, counter)
    message = DB.get_message_by_name(name)
    # cantools decodes our bytes to the same values, counter and CRC byte
    ref = message.decode(payload, decode_choices=False, scaling=True)
    assert ref["counter"] == counter and ref["crc"] == payload[0]
    ours = CODEC.decode_payload(name, payload)
    for key, value in ours.items():
        assert value == ref[key], key
    # cantools encodes the same values (with our counter and CRC) to the same bytes
    full = dict(values, counter=counter, crc=payload[0])
    assert message.encode(full, strict=False) == payload


@given(_any_message(), st.integers(0, 7), st.integers(1, 255))
def test_corrupted_byte_detected(item: tuple[str, dict], index: int, flip: int) -> None:
    name, values = item
    tx, rx = FrameCodec(DB), FrameCodec(DB)
    msg = tx.encode(name, values)
    data = bytearray(msg.data)
    data[index] ^= flip
    bad = can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False, data=data)
    assert rx.decode(bad).status is E2EStatus.WRONG_CRC
    assert rx.counters[name]["wrong_crc"] == 1


def test_frame_under_wrong_id_detected() -> None:
    msg = CODEC.encode("SensorsTrueVel", {"body_vel": 0.1, "wheel_vel": 0.2, "defl_vel": 0.3})
    moved = can.Message(
        arbitration_id=CODEC.frame_id("Sensors"), is_extended_id=False, data=msg.data
    )
    assert FrameCodec(DB).decode(moved).status is E2EStatus.WRONG_CRC


def test_repeated_and_lost_counted() -> None:
    tx, rx = FrameCodec(DB), FrameCodec(DB)
    vals = {"body_acc": 0.0, "wheel_acc": 0.0, "susp_defl": 0.0}
    frames = [tx.encode("Sensors", vals) for _ in range(40)]
    statuses = [rx.decode(frames[0]).status, rx.decode(frames[1]).status]
    statuses.append(rx.decode(frames[1]).status)  # repeated
    dec = rx.decode(frames[4])  # 2 lost: the largest gap the default max_delta 3 accepts
    statuses.append(dec.status)
    assert dec.lost == 2
    assert statuses == [E2EStatus.OK, E2EStatus.OK, E2EStatus.REPEATED, E2EStatus.LOST]
    for f in frames[5:]:
        assert rx.decode(f).status is E2EStatus.OK  # the counter wraps twice without error
    c = rx.counters["Sensors"]
    assert c["repeated"] == 1 and c["lost_frames"] == 2 and c["lost_events"] == 1
    assert c["rx"] == 39 and c["ok"] == 37 and c["wrong_crc"] == 0
    assert tx.counters["Sensors"]["tx"] == 40
    assert rx.e2e_errors("Sensors") == 3


def test_a_jump_beyond_max_delta_is_a_sequence_error_and_moves_nothing() -> None:
    tx, rx = FrameCodec(DB), FrameCodec(DB)
    vals = {"body_acc": 0.0, "wheel_acc": 0.0, "susp_defl": 0.0}
    frames = [tx.encode("Sensors", vals) for _ in range(8)]
    assert rx.decode(frames[0]).status is E2EStatus.OK
    assert rx.decode(frames[5]).status is E2EStatus.WRONG_SEQUENCE  # +5 > 3
    assert rx.decode(frames[1]).status is E2EStatus.OK  # the sequence was not moved
    # decoded without commit: classified, counted, but the next frame is judged against 1
    dec = rx.decode(frames[2], commit=False)
    assert dec.status is E2EStatus.OK
    assert rx.decode(frames[2]).status is E2EStatus.OK
    assert rx.counters["Sensors"]["wrong_sequence"] == 1


def test_kept_in_sequence_moves_the_counter_on_but_not_the_timeout() -> None:
    tx, rx = FrameCodec(DB, timeouts={"Sensors": 0.01}), FrameCodec(DB, timeouts={"Sensors": 0.01})
    vals = {"body_acc": 0.0, "wheel_acc": 0.0, "susp_defl": 0.0}
    frames = [tx.encode("Sensors", vals) for _ in range(20)]
    assert rx.decode(frames[0], now=1.0).status is E2EStatus.OK
    for f in frames[1:16]:  # fifteen frames read too late to be used
        rx.keep_in_sequence(rx.decode(f, now=1.02, commit=False))
    # the next frame follows the last one kept (without them: a delta of 16, a repeat)
    assert rx.decode(frames[16], now=1.02, commit=False).status is E2EStatus.OK
    # none of the kept ones fed the timeout: 20 ms after the last used frame it is stale
    assert rx.poll("Sensors", 1.02) is E2EStatus.STALE


def test_stale_via_codec_poll() -> None:
    rx = FrameCodec(DB, timeouts={"Sensors": 0.01})
    rx.decode(CODEC.encode("Sensors", {"body_acc": 0, "wheel_acc": 0, "susp_defl": 0}), now=5.0)
    assert rx.poll("Sensors", 5.005) is E2EStatus.OK
    assert rx.poll("Sensors", 5.011) is E2EStatus.STALE
    assert rx.counters["Sensors"]["stale"] == 1
    # default timeout: 3 cycle times, at least 20 ms
    assert FrameCodec(DB).checkers["EcuStatus"].timeout == pytest.approx(0.3)
    assert FrameCodec(DB).checkers["Sensors"].timeout == pytest.approx(0.02)


def test_unknown_id() -> None:
    rx = FrameCodec(DB)
    dec = rx.decode(can.Message(arbitration_id=0x7FF, is_extended_id=False, data=bytes(8)))
    assert dec.name is None and dec.status is E2EStatus.UNKNOWN_ID
    assert rx.counters["unknown_id"]["rx"] == 1


@pytest.mark.parametrize(
    "values",
    [
        {"body_acc": 70.0, "wheel_acc": 0.0, "susp_defl": 0.0},
        {"body_acc": 0.0, "wheel_acc": -700.0, "susp_defl": 0.0},
        {"body_acc": 0.0, "wheel_acc": 0.0, "susp_defl": 0.4},
        {"body_acc": math.nan, "wheel_acc": 0.0, "susp_defl": 0.0},
        {"body_acc": math.inf, "wheel_acc": 0.0, "susp_defl": 0.0},
        {"body_acc": 0.0, "wheel_acc": 0.0},
        {"body_acc": "x", "wheel_acc": 0.0, "susp_defl": 0.0},
    ],
)
def test_strict_range_check_raises_named_error(values: dict) -> None:
    codec = FrameCodec(DB)
    with pytest.raises(SignalRangeError) as info:
        codec.encode("Sensors", values)
    assert "Sensors." in str(info.value)
    assert codec.counters["Sensors"]["tx"] == 0  # nothing sent, counter not advanced


def test_negative_current_rejected_and_saturation_when_not_strict() -> None:
    cmd = {
        "current": -0.1,
        "c_demand": 1000.0,
        "sensor_counter": 0,
        "sensor_crc": 0,
        "ecu_state": 0,
        "sensors_ideal": 0,
    }
    with pytest.raises(SignalRangeError):
        CODEC.encode("CurrentCommand", cmd)
    msg = CODEC.encode("CurrentCommand", dict(cmd, c_demand=1e6), strict=False)
    values = FrameCodec(DB).decode(msg).values
    assert values["current"] == 0.0
    assert values["c_demand"] == pytest.approx(6553.5)


def test_unknown_message_name() -> None:
    with pytest.raises(UnknownMessageError):
        CODEC.encode("Nope", {})
    with pytest.raises(KeyError):  # also a KeyError
        CODEC.layout("Nope")


def _signal_values(sig) -> list[float]:
    """Values across a signal's range and beyond: the limits, the half steps next to them
    (where rounding decides), a grid over the range, one step beyond, far beyond, +-inf."""
    step = 1.0 if sig.integer else sig.scale
    lo, hi = sig.minimum, sig.maximum
    grid = [lo + (hi - lo) * i / 37 for i in range(38)]
    edges = [lo - step, lo - step / 2, lo, lo + step / 2, hi - step / 2, hi, hi + step / 2,
             hi + step, 10 * (hi - lo) + hi, lo - 10 * (hi - lo), math.inf, -math.inf, 0.0]
    return [float(v) for v in grid + edges]


@pytest.mark.parametrize("name", NAMES)
def test_quantize_is_the_payload_round_trip_with_the_same_saturation_counts(name: str) -> None:
    via_payload, direct = FrameCodec(DB), FrameCodec(DB)
    layout = via_payload.layout(name)
    columns = {sig.name: _signal_values(sig) for sig in layout.signals}
    rows = max(len(c) for c in columns.values())
    for i in range(rows):  # every signal swept at once, each over its own values
        values = {n: c[i % len(c)] for n, c in columns.items()}
        if i % 3 == 0:  # integer signals also given as ints, as the ECU sends them
            values = {s.name: int(values[s.name]) if s.integer and math.isfinite(
                values[s.name]) else values[s.name] for s in layout.signals}
        payload = via_payload.encode_payload(name, values, 0, strict=False)
        expected = via_payload.decode_payload(name, payload)
        got = direct.quantize(name, values, strict=False)
        assert got == expected and [type(v) for v in got.values()] == [
            type(v) for v in expected.values()]
    assert direct.saturated == via_payload.saturated
    assert all(via_payload.saturated.get(f"{name}.{s.name}", 0) > 0 for s in layout.signals)


def test_quantize_refuses_what_the_payload_refuses() -> None:
    codec = FrameCodec(DB)
    bad = {"body_acc": math.nan, "wheel_acc": 0.0, "susp_defl": 0.0}
    for call in (lambda: codec.encode_payload("Sensors", bad, 0, strict=False),
                 lambda: codec.quantize("Sensors", bad, strict=False),
                 lambda: codec.quantize("Sensors", {"body_acc": 70.0, "wheel_acc": 0.0,
                                                    "susp_defl": 0.0}),
                 lambda: codec.quantize("Sensors", {"body_acc": 0.0})):
        with pytest.raises(SignalRangeError):
            call()
    assert codec.quantize("Sensors", {"body_acc": 1.0}, fill=0) == {
        "body_acc": 1.0, "wheel_acc": 0.0, "susp_defl": 0.0}
    assert codec.saturated == {}
    cmd = {"current": 7.0, "c_demand": 1234.56, "ecu_state": 9}  # ecu_state beyond 0..3
    got = codec.quantize("CurrentCommand", cmd, strict=False, signals={"current", "c_demand"})
    assert got == {"current": 65535 * 0.0001, "c_demand": 12346 * 0.1}  # raw x scale
    assert codec.saturated == {"CurrentCommand.current": 1}  # only the signals asked for
