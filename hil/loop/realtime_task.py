"""The task of one real-time tick, as the scheduler calls it: nothing in it allocates a
numpy array, formats text or touches a file (the progress line is
:class:`hil.loop.progress.ProgressLine`, the records are flushed by the tick's recorder)."""

from __future__ import annotations

from collections.abc import Callable

from can_protocol import BENCH_STATES
from hil.config import RunConfig
from hil.ecu_link.bus_link import BusLink
from hil.ecu_link.ecu_process import EcuSupervisor
from hil.loop.scheduler import RealtimeScheduler
from hil.loop.tick import PlantLoop

STATUS_PERIOD_S = 0.1  # the bench heartbeat (BenchStatus) [s]
#: A tick (late, or of the standstill) waits for the ECU at most this share of the watchdog
#: time: the ECU's watchdog runs on wall clock, and a bench that waited the whole of it, not
#: sending, would send the ECU into failsafe.
WAIT_SHARE_OF_WATCHDOG = 0.5


def heartbeat(link: BusLink, loop: PlantLoop, sched: RealtimeScheduler, state: str) -> None:
    """Send one BenchStatus with the measured overruns and the command frames refused so far
    (each saturated to the frame's range)."""
    rec = sched.record
    link.send_status({"bench_state": BENCH_STATES[state],
                      "sim_time": min(loop.last_t, 16777.0),
                      "overruns": min(rec.overruns if rec is not None else 0, 65535),
                      "cmd_e2e_errors": min(link.command_errors, 255)})


def make_task(loop: PlantLoop, link: BusLink, sched: RealtimeScheduler, config: RunConfig,
              h: float, ecus: EcuSupervisor, events: list[dict]) -> Callable[[int], None]:
    """The work of real-time tick k: catch up with a late ECU, the plant tick, the timed faults
    (ECU kill and restart) and the 10 Hz bench heartbeat."""
    status_every = max(1, round(STATUS_PERIOD_S / h))
    plan = config.faults
    kill_tick = None if plan.kill_ecu_at is None else round(plan.kill_ecu_at / h)
    restart_tick = (None if kill_tick is None or plan.restart_ecu_after is None
                    else kill_tick + round(plan.restart_ecu_after / h))
    period_ns = sched.period_ns
    # an ECU on its own period answers no frame in particular: nothing to wait for
    waits = config.ecu_period_s is None and config.catch_up in ("wait", "lockstep")
    every_tick = config.catch_up == "lockstep"
    lag = 0 if every_tick else config.catch_up_lag
    wait_s = WAIT_SHARE_OF_WATCHDOG * config.watchdog_s

    def task(k: int) -> None:
        if waits and (every_tick or sched.late_ns >= period_ns):
            link.wait_for_answer(wait_s, lag)
        loop.tick(k)
        if k == kill_tick:
            ecus.kill()
            events.append({"t": round(loop.last_t, 6), "fault": "ECU process killed"})
        elif k == restart_tick:
            proc = ecus.spawn()
            events.append({"t": round(loop.last_t, 6), "fault": "ECU process restarted",
                           "pid": proc.proc.pid})
        if k % status_every == 0:
            heartbeat(link, loop, sched, "running")

    return task
