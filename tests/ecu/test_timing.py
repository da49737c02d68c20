"""ECU timing: a compute delay holds each command, an own period runs the task on the ECU's
clock with the newest sample; the node (wall-clock logic, test clock) and the offline link
(simulated time) follow the same model (ecu/timing.py)."""

from __future__ import annotations

import pytest
from test_node import SAMPLE, rig  # noqa: F401 - the fixture

from ecu.factory import build_core
from ecu.timing import CommandQueue, EcuTiming, TaskClock
from hil.ecu_link.in_process import InProcessLink


def test_task_clock_counts_instants_from_the_index_and_skips_late_ones():
    clock = TaskClock(0.002, t0=10.0, phase=0.0005)
    assert clock.due(10.0004) is None
    assert clock.due(10.0005) == pytest.approx(10.0005)
    assert clock.due(10.0006) is None
    assert clock.due(10.0071) == pytest.approx(10.0065)  # 10.0025 and 10.0045 were skipped
    assert clock.skipped == 2
    assert clock.next_time() == pytest.approx(10.0085)


def test_command_queue_releases_in_order():
    q = CommandQueue()
    q.hold(1.0, "a")
    q.hold(2.0, "b")
    assert q.due(0.5) == [] and q.next_release() == 1.0
    assert q.due(2.0) == ["a", "b"] and len(q) == 0


@pytest.mark.parametrize("bad", [{"compute_delay": -1e-3}, {"period": 0.0},
                                 {"phase": float("nan")}])
def test_bad_timing_is_refused(bad):
    with pytest.raises(ValueError):
        EcuTiming(**bad)


def test_node_holds_each_command_for_the_compute_delay(rig):  # noqa: F811
    r = rig(timing=EcuTiming(compute_delay=0.0007))
    assert r.node.handle(r.sensors(), now=1.0) is None
    r.node.poll(1.0006)
    assert [d for d in r.received() if d.name == "CurrentCommand"] == []
    assert 0.0 < r.node.next_deadline(1.0006) <= 0.0001 + 1e-12
    r.node.poll(1.0007)
    got = [d for d in r.received() if d.name == "CurrentCommand"]
    assert len(got) == 1 and got[0].values["sensor_counter"] == 0


def test_node_with_its_own_period_answers_no_frame_but_its_task(rig):  # noqa: F811
    r = rig(timing=EcuTiming(period=0.002))
    r.node.poll(0.0)  # the ECU's clock starts: a task at 0 (no sample yet, nothing sent)
    sent = []
    for k in range(10):  # the bench sends every 1 ms; the task runs every 2 ms
        now = 0.0003 + k * 0.001
        assert r.node.handle(r.sensors(), now=now) is None
        r.node.poll(now + 0.0008)
        sent += [d for d in r.received() if d.name == "CurrentCommand"]
    assert len(sent) == 5  # tasks at 2, 4, 6, 8, 10 ms
    assert [d.values["sensor_counter"] for d in sent] == [1, 3, 5, 7, 9]  # the newest sample
    assert r.node.dt == 0.002  # the estimator steps by the ECU's own period


def core():
    return build_core("sh-add", "estimated", with_mr_model=False)


def samples(n: int) -> list[dict]:
    return [{k: v * (1 + 0.1 * i) for k, v in SAMPLE.items()} for i in range(n)]


def applied(link: InProcessLink, n: int, h: float) -> list[float]:
    """c_demand the plant applies at ticks 0..n-1 when sample i (time (i+1) h) is sent
    during tick i."""
    out = []
    data = samples(n + 1)
    link.start(data[0], 0.0)
    for k in range(n):
        out.append(link.command(k * h).c_demand)
        link.send(data[k + 1], (k + 1) * h)
    return out


def reference(n: int, dt: float) -> list[float]:
    c = core()
    return [c.step(s, dt).c_demand for s in samples(n + 1)]


def test_offline_link_applies_a_delayed_command_one_tick_later():
    h, n = 1e-3, 30
    ref = reference(n, h)
    assert applied(InProcessLink(core(), h, False), n, h) == ref[:n]
    late = applied(InProcessLink(core(), h, False, timing=EcuTiming(compute_delay=1.5e-3)),
                   n, h)
    # the outputs of time t leave at t - h (the bench's one-step lead) and the command
    # 1.5 h later, at t + h/2: the plant applies it from t + h, one tick later than at once
    assert late[1:] == ref[:n - 1]
    assert late[0] == 0.0  # nothing computed had reached the plant yet
    hidden = applied(InProcessLink(core(), h, False, timing=EcuTiming(compute_delay=0.5e-3)),
                     n, h)
    assert hidden == ref[:n]  # a delay below the lead costs no tick (as in real time)


def test_offline_link_with_an_own_period_steps_on_its_own_clock():
    h, n, period = 1e-3, 40, 2e-3
    link = InProcessLink(core(), h, False, timing=EcuTiming(period=period, phase=0.5 * h))
    got = applied(link, n, h)
    # tasks at (2j + 0.5) h, each on the newest sample (sample 2j + 1, sent during tick 2j)
    # with the estimator's dt = period; its command reaches the plant at tick 2j + 1
    c = core()
    data = samples(n + 1)
    tasks = [c.step(data[2 * j + 1], period).c_demand for j in range(n // 2)]
    assert got[1::2] == tasks
    assert got[2::2] == tasks[:-1]  # held for the next tick too
