"""docs/benchmarks.md opens with what was measured and when; the log of the runs is
bench/results/run_log.md, not the page."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from bench import report  # noqa: E402

MACHINE = {"date_utc": "2026-12-15 04:42 UTC", "load_average": [0.1, 0.2, 0.3], "cpu": "A"}
RESULTS = {
    "machine": MACHINE, "command": "python -m bench.run_all",
    "fmu_cost": {"modes": {"mr": {"c_cpu_us": 0.5, "c_io_cpu_us": 0.6, "fmpy_us": 9.0,
                                  "fmpy_io_us": 12.0}}, "goal_met": True},
    "cli_startup": {"repeats": 3, "ratio": 1.1, "goal_ratio": 1.2, "goal_met": True,
                    "hil-run --help": {"median_s": 0.77, "all_s": [0.77, 0.8, 0.7]},
                    "python -m can.logger --help": {"median_s": 0.7, "all_s": [0.7] * 3}},
    "reruns": [{"parts": ["startup"], "command": "python -m bench.run_all --only startup "
                "--merge", "machine": {"date_utc": "2026-12-22 13:00 UTC", "cpu": "B",
                                       "load_average": [1.5, 1.0, 0.9]}}],
}


def test_the_page_opens_with_each_part_and_its_last_run(tmp_path):
    text = report.render(RESULTS, tmp_path)
    sections = [line for line in text.splitlines() if line.startswith("## ")]
    assert sections[:2] == ["## What was measured and when", "## Goals"]
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines()
            if line.startswith("| fmu ") or line.startswith("| startup ")}
    assert "2026-12-15 04:42 UTC" in rows["fmu"] and "| A |" in rows["fmu"]
    assert "2026-12-22 13:00 UTC" in rows["startup"] and "1.5 / 1.0 / 0.9" in rows["startup"]
    assert "| realtime " not in text  # a part without results is not listed
    assert "were run again" not in text
    assert "hil-run --help <= 1.2x python -m can.logger --help | ratio 1.100 | yes" in text


def test_the_run_log_lists_the_first_run_and_every_rerun():
    log = report.render_run_log(RESULTS)
    lines = [line for line in log.splitlines() if line.startswith("- ")]
    assert len(lines) == 2
    assert "2026-12-15 04:42 UTC" in lines[0] and "`python -m bench.run_all`" in lines[0]
    assert lines[1].startswith("- Parts startup were run again on 2026-12-22 13:00 UTC")
    assert "on another machine, CPU B" in lines[1]


def test_the_published_page_and_log_are_of_this_shape():
    page = (REPO / "docs" / "benchmarks.md").read_text()
    assert page.splitlines()[4] == "## What was measured and when"
    assert "were run again" not in page
    assert "were run again" in (REPO / "bench" / "results" / report.RUN_LOG_NAME).read_text()
