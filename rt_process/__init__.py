"""Best-effort real-time process setup: SCHED_FIFO, mlockall, CPU pinning, a frozen GC.

Shared by the bench (``hil``) and the ECU process (``ecu``), which import nothing else of
each other.

Each step that the process is not allowed to take is reported as a note, never an error:
the run still works, only with less deterministic timing.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import os
import signal
import subprocess
import sys
from pathlib import Path

MCL_CURRENT, MCL_FUTURE = 1, 2
#: The kernel's unit of the times in /proc/stat [ticks per second].
CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
PR_SET_PDEATHSIG = 1


#: What :func:`prepare_realtime` changed that :func:`release_realtime` gives back: the CPUs
#: the thread could run on before it was pinned, and whether memory was locked.
_UNDO: dict = {}


def prepare_realtime(cpu: int | None, priority: int = 80, lock_memory: bool = True,
                     fifo: bool = True) -> list[str]:
    """Apply what is permitted and return one note per setting (applied or not, and why)."""
    notes: list[str] = []
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        try:
            _UNDO.setdefault("cpus", os.sched_getaffinity(0))
            os.sched_setaffinity(0, {cpu})
            notes.append(f"pinned to CPU {cpu}")
        except OSError as exc:
            notes.append(f"CPU pinning not permitted ({exc.strerror})")
    if fifo and hasattr(os, "SCHED_FIFO"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            notes.append(f"SCHED_FIFO priority {priority}")
            throttle = rt_throttle()
            if throttle is not None:
                notes.append(throttle)
        except OSError as exc:
            notes.append(f"SCHED_FIFO not permitted ({exc.strerror}); running SCHED_OTHER "
                         "(run as root or grant CAP_SYS_NICE for better timing)")
    if lock_memory:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            _UNDO["locked"] = True
            notes.append("memory locked (mlockall)")
        else:
            err = ctypes.get_errno()
            notes.append(f"mlockall not permitted ({os.strerror(err)})")
    gc.collect()
    gc.freeze()
    gc.disable()
    notes.append("garbage collector frozen and disabled for the run")
    return notes


RT_SYSCTL = "/proc/sys/kernel/sched_rt_{}_us"


def rt_throttle() -> str | None:
    """A note on the kernel's real-time throttling when it is on (None when it is off or
    unknown): a SCHED_FIFO task that runs for ``sched_rt_runtime_us`` of every
    ``sched_rt_period_us`` is stopped for the rest of that period."""
    try:
        runtime, period = (int(Path(RT_SYSCTL.format(n)).read_text())
                           for n in ("runtime", "period"))
    except (OSError, ValueError):
        return None
    if runtime < 0 or runtime >= period:
        return None
    return (f"real-time throttling on: a SCHED_FIFO task that keeps its CPU busy is stopped "
            f"for {(period - runtime) / 1e3:g} ms of every {period / 1e3:g} ms "
            f"(kernel.sched_rt_runtime_us = {runtime})")


def release_realtime() -> None:
    """Back to normal scheduling, the CPUs and unlocked memory of before, and garbage
    collection after the run (a process that runs the bench in-process, such as a test
    session, would otherwise stay on one CPU: the runs after it found a single CPU and put
    the bench and the ECU on it)."""
    if hasattr(os, "SCHED_OTHER"):
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    if "cpus" in _UNDO:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, _UNDO.pop("cpus"))
    if _UNDO.pop("locked", False):
        ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True).munlockall()
    gc.enable()
    gc.unfreeze()


def child_setup() -> None:
    """In a child of the bench: normal scheduling, and SIGTERM when the bench dies.

    A child forked from the real-time loop would inherit SCHED_FIFO; one that outlived a
    killed bench would stay on the bus forever.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def stop_child(proc: subprocess.Popen, timeout_s: float) -> None:
    """SIGTERM a child that still runs, wait up to ``timeout_s`` [s], then SIGKILL it."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def module_argv(module: str) -> list[str]:
    """``python -m module`` with asammdf kept out: python-can imports asammdf (and pandas)
    when it is installed, for its MF4 log writer, which is 0.3 to 0.7 s of start-up (20 times
    that on an emulated CPU) that a child writing no MDF4 (the ECU, the bus monitor) does not
    need and that a restart after a fault would wait for."""
    return [sys.executable, "-c", "import runpy, sys; sys.modules['asammdf'] = None; "
            f"runpy.run_module({module!r}, run_name='__main__', alter_sys=True)"]


#: Where the kernel says what each CPU spent its time on.
PROC_STAT = Path("/proc/stat")


def cpu_times(cpu: int | None = None, stat: Path = PROC_STAT) -> dict[str, float] | None:
    """Cumulative times [s] of one CPU (or all, None) from /proc/stat (or a file ``stat`` in
    its format): user, system, idle, irq, softirq and steal (the time the hypervisor ran
    something else); None where the machine does not say (resolution 1/:data:`CLK_TCK` s)."""
    name = "cpu" if cpu is None else f"cpu{cpu}"
    try:
        for line in stat.read_text().splitlines():
            f = line.split()
            if f[0] == name:
                v = [int(x) / CLK_TCK for x in f[1:]]
                return {"user": v[0], "system": v[2], "idle": v[3], "irq": v[5],
                        "softirq": v[6], "steal": v[7]}
    except (OSError, IndexError, ValueError):
        pass
    return None
