"""The ctypes structures of the compiled twins are the C structs: every size, every field's
offset and the enum values the C files export (ecu_core_layout, hil_sensor_layout,
hil_loop_layout) against the ctypes classes, and a structure that differs is refused with
an exception that ``python -O`` keeps."""

from __future__ import annotations

import ctypes
import subprocess
import sys

import pytest

from ecu import compiled as ecu_compiled
from hil.loop import compiled as loop_compiled
from hil.sensors import compiled as sensors_compiled
from native_lib import NativeLayoutError, check_layout, read_layout


def test_every_struct_of_the_loop_library_is_its_ctypes_structure():
    lib = loop_compiled.library()
    table = loop_compiled.check_library(lib)  # raises for any difference
    sizes = {k for k in table if k.startswith("sizeof ")}
    assert sizes == {f"sizeof {n}" for n in ("hil_signal", "hil_loop", "hil_command",
                                             "hil_timing", "hil_loop_stop")}
    # the stop codes the loop raises by are C's numbers, in C's order
    stops = ["STOP_NONE", "STOP_SET_REAL", "STOP_DO_STEP", "STOP_GET_REAL", "STOP_NOT_FINITE",
             "STOP_TERMINATE", "STOP_EARLY_RETURN", "STOP_QUEUE_FULL", "STOP_IMPLAUSIBLE"]
    assert [table[s] for s in stops] == list(range(len(stops)))
    core = ecu_compiled.check_library(lib)
    assert core["sizeof ecu_core"] == ctypes.sizeof(ecu_compiled.EcuCoreStruct)
    sensors_compiled.check_library(lib)


def test_the_core_library_exports_every_law_kind_the_python_side_names():
    table = ecu_compiled.layout()
    kinds = [table[k] for k in ("LAW_PASSIVE", "LAW_SKYHOOK", "LAW_GROUNDHOOK", "LAW_HYBRID",
                                "LAW_ADD", "LAW_SH_ADD", "LAW_WV", "LAW_WC", "LAW_MIXED")]
    assert kinds == list(range(9))  # ecu_core.h's enum, in its order
    assert table["ECU_N_MEAS"] == 3 and table["ECU_N_MEAS_IDEAL"] == 6


class _Swapped(ctypes.Structure):
    """hil_command with two fields the wrong way round (same size, same offsets)."""
    _fields_ = [("c_demand", ctypes.c_double), ("current", ctypes.c_double),
                ("age_s", ctypes.c_double), ("failsafe", ctypes.c_double)]


class _Short(ctypes.Structure):
    """hil_command without its last field."""
    _fields_ = [("current", ctypes.c_double), ("c_demand", ctypes.c_double),
                ("age_s", ctypes.c_double)]


@pytest.mark.parametrize("wrong", [_Swapped, _Short], ids=["swapped", "short"])
def test_a_structure_that_is_not_the_c_struct_is_refused(wrong):
    table = read_layout(loop_compiled.library(), "hil_loop_layout")
    with pytest.raises(NativeLayoutError, match="hil_command"):
        check_layout(table, {"hil_command": wrong})
    with pytest.raises(NativeLayoutError, match="HIL_QUEUE"):
        check_layout(table, {}, {"HIL_QUEUE": 63})


def test_python_O_keeps_the_check():
    code = ("import ctypes\n"
            "from ecu import compiled\n"
            "from native_lib import NativeLayoutError, check_layout, read_layout\n"
            "class Law(ctypes.Structure):\n"
            "    _fields_ = compiled.LawStruct._fields_[:-1]\n"
            "table = read_layout(compiled.library(), 'ecu_core_layout')\n"
            "try:\n"
            "    check_layout(table, {'ecu_law': Law})\n"
            "except NativeLayoutError as exc:\n"
            "    print('refused:', exc)\n")
    proc = subprocess.run([sys.executable, "-O", "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("refused: ") and "sizeof ecu_law" in proc.stdout
