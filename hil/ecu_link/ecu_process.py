"""Start the ECU (`ecu-run`) as its own process on the bench's bus, supervise it (kill and
restart for fault injection), and stop it cleanly."""

from __future__ import annotations

import json
import os
import selectors
import subprocess
import time
from collections.abc import Mapping
from pathlib import Path

from can_protocol.secoc import READABLE_KEY_OPTION
from hil.config import RunConfig
from hil.ecu_link.bus_choice import BusChoice
from hil.ecu_link.offline_ecu import vehicle_parameters
from hil.errors import EcuProcessError
from rt_process import child_setup, module_argv, stop_child

ECU_PRIORITY = 70  # SCHED_FIFO priority of a spawned ECU, below the bench's 80
#: Where the ECU of a real-time run comes from (``--ecu``), the default first: a process the
#: bench spawns, or one already on the bus.
ECU_MODES = ("spawn", "external")


class EcuProcess:
    """A spawned ``ecu-run`` process; its stdout and stderr go to ``log_path``."""

    def __init__(self, bus: BusChoice, *, controller: str, sensors: str, rate_hz: float,
                 log_path: Path, summary_path: Path,
                 extra_args: list[str] | None = None):
        self.summary_path = Path(summary_path)
        self.log_path = Path(log_path)
        cmd = [*module_argv("ecu.cli"), *bus.args(), "--controller", controller,
               "--sensors", sensors, "--rate", str(rate_hz), "--summary", str(summary_path)]
        cmd += extra_args or []
        self.cmd = cmd
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._log = open(self.log_path, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self._log, env=env,
                                     preexec_fn=child_setup)
        self._unread = b""  # stdout read past the ready line, logged at stop

    def wait_ready(self, timeout_s: float = 20.0) -> str:
        """Wait for the ECU's ready line; raise EcuProcessError with its log if it fails.

        stdout is read with ``os.read`` (no line buffer that ``select`` cannot see), so
        several lines arriving at once are all seen."""
        fd = self.proc.stdout.fileno()
        pending = b""
        deadline = time.monotonic() + timeout_s
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while time.monotonic() < deadline:
                if not sel.select(timeout=0.1):
                    if self.proc.poll() is not None:
                        break
                    continue
                chunk = os.read(fd, 65536)
                if not chunk:
                    break  # the ECU closed stdout: it ended
                pending += chunk
                *lines, pending = pending.split(b"\n")
                for i, raw in enumerate(lines):
                    line = raw.decode(errors="replace")
                    self._log.write(line + "\n")
                    if "ready" in line:
                        self._unread = b"\n".join([*lines[i + 1:], pending])
                        return line.strip()
        self._log.write(pending.decode(errors="replace"))
        self._log.flush()
        tail = self.log_path.read_text().strip().splitlines()[-3:]
        raise EcuProcessError(f"the ECU process did not come up within {timeout_s:g} s"
                              + (f": {' | '.join(tail)}" if tail else "")
                              + f" (full log: {self.log_path}; a slow machine may need "
                              "--ecu-start-timeout)")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self) -> None:
        """Kill the ECU at once (fault injection)."""
        if self.alive():
            self.proc.kill()

    def stop(self, timeout_s: float = 5.0) -> dict | None:
        """SIGTERM, wait, and return the ECU's summary (None if it wrote none)."""
        stop_child(self.proc, timeout_s)
        rest = self._unread + (self.proc.stdout.read() if self.proc.stdout else b"")
        if rest:
            self._log.write(rest.decode(errors="replace"))
        self._log.close()
        try:
            return json.loads(self.summary_path.read_text())
        except (OSError, ValueError):
            return None


class EcuSupervisor:
    """The spawned ECU process(es): start, kill and restart (fault injection), stop."""

    def __init__(self, config: RunConfig, choice: BusChoice, folder: Path, cpu: int | None,
                 fmu_params: Mapping[str, float] | None = None):
        self.config, self.choice, self.folder, self.cpu = config, choice, folder, cpu
        self.vehicle = vehicle_parameters(fmu_params or {})
        self.processes: list[EcuProcess] = []
        self.killed: list[EcuProcess] = []
        #: one line per ECU process that ended during the run without being killed by a fault
        self.unexpected_exits: list[str] = []

    def spawn(self) -> EcuProcess:
        """Start one more ECU process (not waiting for it)."""
        c = self.config
        n = len(self.processes)
        suffix = "" if n == 0 else f"-{n + 1}"
        args = ["--failsafe-current", str(c.failsafe_current),
                "--watchdog-ms", str(c.watchdog_s * 1e3)]
        args += [] if c.damper == "mr" else ["--no-mr-model"]
        args += ["--coefficients", str(c.coefficients)] if c.coefficients else []
        args += ["--dbc", str(c.dbc)] if c.dbc else []
        args += ["--secoc", str(c.secoc_key)] if c.secoc_key else []
        args += [READABLE_KEY_OPTION] if c.secoc_key and c.secoc_readable_key_ok else []
        args += ["--realtime", str(ECU_PRIORITY)] if c.realtime_setup else []
        if c.ecu_receive_spin_s is not None:
            args += ["--receive-spin-us", repr(c.ecu_receive_spin_s * 1e6)]
        if c.ecu_compute_delay_s:
            args += ["--compute-delay-ms", repr(c.ecu_compute_delay_s * 1e3)]
        if c.ecu_period_s:
            args += ["--period-ms", repr(c.ecu_period_s * 1e3)]
        for name, value in self.vehicle.items():  # the plant the ECU controls, --set included
            args += ["--vehicle", f"{name}={value!r}"]
        for name, value in c.law_options.items():
            args += ["--law-option", f"{name}={value!r}"]
        proc = EcuProcess(self.choice, controller=c.controller, sensors=c.sensors,
                          rate_hz=c.rate_hz, log_path=self.folder / f"ecu{suffix}.log",
                          summary_path=self.folder / f"ecu_summary{suffix}.json",
                          extra_args=args)
        if self.cpu is not None:
            try:
                os.sched_setaffinity(proc.proc.pid, {self.cpu})
            except OSError:
                pass
        self.processes.append(proc)
        return proc

    def kill(self) -> None:
        """Kill the newest ECU process (fault injection)."""
        if self.processes:
            self.processes[-1].kill()
            self.killed.append(self.processes[-1])

    def stop(self) -> list[dict | None]:
        """Stop every process still alive; their summaries (None for a killed one). A process
        that had ended by itself is noted in :attr:`unexpected_exits`."""
        for p in self.processes:
            if not p.alive() and p not in self.killed:
                self.unexpected_exits.append(f"ECU process {p.proc.pid} exited with code "
                                             f"{p.proc.returncode} during the run (see "
                                             f"{p.log_path.name})")
        return [p.stop() for p in self.processes]
