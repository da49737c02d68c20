"""Shared pieces of the benchmarks: running ``hil-run``, sampling processes, the machine.

Process figures come from ``/proc/<pid>/stat`` and ``/proc/<pid>/statm`` (no psutil): CPU
time [s] as utime + stime, resident memory [bytes]. A :class:`ProcSampler` thread follows a
process and its descendants (the spawned ECU, a CPU hog) while a run goes on.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rt_process import CLK_TCK

REPO = Path(__file__).resolve().parents[1]
PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


class BenchError(Exception):
    """A benchmark could not run (the message says what and why)."""


def env_with_repo() -> dict[str, str]:
    """The environment with the repository first on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"]
                                     if env.get("PYTHONPATH") else "")
    return env


def pct(values: np.ndarray | list[float], qs: tuple[float, ...] = (50, 99, 99.9)) -> list[float]:
    """Percentiles of ``values`` (NaN for an empty array)."""
    a = np.asarray(values, float)
    if a.size == 0:
        return [float("nan")] * len(qs)
    return [float(v) for v in np.percentile(a, qs)]


def load_average() -> tuple[float, float, float]:
    """The 1, 5 and 15 minute load averages."""
    return os.getloadavg()


BUSY_MARKS = ("hil.cli", "hil-run", "ecu.cli", "ecu-run", "qemu-system", "pytest")


def _ancestors(pid: int) -> set[int]:
    out = set()
    while pid > 1 and pid not in out:
        out.add(pid)
        st = _read_stat(pid)
        if st is None:
            break
        pid = st[0]
    return out


def foreign_benches() -> list[str]:
    """Command lines of bench, ECU, QEMU or pytest processes that are not ours."""
    mine = _ancestors(os.getpid())
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        pid = int(d.name)
        cmd = _cmdline(pid)
        if any(m in cmd for m in BUSY_MARKS) and not (_ancestors(pid) & mine):
            out.append(cmd[:120])
    return out


def wait_for_calm(threshold: float = 0.7, max_wait_s: float = 0.0, poll_s: float = 15.0,
                  say=print) -> dict:
    """Wait (up to ``max_wait_s``) until no foreign bench, ECU, QEMU or pytest process runs
    and the 1-minute load average is below ``threshold``; what was seen last."""
    end = time.monotonic() + max_wait_s
    while True:
        la, others = load_average(), foreign_benches()
        if (la[0] < threshold and not others) or time.monotonic() >= end:
            break
        say(f"waiting for a calm machine: load {la[0]:.2f}, {len(others)} other bench "
            f"processes{': ' + others[0] if others else ''}")
        time.sleep(poll_s)
    return {"load_1min": round(la[0], 2), "foreign_processes": len(others),
            "calm": la[0] < threshold and not others}


# ----------------------------------------------------------------------------- /proc
def _read_stat(pid: int) -> tuple[int, float] | None:
    """(ppid, CPU seconds) of ``pid``, None when it is gone."""
    try:
        raw = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    rest = raw[raw.rfind(")") + 2:].split()  # fields after "(comm)"; rest[0] is field 3
    return int(rest[1]), (int(rest[11]) + int(rest[12])) / CLK_TCK


def _rss(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE
    except (OSError, IndexError, ValueError):
        return None


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(
            errors="replace")
    except OSError:
        return ""


def children(pid: int) -> list[int]:
    """Direct children of ``pid``."""
    out: list[int] = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            text = (task / "children").read_text().split()
            out += [int(c) for c in text]
    except OSError:
        pass
    return out


def role_of(cmdline: str) -> str:
    """Which part of a bench run a process is, from its command line."""
    if "ecu.cli" in cmdline or "ecu-run" in cmdline:
        return "ecu"
    if "while True" in cmdline:
        return "hog"
    return "other"


@dataclass
class ProcTrack:
    """Samples of one process: times [s since sampler start], CPU [s], RSS [bytes]."""

    pid: int
    role: str
    t: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    rss: list[int] = field(default_factory=list)

    def cpu_percent(self, skip_s: float = 1.5) -> float | None:
        """Mean CPU use [% of one core] over the samples, less the first ``skip_s``."""
        if len(self.t) < 2:
            return None
        t = np.asarray(self.t)
        i0 = int(np.searchsorted(t, t[0] + skip_s))
        if i0 >= len(t) - 1:
            i0 = 0
        dt = t[-1] - t[i0]
        return round(100.0 * (self.cpu[-1] - self.cpu[i0]) / dt, 1) if dt > 0 else None

    def rss_mb(self) -> dict[str, float] | None:
        """First, last and peak RSS [MB]."""
        if not self.rss:
            return None
        return {"first": round(self.rss[0] / 1e6, 2), "last": round(self.rss[-1] / 1e6, 2),
                "max": round(max(self.rss) / 1e6, 2)}


class ProcSampler:
    """Sample a process and its descendants every ``period_s`` in a thread."""

    def __init__(self, root: int, period_s: float = 0.5):
        self.root = root
        self.period_s = period_s
        self.tracks: dict[int, ProcTrack] = {}
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> ProcSampler:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.sample()
            self._stop.wait(self.period_s)

    def sample(self) -> None:
        """Take one sample of every live process of the tree."""
        now = time.monotonic() - self._t0
        todo = [self.root]
        while todo:
            pid = todo.pop()
            st = _read_stat(pid)
            if st is None:
                continue
            rss = _rss(pid)
            track = self.tracks.get(pid)
            if track is None:
                role = "bench" if pid == self.root else role_of(_cmdline(pid))
                track = self.tracks[pid] = ProcTrack(pid, role)
            track.t.append(now)
            track.cpu.append(st[1])
            track.rss.append(rss or 0)
            todo += children(pid)

    def by_role(self, role: str) -> list[ProcTrack]:
        return [t for t in self.tracks.values() if t.role == role]


# ----------------------------------------------------------------------------- hil-run
@dataclass
class HilRun:
    """One ``hil-run`` subprocess: its summary, folder, process samples and wall time."""

    summary: dict
    folder: Path
    wall_s: float
    returncode: int
    sampler: ProcSampler
    output: str

    def cpu_percent(self, role: str) -> float | None:
        tracks = self.sampler.by_role(role)
        values = [c for c in (t.cpu_percent() for t in tracks) if c is not None]
        return round(sum(values), 1) if values else None

    def timing(self) -> dict[str, np.ndarray]:
        """Per-tick lateness_ns and exec_ns (timing.npz)."""
        with np.load(self.folder / "timing.npz") as z:
            return {k: z[k] for k in z.files}

    def channel(self, name: str) -> np.ndarray:
        from hil.record.channels import load_channels

        return load_channels(self.folder)[name]


def run_hil(args: list[str], out: Path, timeout_s: float = 900.0,
            sample_period_s: float | None = 0.5) -> HilRun:
    """Run ``python -m hil.cli ARGS --out OUT`` and sample its processes every
    ``sample_period_s`` [s] while it runs (None: not at all, and no CPU figures)."""
    out = Path(out)
    cmd = [sys.executable, "-m", "hil.cli", *args, "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=REPO, env=env_with_repo(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    sampler = ProcSampler(proc.pid, sample_period_s or 0.5)
    if sample_period_s is not None:
        sampler.start()
    try:
        text, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        sampler.sample()
        sampler.stop()
        kill_tree(proc, sampler)
        raise BenchError(f"hil-run {' '.join(args)} did not finish in {timeout_s:g} s") from None
    sampler.stop()
    wall = time.perf_counter() - t0
    path = out / "summary.json"
    if not path.exists():
        raise BenchError(f"hil-run {' '.join(args)} wrote no summary (exit {proc.returncode}): "
                         + " | ".join(text.strip().splitlines()[-3:]))
    return HilRun(json.loads(path.read_text()), out, wall, proc.returncode, sampler, text)


def kill_tree(proc: subprocess.Popen, sampler: ProcSampler) -> None:
    """Kill ``proc`` and every descendant the sampler saw (by pid, children first)."""
    for pid in sorted(sampler.tracks, reverse=True):
        if pid != proc.pid and _read_stat(pid) is not None:
            try:
                os.kill(pid, 9)
            except OSError:
                pass
    proc.kill()
    proc.communicate()


def start_hog(cpu: int | None) -> subprocess.Popen:
    """A busy process at normal priority (SCHED_OTHER), pinned to ``cpu`` when given."""
    def prepare() -> None:
        if hasattr(os, "SCHED_OTHER"):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})

    return subprocess.Popen([sys.executable, "-c", "while True:\n    pass\n"],
                            preexec_fn=prepare)


def bench_cpu() -> int | None:
    """The CPU that ``hil-run`` pins its loop to (the last one it may use), if several."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return cpus[-1] if len(cpus) > 1 else None


# ----------------------------------------------------------------------------- machine
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def _version(module: str) -> str:
    try:
        from importlib.metadata import version

        return version(module)
    except Exception:
        return "-"


def stalls(lateness_ns: np.ndarray, exec_ns: np.ndarray, period_ns: int,
           threshold_ns: int = 500_000) -> dict:
    """Where a lateness tail comes from: gaps between tick starts longer than the period
    by more than ``threshold_ns`` (the loop did not run), and ticks whose own execution took
    longer than ``threshold_ns``; counts, longest and total [ms]."""
    gaps = np.diff(lateness_ns.astype(np.int64))  # start_k - start_(k-1) - period
    g = gaps[gaps > threshold_ns]
    e = exec_ns[exec_ns > threshold_ns]
    return {"gaps": int(g.size), "gap_max_ms": round(float(g.max()) / 1e6, 2) if g.size else 0,
            "gap_total_ms": round(float(g.sum()) / 1e6, 1),
            "long_ticks": int(e.size),
            "long_tick_max_ms": round(float(e.max()) / 1e6, 2) if e.size else 0,
            "long_tick_total_ms": round(float(e.sum()) / 1e6, 1)}


def steal_percent(interval_s: float = 1.0) -> float | None:
    """CPU time stolen by the hypervisor over ``interval_s`` [% of all CPUs]."""
    def read() -> list[int] | None:
        try:
            return [int(v) for v in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
        except OSError:
            return None

    a = read()
    time.sleep(interval_s)
    b = read()
    if not a or not b or len(a) < 8:
        return None
    d = [y - x for x, y in zip(a, b, strict=False)]
    return round(100.0 * d[7] / max(1, sum(d)), 2)


def machine_info() -> dict:
    """Cores, CPU model, kernel, Python and library versions, the date and the load."""
    la = load_average()
    return {
        "date_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "cores": os.cpu_count(),
        "cpu": _cpu_model(),
        "kernel": platform.release(),
        "os": platform.platform(terse=True),
        "python": platform.python_version(),
        "fmpy": _version("fmpy"),
        "python-can": _version("python-can"),
        "numpy": _version("numpy"),
        "libcosimpy": _version("libcosimpy"),
        "load_average": [round(v, 2) for v in la],
        "rt_runtime_us": _read_int("/proc/sys/kernel/sched_rt_runtime_us"),
        "root": os.geteuid() == 0 if hasattr(os, "geteuid") else False,
    }


def _read_int(path: str) -> int | None:
    try:
        return int(Path(path).read_text().strip())
    except (OSError, ValueError):
        return None


def hist_log_us(values_ns: np.ndarray, lo_us: float = 0.1, hi_us: float = 1e5,
                bins: int = 60) -> dict[str, list]:
    """A histogram on log-spaced bins [us]; values below ``lo_us`` go to the first bin."""
    us = np.clip(np.asarray(values_ns, float) / 1e3, lo_us, hi_us)
    edges = np.logspace(np.log10(lo_us), np.log10(hi_us), bins + 1)
    counts, _ = np.histogram(us, edges)
    return {"edges_us": [round(float(e), 4) for e in edges], "counts": counts.tolist()}
