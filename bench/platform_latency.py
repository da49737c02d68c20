"""The machine's own timer latency: a loop that does nothing but sleep to absolute deadlines.

    python -m bench.platform_latency [--rate 1000] [--duration 30]

A small C program (compiled on the fly with the machine's C compiler, like ``cyclictest``)
sleeps with ``clock_nanosleep(TIMER_ABSTIME)`` to deadlines ``t0 + k/rate``, pinned to the
bench's CPU, SCHED_FIFO 80 and mlockall when permitted, and records how late each wake-up
is. No Python, no FMU, no bus: whatever lateness it sees, every real-time loop on this
machine sees too. The hypervisor's steal time on that CPU over the run is reported with it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.common import bench_cpu, stalls
from hil.loop.scheduler import percentiles_us
from rt_process import cpu_times

SOURCE = r"""
#define _GNU_SOURCE
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <time.h>

int main(int argc, char **argv) {
    long period = atol(argv[1]), n = atol(argv[2]), k;
    int cpu = atoi(argv[3]), fifo = atoi(argv[4]);
    long *late = malloc(sizeof(long) * n);
    struct timespec t0, dl, now;
    struct sched_param sp = {80};
    if (cpu >= 0) {
        cpu_set_t set; CPU_ZERO(&set); CPU_SET(cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set)) perror("affinity");
    }
    if (fifo && sched_setscheduler(0, SCHED_FIFO, &sp)) perror("SCHED_FIFO");
    if (mlockall(MCL_CURRENT | MCL_FUTURE)) perror("mlockall");
    for (k = 0; k < n; k++) late[k] = 0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 1; k <= n; k++) {
        long long ns = (long long)t0.tv_sec * 1000000000LL + t0.tv_nsec + (long long)k * period;
        dl.tv_sec = ns / 1000000000LL; dl.tv_nsec = ns % 1000000000LL;
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &dl, NULL);
        clock_gettime(CLOCK_MONOTONIC, &now);
        late[k - 1] = (long)(((long long)now.tv_sec * 1000000000LL + now.tv_nsec) - ns);
    }
    fwrite(late, sizeof(long), n, stdout);
    return 0;
}
"""


def measure(rate: float = 1000.0, duration: float = 30.0, fifo: bool = True) -> dict:
    """Wake-up lateness percentiles [us], overruns and stalls of the bare sleep loop."""
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        return {"skipped": "no C compiler"}
    period = round(1e9 / rate)
    n = int(round(duration * rate))
    cpu = bench_cpu()
    with tempfile.TemporaryDirectory() as tmp:
        src, exe = Path(tmp) / "lat.c", Path(tmp) / "lat"
        src.write_text(SOURCE)
        subprocess.run([cc, "-O2", "-o", str(exe), str(src)], check=True)
        before = cpu_times(cpu)
        p = subprocess.run([str(exe), str(period), str(n), str(-1 if cpu is None else cpu),
                            str(int(fifo))], capture_output=True, check=True)
        after = cpu_times(cpu)
    late = np.frombuffer(p.stdout, dtype=np.int64)
    over = int(np.count_nonzero(late >= period))
    res = {"rate_hz": rate, "duration_s": duration, "ticks": int(late.size),
           "lateness_us": percentiles_us(late), "overruns": over,
           "overruns_per_10k": round(1e4 * over / late.size, 3),
           "stalls": stalls(late, np.zeros_like(late), period),
           "notes": p.stderr.decode(errors="replace").strip() or (
               f"{'SCHED_FIFO 80' if fifo else 'SCHED_OTHER'}, mlockall, CPU {cpu}")}
    if before and after:
        res["cpu_times_s"] = {k: round(after[k] - before[k], 2)
                              for k in ("steal", "softirq", "irq", "idle")}
    return res


def main(argv: list[str] | None = None) -> int:
    """Print the bare loop's wake-up lateness."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--other", action="store_true", help="SCHED_OTHER instead of SCHED_FIFO")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = measure(a.rate, a.duration, not a.other)
    print(json.dumps(res, indent=1))
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
