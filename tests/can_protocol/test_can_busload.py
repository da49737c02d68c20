"""Bus load: worst-case stuffed frame lengths and loads against hand computations."""

from __future__ import annotations

import warnings

import pytest

from can_protocol import BusOverloadError, bus_load, check_bus_load, frame_bits, loop_bus_load
from can_protocol.busload import BusLoadWarning


@pytest.mark.parametrize("dlc", range(9))
def test_frame_bits_match_davis_2007(dlc: int) -> None:
    # Davis, Burns, Bril, Lukkien (2007): worst case (55 + 10 s) bits for 11-bit IDs,
    # (80 + 10 s) for 29-bit IDs, intermission included.
    assert frame_bits(dlc) == 55 + 10 * dlc
    assert frame_bits(dlc, extended=True) == 80 + 10 * dlc
    assert frame_bits(dlc, stuffing=False) == 47 + 8 * dlc


def test_eight_byte_frame_is_135_bits() -> None:
    assert frame_bits(8) == 135
    with pytest.raises(ValueError):
        frame_bits(9)


def test_loop_load_by_hand() -> None:
    # 1 kHz, estimated sensors: Sensors + CurrentCommand each tick, two 10 Hz status frames.
    expected_bits = 2 * 135 * 1000 + 2 * 135 * 10  # 272 700 bit/s
    load = loop_bus_load(1000.0)
    assert load.bits_per_second == expected_bits
    assert load.load == pytest.approx(expected_bits / 500_000)
    assert "54.5 %" in load.summary()
    ideal = loop_bus_load(1000.0, sensors="ideal", bitrate=1_000_000)
    assert ideal.bits_per_second == 3 * 135 * 1000 + 2 * 135 * 10
    assert ideal.per_message["SensorsTrueVel"] == 135_000


def test_bus_load_generic_entries() -> None:
    load = bus_load([("a", 8, 100.0), ("b", 0, 50.0, True)], bitrate=125_000)
    assert load.bits_per_second == 135 * 100 + 80 * 50
    with pytest.raises(ValueError):
        bus_load([], bitrate=0)


def test_check_thresholds() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_bus_load(loop_bus_load(1000.0))  # 54.5 %: silent
    with pytest.warns(BusLoadWarning, match="above 80 %"):
        check_bus_load(loop_bus_load(1000.0, sensors="ideal"))  # 81.5 %
    over = loop_bus_load(2000.0)  # 109 %
    with pytest.raises(BusOverloadError, match="beyond 100 %"):
        check_bus_load(over)
    with pytest.warns(BusLoadWarning):
        assert check_bus_load(over, force=True) is over
