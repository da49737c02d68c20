"""The real-time task does only the tick: a real 2 s run with its ECU process over UDP
multicast, every call made inside the task recorded by a profiler hook; and a clean run starts
and ends without a failsafe on either side."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hil.record.channels import load_channels

REPO = Path(__file__).resolve().parents[2]

#: Run hil-run in this process with the task wrapped: sys.setprofile sees every Python and C
#: call the task makes (only in the real-time thread; the progress thread is not traced).
INSTRUMENTED_RUN = textwrap.dedent("""
    import json, sys
    import hil.loop.realtime as realtime
    from hil.cli import main

    TEXT = {"format", "__format__", "print", "write", "writelines", "join", "flush",
            "strftime", "dumps"}
    seen = set()

    # python-can's recv asks logging whether level 9 is on (it is not): only a record that
    # is made and handled formats text
    LOGGING_WORK = {"_log", "makeRecord", "handle", "emit", "format"}

    def profile(frame, event, arg):
        if event == "call":
            module = frame.f_globals.get("__name__", "")
            name = frame.f_code.co_name
            if (module.split(".")[0] == "numpy" or module.startswith("can.io")
                    or (module == "logging" and name in LOGGING_WORK)):
                seen.add(f"{module}.{name}")
        elif event == "c_call":
            name = getattr(arg, "__name__", "?")
            owner = type(getattr(arg, "__self__", None)).__module__ or ""
            module = getattr(arg, "__module__", None) or owner
            if module.split(".")[0] == "numpy" or owner.split(".")[0] == "numpy":
                seen.add(f"numpy: {name}")
            elif name in TEXT:
                seen.add(f"text: {name}")

    make_task = realtime.make_task

    def traced_task(*args, **kwargs):
        task = make_task(*args, **kwargs)

        def traced(k):
            sys.setprofile(profile)
            try:
                return task(k)
            finally:
                sys.setprofile(None)
        return traced

    realtime.make_task = traced_task
    rc = main(sys.argv[1:])
    print("@@" + json.dumps({"rc": rc, "seen": sorted(seen)}))
""")


def _instrumented_run(out):
    """One instrumented 2 s run into ``out``: (what the task called that it must not, the
    summary)."""
    res = subprocess.run([sys.executable, "-c", INSTRUMENTED_RUN, "--road", "bump",
                          "--duration", "2", "--compare", "none", "--no-plots", "--out",
                          str(out)], capture_output=True, text=True, timeout=120, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("@@"))
    return json.loads(line[2:])["seen"], json.loads((out / "summary.json").read_text())


@pytest.mark.realtime
def test_the_task_allocates_no_array_formats_no_text_and_starts_clean(tmp_path):
    # every run must call nothing forbidden; a pause of this shared VM longer than the 20 ms
    # watchdog trips one side's watchdog whatever the bench does (the bench's on simulated
    # time, the ECU's on wall clock), so up to 3 runs for one without such a pause
    for attempt in range(3):
        out = tmp_path / f"run{attempt}"
        seen, s = _instrumented_run(out)
        assert seen == [], seen
        assert s["realtime"]["ticks"] == 2000
        ecu = json.loads((out / "ecu_summary.json").read_text())
        if s["can"]["watchdog_trips"] == 0 and ecu["failsafe_entries"] == 0:
            break
    # a clean start and end: no failsafe on the bench's side, none on the ECU's
    assert s["can"]["failsafe_ticks"] == 0 and s["can"]["watchdog_trips"] == 0, s["verdict"]
    assert ecu["failsafe_entries"] == 0 and ecu["state"] == "normal"
    # the records written in the idle time are complete
    assert load_channels(out)["t"].size == 2000
    assert len((out / "candump.log").read_text().splitlines()) == s["can"]["trace_frames"]
