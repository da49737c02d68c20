"""Render the benchmark results (a dict, as written by :mod:`bench.run_all`) to Markdown
and PNG figures (``docs/img/bench_lateness.png``, ``docs/img/bench_throughput.png``)."""

from __future__ import annotations

from pathlib import Path

FINDINGS = Path(__file__).with_name("findings.md")


def _fmt(v, fmt: str = "{:g}") -> str:
    """``v`` through ``fmt``; "-" for None, yes/no for booleans, ``str`` if ``fmt`` fails."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    try:
        return fmt.format(v)
    except (ValueError, TypeError):
        return str(v)


def _rate(hz: float | None) -> str:
    """A sustainable rate, or why there is none."""
    return "none (no rate met the limit)" if hz is None else f"{hz:g} Hz"


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table."""
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _quantiles(q: dict) -> str:
    """"p50 / p99 / p99.9 / max" of a percentile dict ("-" where one is missing)."""
    return (f"{_fmt(q.get('p50'))} / {_fmt(q.get('p99'))} / {_fmt(q.get('p999'))} / "
            f"{_fmt(q.get('max'))}")


def _p50_p99(q: dict) -> str:
    """"p50 / p99" of a percentile dict ("-" where one is missing)."""
    return f"{_fmt(q.get('p50'))} / {_fmt(q.get('p99'))}"


def _pyplot():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib  # lazy: matplotlib is slow to import and only the figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_lateness(rt: dict, path: Path) -> bool:
    """Lateness histograms per rate, without and with the CPU hog."""
    plt = _pyplot()
    runs = [r for r in rt.get("runs", []) if r.get("lateness_hist")]
    if not runs:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, hog in zip(axes, (False, True), strict=True):
        for r in (r for r in runs if r["cpu_hog"] == hog):
            h = r["lateness_hist"]
            edges, counts = h["edges_us"], h["counts"]
            total = max(1, sum(counts))
            ax.stairs([c / total for c in counts], edges,
                      label=f"{r['rate_hz'] / 1e3:g} kHz, {r.get('overrun_strategy') or 'queue'}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("tick lateness [us] (< 0.1 us in the first bin, > 100 ms in the last)")
        ax.set_title("with a CPU hog on the bench's CPU" if hog else "no extra load")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    axes[0].set_ylabel("share of ticks")
    fig.suptitle("hil-run tick lateness (start minus deadline)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_throughput(peers: dict, path: Path) -> bool:
    """Offline steps per second, one bar per runner."""
    plt = _pyplot()
    off = {k: v.get("steps_per_s") for k, v in (peers.get("offline") or {}).items()
           if v.get("steps_per_s")}
    if not off:
        return False
    fig, ax = plt.subplots(figsize=(9, 3.6))
    labels = list(off)
    vals = [off[k] for k in labels]
    colors = ["tab:red" if k.startswith("hil-run") else "tab:blue" for k in labels]
    ax.barh(labels, vals, color=colors)
    for i, v in enumerate(vals):
        ax.text(v, i, f" {v:,.0f}", va="center")
    ax.set_xlabel("steps per second (1 ms steps of the quarter-car FMU, MR damper)")
    ax.invert_yaxis()
    ax.set_xlim(0, max(vals) * 1.25)
    ax.set_title("offline throughput")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


#: The parts of the benchmarks (``python -m bench.run_all --only``), in their order: the key
#: of each one's results and what it measures.
PARTS = {
    "fmu": ("fmu_cost", "the plant FMU's step: C alone and through fmpy"),
    "breakdown": ("offline_breakdown", "the offline loop in one process, piece by piece"),
    "process": ("offline_process", "offline runs as whole processes, against fmpy.simulate_fmu"),
    "platform": ("platform_latency", "the machine's floor: a bare C sleep loop"),
    "realtime": ("realtime_quality", "real-time runs at each rate and overrun strategy"),
    "peers": ("peers", "hil-run against peer runners, real time and offline"),
    "bus": ("bus_latency", "CAN round trips and the cost of a wake-up"),
    "soak": ("soak", "a long real-time run: memory and lost frames"),
    "startup": ("cli_startup", "hil-run --help against python -m can.logger --help"),
}
#: Where ``python -m bench.run_all`` writes the log of the parts run again.
RUN_LOG_NAME = "run_log.md"


def render(res: dict, img_dir: Path, img_rel: str = "img") -> str:
    """The Markdown page for ``res``; figures go to ``img_dir``."""
    sections = (_title, _measured, _goals, _machine, _platform_floor,
                lambda r: _realtime_section(r, img_dir, img_rel),
                lambda r: _peers_section(r, img_dir, img_rel),
                _offline_breakdown, _offline_process, _bus_latency, _soak, _fmu_cost,
                _cli_startup, _findings)
    return "\n".join(line for build in sections for line in build(res)) + "\n"


def render_run_log(res: dict) -> str:
    """``bench/results/run_log.md``: the first run and every part run again since, each with
    its command, date and load."""
    m = res.get("machine", {})
    return "\n".join(
        ["# The benchmarks' run log", "",
         "What `python -m bench.run_all` ran for `docs/benchmarks.md`, oldest first "
         "(written by it; the results are in `latest.json`).", "",
         f"- All parts of that run were run on {m.get('date_utc', '?')} with "
         f"`{res.get('command', 'python -m bench.run_all')}` (load average "
         f"{' / '.join(map(str, m.get('load_average', [])))}, CPU {m.get('cpu', '?')})."]
        + _reruns(res)) + "\n"


def _title(res: dict) -> list[str]:
    """Title, and how the page was generated."""
    return ["# Benchmarks", "",
            f"Generated by `python -m bench.run_all` from `bench/results/latest.json` "
            f"(the log of its runs: `bench/results/{RUN_LOG_NAME}`). `python -m bench.run_all "
            "--quick` gives a short version; `--only PART --merge` runs some parts again. The "
            "scripts are in `bench/` (each runs alone, see `--help`).", ""]


def _last_run(res: dict, part: str) -> tuple[dict, str]:
    """The machine figures and command of the last run of ``part``."""
    for r in reversed(res.get("reruns", [])):
        if part in r["parts"]:
            return r["machine"], r["command"]
    return res.get("machine", {}), res.get("command", "python -m bench.run_all")


def _measured(res: dict) -> list[str]:
    """What was measured and when: each part with results, its last run, load and CPU."""
    rows = []
    for part, (key, what) in PARTS.items():
        if res.get(key) is None:
            continue
        m, command = _last_run(res, part)
        rows.append([part, what, _fmt(m.get("date_utc")),
                     " / ".join(map(str, m.get("load_average", []))), _fmt(m.get("cpu")),
                     f"`{command}`"])
    return ["## What was measured and when", ""] + _table(
        ["part", "what", "last run (UTC)", "load average", "CPU", "command"], rows) + [""]


def _machine(res: dict) -> list[str]:
    """The machine, its load, and the mode of the run."""
    m = res.get("machine", {})
    lines = ["## Machine", ""]
    lines += _table(["what", "value"], [
        ["cores", _fmt(m.get("cores"))], ["CPU", _fmt(m.get("cpu"))],
        ["kernel", _fmt(m.get("kernel"))], ["Python", _fmt(m.get("python"))],
        ["fmpy / python-can / numpy / libcosimpy",
         f"{m.get('fmpy')} / {m.get('python-can')} / {m.get('numpy')} / "
         f"{m.get('libcosimpy')}"],
        ["root (SCHED_FIFO allowed)", _fmt(m.get("root"))],
        ["sched_rt_runtime_us", _fmt(m.get("rt_runtime_us"))],
        ["load average (1/5/15 min) at start", " / ".join(map(str,
                                                             m.get("load_average", [])))],
        ["load average at end", " / ".join(map(str, res.get("load_average_end", [])))],
        ["hypervisor steal at start", _fmt(m.get("steal_percent"), "{:g} %")],
    ])
    return lines + ["", f"Mode: {res.get('mode', '?')}. {res.get('load_note', '')}".rstrip(),
                    ""]


def _reruns(res: dict) -> list[str]:
    """The parts that were run again later, with their command and load (the run log)."""
    lines = []
    cpu = res.get("machine", {}).get("cpu")
    for r in res.get("reruns", []):
        rm = r["machine"]
        other = (f"; on another machine, CPU {rm['cpu']}" if rm.get("cpu") and cpu
                 and rm["cpu"] != cpu else "")
        lines += [f"- Parts {', '.join(r['parts'])} were run again on {rm.get('date_utc')} with "
                  f"`{r['command']}` (load average {' / '.join(map(str, rm['load_average']))}"
                  f"{other})."]
    return lines


def _platform_floor(res: dict) -> list[str]:
    """The bare C sleep loop: the lateness floor of the machine itself."""
    plat = res.get("platform_latency")
    if not plat or "skipped" in plat:
        return []
    lat, st = plat["lateness_us"], plat.get("stalls") or {}
    ct = plat.get("cpu_times_s") or {}
    lines = ["## The machine's own floor: a bare C sleep loop", "",
             f"`bench/platform_latency.py`: C, `clock_nanosleep(TIMER_ABSTIME)` to deadlines "
             f"every {1e3 / plat['rate_hz']:g} ms for {_fmt(plat['duration_s'])} s, nothing "
             f"else in the loop ({plat.get('notes')}).", ""]
    lines += _table(["lateness p50/p99/p99.9/max [us]", "overruns /10k",
                     "gaps > 0.5 ms (count, longest, total)", "steal on that CPU [s]"],
                    [[f"{_fmt(lat['p50'])} / {_fmt(lat['p99'])} / {_fmt(lat['p999'])} / "
                      f"{_fmt(lat['max'])}", _fmt(plat["overruns_per_10k"]),
                      f"{st.get('gaps')}, {st.get('gap_max_ms')} ms, {st.get('gap_total_ms')} ms",
                      _fmt(ct.get("steal"))]])
    return lines + [""]


def _realtime_section(res: dict, img_dir: Path, img_rel: str) -> list[str]:
    """Real-time quality of hil-run per rate and load, its diagnosis and histograms."""
    rt = res.get("realtime_quality")
    if not rt:
        return []
    lines = ["## Real-time quality of `hil-run`", "",
             f"Each row is one `hil-run` of {_fmt(rt['runs'][0]['duration_s'])} s (ISO 8608 "
             f"class C road, {rt.get('damper')} damper, {rt.get('sensors')} sensors, ECU in "
             "its own process over UDP multicast on loopback, `--bitrate 1000000 "
             "--force-bus-load`). Lateness = tick start minus its deadline; an overrun is a "
             "tick that starts a whole period late; with `--overrun-strategy skip` each "
             "sampling instant dropped after a stall is one (the skipped column: how many, "
             "and the longest gap). ECU turnaround: inside the ECU, frame "
             "in to command out; bus round trip: sensor frame sent to command received, "
             "seen by the bench; command age: how old the command applied by a tick is. "
             "CPU: % of one core over the run.", ""]
    lines += _table(["rate", "CPU hog", "overrun strategy", "skipped (longest)",
                     "lateness p50/p99/p99.9/max [us]", "overruns /10k",
                     "floor: overruns /10k (before, after), p99 [us]",
                     "ECU CPU floor: overruns /10k (before, after)",
                     "steal on the bench CPU, run / floor [s]",
                     "failsafe ticks / ECU entries (of them held up, longest wait; bench silences)",
                     "exec p50/p99 [us]", "ECU turnaround p50/p99 [us]",
                     "bus round trip p50/p99 [us]", "cmd age p50/p99 [us]",
                     "CPU bench/ECU [%]", "load before", "status"],
                    [_realtime_row(r) for r in rt["runs"]])
    lines += ["", "Floor: a bare loop half as long as the run right before it and one right "
              "after it, in the same process at the same rate, CPU and priority, and at the "
              "same time one on the ECU's CPU at the ECU's priority (`hil-run --floor`; runs "
              "measured before commit e8a679c: one window, after the run, bench CPU only).",
              "",
              "Sustainable rate (the highest rate, under either overrun strategy, whose run "
              "reached its end with no failsafe tick, no ECU failsafe entry and at most the "
              "floor's overruns + 1 per 10,000 ticks; a run hil-run calls degraded for its "
              "overruns alone is judged by the floor): "
              f"**{_rate(rt.get('sustainable_rate_hz'))}** without extra load, "
              + (f"{_rate(rt.get('sustainable_rate_hz_hog'))} with the CPU hog"
                 if any(r["cpu_hog"] for r in rt["runs"]) else "no runs with the CPU hog")
              + f"{_by_strategy(rt)}.", ""]
    lines += _realtime_diagnostic(res.get("realtime_diagnostic"))
    if plot_lateness(rt, img_dir / "bench_lateness.png"):
        lines += [f"![lateness histograms]({img_rel}/bench_lateness.png)", ""]
    return lines


def _by_strategy(rt: dict) -> str:
    """The sustainable rate of each overrun strategy (without extra load), if several ran."""
    by = rt.get("sustainable_rate_hz_by_strategy") or {}
    if len(by) < 2:
        return ""
    return " (by overrun strategy: " + ", ".join(f"{s} {_rate(v)}" for s, v in by.items()) + ")"


def skip_text(r: dict) -> str:
    """The dropped sampling instants and the longest gap of a run's figures with
    ``--overrun-strategy skip``; "" for a queueing run."""
    if r.get("overrun_strategy") != "skip":
        return ""
    return f"{_fmt(r.get('skipped_instants'))} ({1e3 * (r.get('longest_skip_s') or 0):.1f} ms)"


def held_up_text(r: dict) -> str:
    """What explains a run's failsafe: the ECU's hold-ups (runs of sensor frames it read too
    late to answer; older results: the entries those caused), with the longest wait of a
    sensor frame in its socket, and the bench's silences of at least the watchdog time
    (``realtime.silences``); "" when there were none."""
    n = r.get("ecu_held_up") or r.get("ecu_failsafe_entries_held_up")
    parts = [f"ECU held up {n}x, {_fmt(r.get('ecu_held_up_max_ms'))} ms"] if n else []
    paused = r.get("ecu_not_run") or {}
    if paused.get("count"):
        parts.append(f"ECU not run {paused['count']}x, up to {_fmt(paused['max_ms'])} ms")
    silences = r.get("bench_silences") or {}
    if silences.get("count"):
        worst = max(silences.get("listed") or [{}], key=lambda g: g.get("ms", 0.0))
        parts.append(f"bench silent >= {_fmt(silences['threshold_ms'])} ms "
                     f"{silences['count']}x, longest {_fmt(silences['longest_ms'])} ms"
                     + (f" (its thread ran {_fmt(worst['ran_ms'])} ms of it)"
                        if "ran_ms" in worst else ""))
    steal = [f"{role} {f['steal']:g} s" for role, f in (r.get("platform_s") or {}).items()
             if f.get("steal")]
    if steal and parts:
        parts.append("steal " + ", ".join(steal))
    return "; ".join(parts)


def steal_text_of(r: dict) -> str:
    """What the hypervisor took from the bench's CPU [s] in the run and in its floor windows,
    ``run / floor`` (``-`` where not measured: floors before 2026-12-21 did not say)."""
    run = ((r.get("platform_s") or {}).get("bench") or {}).get("steal")
    return f"{_fmt(run)} / {_fmt((r.get('floor') or {}).get('steal_s'))}"


def _phases_text(floor: dict) -> str:
    """`` (before, after)`` overruns per 10,000 ticks of a floor, or nothing (one window)."""
    if "before" not in floor or "after" not in floor:
        return ""
    return (f" ({_fmt(floor['before'].get('overruns_per_10k'))}, "
            f"{_fmt(floor['after'].get('overruns_per_10k'))})")


def _realtime_row(r: dict) -> list[str]:
    """One row of the real-time quality table."""
    lat, ex = r.get("lateness_us") or {}, r.get("exec_us") or {}
    ta, bus = r.get("ecu_turnaround_us") or {}, r.get("bus_round_trip_us") or {}
    age, cpu = r.get("cmd_age_us") or {}, r.get("cpu_percent") or {}
    floor = r.get("floor") or {}
    floor_text = (f"{_fmt(floor.get('overruns_per_10k'))}{_phases_text(floor)}, "
                  f"{_fmt((floor.get('lateness_us') or {}).get('p99'))}" if floor else "-")
    ecu_floor = floor.get("ecu_cpu") or {}
    ecu_floor_text = (f"{_fmt(ecu_floor.get('overruns_per_10k'))}{_phases_text(ecu_floor)}"
                      if ecu_floor else "-")
    return [f"{r['rate_hz'] / 1e3:g} kHz", "yes" if r["cpu_hog"] else "no",
            r.get("overrun_strategy") or "queue", skip_text(r) or "-", _quantiles(lat),
            _fmt(r.get("overruns_per_10k")), floor_text, ecu_floor_text, steal_text_of(r),
            f"{_fmt(r.get('failsafe_ticks'))} / {_fmt(r.get('ecu_failsafe_entries'))}"
            + (f" ({held_up_text(r)})" if held_up_text(r) else ""),
            _p50_p99(ex), _p50_p99(ta),
            _p50_p99(bus), _p50_p99(age), f"{_fmt(cpu.get('bench'))} / {_fmt(cpu.get('ecu'))}",
            _fmt(r.get("load_before")),
            _fmt(r.get("status")) + (f" ({'; '.join(r['verdict_reasons'])})"
                                     if r.get("verdict_reasons") else "")]


def _realtime_diagnostic(diag: dict | None) -> list[str]:
    """Where the lateness tail comes from: stalls and steal during an idle run."""
    if not diag:
        return []
    d = diag["runs"][0]
    st, ct = d.get("stalls") or {}, d.get("bench_cpu_times_s") or {}
    return [f"Where the tail comes from: a further {_fmt(d['duration_s'])} s run at "
            f"{d['rate_hz'] / 1e3:g} kHz on an idle machine (`{diag.get('command')}`, "
            f"load {d.get('load_before')}) had {_fmt(d['overruns_per_10k'])} overruns per "
            f"10,000 ticks; the loop did not run at all for {st.get('gaps')} stretches "
            f"longer than 0.5 ms between ticks (longest {st.get('gap_max_ms')} ms, "
            f"{st.get('gap_total_ms')} ms in all), and {st.get('long_ticks')} ticks "
            f"took longer than 0.5 ms themselves (longest {st.get('long_tick_max_ms')} ms, "
            f"{st.get('long_tick_total_ms')} ms in all), against a task time p50 of "
            f"{d['exec_us']['p50']} us. The guest saw {ct.get('steal')} s of steal and "
            f"{ct.get('softirq')} s of softirq on the bench's CPU during the run.", ""]


def _peers_section(res: dict, img_dir: Path, img_rel: str) -> list[str]:
    """hil-run against peer runners: real time, offline throughput and its figure."""
    peers = res.get("peers")
    if not peers:
        return []
    lines = ["## Against peers", "",
             f"Same FMU (quarter car, FMI 2.0 CS, MR damper), same step "
             f"({1e3 / peers['rate_hz']:g} ms), {_fmt(peers['duration_s'])} s each, one after "
             "another, each in its own process.", "", "### Real time", ""]
    lines += _table(["runner", "lateness p50/p99/p99.9/max [us]", "overruns /10k",
                     "exec p50/p99 [us]", "load before"],
                    [_peer_realtime_row(label, r) for label, r in peers["realtime"].items()])
    lines += ["", "libcosim's lateness comes from the time stamps of its own trace log for "
              "each `fmi2DoStep` (1 us resolution), against deadlines placed so that its "
              "earliest step is on time (its reference time is not visible from outside), "
              "so it is if anything optimistic; the trace logging itself costs time.", "",
              "### Offline throughput", ""]
    lines += _table(["runner", "steps/s"],
                    [[label, _fmt(r.get("steps_per_s"), "{:,.0f}") if "skipped" not in r
                      else f"skipped: {r['skipped']}"]
                     for label, r in peers["offline"].items()])
    lines += [""] + [f"- {k}: **{v:g}**" for k, v in peers.get("ratios", {}).items()] + [""]
    if plot_throughput(peers, img_dir / "bench_throughput.png"):
        lines += [f"![offline throughput]({img_rel}/bench_throughput.png)", ""]
    return lines


def _peer_realtime_row(label: str, r: dict) -> list[str]:
    """One row of the peers' real-time table."""
    if "skipped" in r:
        return [label, f"skipped: {r['skipped']}", "-", "-", "-"]
    lat, ex = r.get("lateness_us") or {}, r.get("exec_us") or {}
    return [label, _quantiles(lat), _fmt(r.get("overruns_per_10k")),
            _p50_p99(ex) if ex else "-", _fmt(r.get("load_before"))]


def _offline_breakdown(res: dict) -> list[str]:
    """Time per step of each part of the offline closed loop."""
    bd = res.get("offline_breakdown")
    if not bd:
        return []
    lines = ["### Where the offline closed loop spends its time", "",
             f"Each part timed alone (`bench/offline_breakdown.py`, best of 3 blocks of "
             f"{bd['steps']} steps):", ""]
    lines += _table(["part", "us per 1 ms step"],
                    [[k, _fmt(v, "{:.2f}")] for k, v in bd.items() if k != "steps"])
    return lines + [""]


def _offline_process(res: dict) -> list[str]:
    """Whole-process wall times of the offline closed loop and of fmpy.simulate_fmu."""
    op = res.get("offline_process")
    if not op:
        return []
    lines = ["### Offline closed loop against simulate_fmu, whole processes", "",
             f"`bench/offline_process.py`: {_fmt(op['duration_s'])} s of simulated time at "
             f"1 ms, best of {op['repeats']} processes each, back to back (start-up, "
             "imports, FMU loading and the run folder included"
             + ("; every module compiled beforehand, as an installed package has it"
                if op.get("bytecode_cached") else "") + "):", ""]
    rows = [[label, _fmt(r["wall_s"], "{:.3f}"), _fmt(r.get("steps_per_s"), "{:,.0f}"),
             _fmt(r["load_before"])]
            for label, r in op.items() if isinstance(r, dict) and "wall_s" in r]
    lines += _table(["process", "wall [s]", "steps/s", "load before"], rows)
    ratio = _fmt(op["ratio simulate_fmu wall / ours"])
    met = "met" if op["goal_met"] else "not met"
    per_step = op.get("ours minus imports, per step [us]")
    return lines + ["", f"- simulate_fmu wall / ours: **{ratio}** (goal >= 1 {met})",
                    f"- ours minus the imports: {_fmt(per_step)} us per step", ""]


def _bus_latency(res: dict) -> list[str]:
    """Round trip of one sensor frame and the ECU's answer, per transport."""
    bus = res.get("bus_latency")
    if not bus:
        return []
    rows = []
    for r in bus.values():
        if "skipped" in r:
            rows.append(["-", f"skipped: {r['skipped']}", "-", "-", "-"])
            continue
        q = r["rtt_us"]
        rows.append([r["transport"], f"{_fmt(q['p50'])} / {_fmt(q['p99'])} / "
                                     f"{_fmt(q['p999'])} / {_fmt(q['max'])}",
                     f"{r['answered']} / {r['count']}", _fmt(r["lost"]),
                     f"{r['period_s'] * 1e3:g} ms"])
    lines = ["## Bus round trip (one sensor frame and its answer, the real ECU answering)", ""]
    lines += _table(["transport", "round trip p50/p99/p99.9/max [us]", "answered",
                     "lost", "period"], rows)
    return lines + ["", "User space to user space (`perf_counter`): two bus hops plus the "
                    "ECU's decode, estimation, control law, inverse model and encode. The guest "
                    "figures come from a software-emulated CPU (QEMU TCG, about 20 times slower "
                    "than this machine) and show that the path works on real SocketCAN, not its "
                    "speed.", ""] + _wakeup_cost(res)


def _wakeup_cost(res: dict) -> list[str]:
    """What one frame's ``sendto`` costs the sender, by what the receiver does."""
    w = res.get("wakeup_cost")
    if not w:
        return []
    what = {"none": "no receiver", "blocked": "a receiver blocked in select (the ECU's wait)",
            "polling": "a receiver polling without blocking"}
    rows = [[what[how], f"{_fmt(w[how]['p50'])} / {_fmt(w[how]['p90'])} / "
                        f"{_fmt(w[how]['p99'])}"] for how in what if how in w]
    lines = ["### What a frame costs its sender, by the receiver", "",
             f"`bench/wakeup_cost.py`: one {w['frame_bytes']}-byte datagram every "
             f"{_fmt(w['gap_us'])} us on the loopback group, {w['frames']} times, sender on CPU "
             f"{w['sender_cpu']} (SCHED_FIFO 80), the receiver a process on CPU "
             f"{w['receiver_cpu']} (SCHED_FIFO 70); the `sendto` call alone:", ""]
    lines += _table(["receiver", "sendto p50/p90/p99 [us]"], rows)
    return lines + ["", "The difference between the blocked and the polling receiver is "
                    "what waking a process on the other CPU costs the sender (on a VM an "
                    "inter-processor interrupt through the hypervisor). An ECU blocked in its "
                    "socket makes the bench pay it for every Sensors frame, so a real-time ECU "
                    "polls around the frame it expects (docs/hil.md, \"The ECU polls for the "
                    "frame it expects\").", ""]


def _soak(res: dict) -> list[str]:
    """The soak run: memory growth, frames lost, and its real-time summary."""
    soak = res.get("soak")
    if not soak:
        return []
    lines = [f"## Soak: {_fmt(soak['duration_s'])} s at {soak['rate_hz'] / 1e3:g} kHz", ""]
    lines += _table(["process", "RSS after start-up [MB]", "RSS at end [MB]", "growth [MB]",
                     "slope [MB/min]"],
                    [[name, _fmt(g["at_start_mb"]), _fmt(g["at_end_mb"]), _fmt(g["growth_mb"]),
                      _fmt(g["slope_mb_per_min"])]
                     for name, g in (soak.get("memory") or {}).items() if g])
    lines += ["", "The RSS at end is taken when the run's ticks end (the bench then writes "
              "`channels.mf4` from its in-memory rows); the bench's peak over its whole life: "
              f"{_fmt(soak.get('bench_peak_mb'))} MB.", ""]
    lines += _table(["frame", "sent", "received by the other side",
                     "refused before E2E (counted)", "missing", "E2E lost (counter gaps)",
                     "refused in all (each leaves a gap)"],
                    [[msg, _fmt(f["sent"]), _fmt(f["received"]),
                      _fmt(f.get("refused_before_e2e")), _fmt(f["missing"]),
                      _fmt(f["e2e_lost"]), _fmt(f.get("refused"))]
                     for msg, f in soak["frames"].items()])
    rt = soak.get("realtime") or {}
    lat = rt.get("lateness_us") or {}
    return lines + ["", f"Over the soak: {rt.get('ticks')} ticks, {rt.get('overruns')} "
                    f"overruns, lateness p99 {lat.get('p99')} us, max {lat.get('max')} us; "
                    f"status {soak.get('status')}.", ""]


def _fmu_cost(res: dict) -> list[str]:
    """Cost of one FMU step per damper model, in C and through fmpy."""
    fmu = res.get("fmu_cost")
    if not fmu:
        return []
    lines = ["## FMU cost per 1 ms step (10 RK4 sub-steps of 0.1 ms)", ""]
    lines += _table(["damper", "C doStep [us]", "C + set 3 / get 10 [us]", "fmpy doStep [us]",
                     "fmpy + set/get [us]"],
                    [[name, _fmt(v["c_cpu_us"], "{:.3f}"), _fmt(v["c_io_cpu_us"], "{:.3f}"),
                      _fmt(v["fmpy_us"], "{:.2f}"), _fmt(v["fmpy_io_us"], "{:.2f}")]
                     for name, v in fmu["modes"].items()])
    return lines + ["", "C: CPU time, best of 9 blocks (`bench/fmu_step_cost.py`); fmpy: wall "
                    "time through `FMU2Slave`, best of 5 blocks.", ""]


def _cli_startup(res: dict) -> list[str]:
    """hil-run --help against python-can's own, medians of alternating processes."""
    c = res.get("cli_startup")
    if not c:
        return []
    names = ("hil-run --help", "python -m can.logger --help")
    return ["## Start-up of the command line", ""] + _table(
        ["command", "median wall [s]", "all [s]"],
        [[f"`{n}`", _fmt(c[n]["median_s"], "{:.3f}"), ", ".join(f"{v:.3f}" for v in
                                                                c[n]["all_s"])]
         for n in names]) + [
        "", f"`bench/cli_startup.py`: {c['repeats']} processes of each, alternating, after one "
        "untimed run of each (bytecode compiled); both pay the same `import can`, and "
        f"hil-run loads its subcommands only when they run. Ratio {c['ratio']:.3f} (goal <= "
        f"{c['goal_ratio']:g}).", ""]


def _findings(res: dict) -> list[str]:
    """The hand-written findings (bench/findings.md), if present."""
    if not FINDINGS.exists():
        return []
    return [FINDINGS.read_text().rstrip(), ""]


def _goals(res: dict) -> list[str]:
    """The goals table: each goal, what was measured, and whether it was met."""
    rows = []
    rt = res.get("realtime_quality") or {}
    g = rt.get("goal_1k")
    if g:
        rows.append(["1 kHz: p99 lateness <= 100 us", f"{_fmt(g['p99_us'])} us",
                     _fmt(g["p99_met"])])
        rows.append(["1 kHz: overruns <= the floor's + 1 per 10,000 ticks, no failsafe",
                     f"{_fmt(g['overruns_per_10k'])} (floor "
                     f"{_fmt(g.get('floor_overruns_per_10k'))}"
                     + (f"; steal on the bench CPU, run / floor: {g['steal_run_floor']} s"
                        if g.get("steal_run_floor") else "")
                     + ")", _fmt(g["overruns_met"])])
    if rt:
        s = rt.get("sustainable_rate_hz")
        rows.append(["sustainable rate >= 5 kHz", _rate(s),
                     _fmt(s is not None and s >= 5000)])
    peers = res.get("peers")
    if peers:
        ratio = peers.get("ratios", {}).get("ours / fmpy.simulate_fmu (open loop)")
        rows.append(["offline closed loop >= fmpy.simulate_fmu open loop (steps/s)",
                     f"ratio {_fmt(ratio)}", _fmt(peers.get("goal_offline_met"))])
    op = res.get("offline_process")
    if op:
        rows.append(["offline closed loop >= fmpy.simulate_fmu, whole processes",
                     f"ratio {_fmt(op['ratio simulate_fmu wall / ours'])}",
                     _fmt(op["goal_met"])])
    soak = res.get("soak")
    if soak:
        mem = soak.get("memory") or {}
        txt = ", ".join(f"{k} {v['growth_mb']} MB" for k, v in mem.items() if v)
        rows.append(["soak: memory growth < 10 MB", txt or "-", _fmt(soak.get("goal_memory_met"))])
        rows.append(["soak: no frame lost", "see the soak table",
                     _fmt(soak.get("goal_frames_met"))])
    fmu = res.get("fmu_cost")
    if fmu:
        rows.append(["FMU: <= 2 us per 1 ms step in C (MR)",
                     f"{fmu['modes']['mr']['c_cpu_us']:.3f} us", _fmt(fmu.get("goal_met"))])
    c = res.get("cli_startup")
    if c:
        rows.append([f"hil-run --help <= {c['goal_ratio']:g}x python -m can.logger --help",
                     f"ratio {c['ratio']:.3f}", _fmt(c["goal_met"])])
    if not rows:
        return []
    return ["## Goals", ""] + _table(["goal", "measured", "met"], rows) + [""]
