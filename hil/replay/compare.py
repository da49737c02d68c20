"""A replay's answers against the recorded ones, frame by frame, and its verdict.

- ``identical``: every Sensors frame has the same answer (or the same lack of one), every
  signal of it equal as sent on the bus;
- ``within tolerance``: the same frames are answered, and each difference is within the
  tolerance given for its signal (``current`` [A], ``c_demand`` [N s/m]; the ECU state and
  the sensors flag must be equal);
- ``different``: anything else. Exit code 0, 0 and 1.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from hil.errors import ConfigError
from hil.record.summary import json_default
from hil.replay.answers import COMMAND_SIGNALS, Answers

VERDICTS = ("identical", "within tolerance", "different")
#: Signals a tolerance may be given for, with units.
TOLERANT_SIGNALS = {"current": "A", "c_demand": "N.s/m"}
REPORT_NAME, TABLE_NAME = "replay.json", "replay.csv"


def check_tolerances(tolerances: Mapping[str, float]) -> dict[str, float]:
    """The tolerances, checked: known signals, finite and >= 0 (ConfigError otherwise)."""
    out = {}
    for name, value in tolerances.items():
        if name not in TOLERANT_SIGNALS:
            raise ConfigError(f"--tolerance for '{name}': choose one of "
                              f"{', '.join(TOLERANT_SIGNALS)}")
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"--tolerance {name}={value}: give a finite value >= 0")
        out[name] = float(value)
    return out


def _differences(rec: dict | None, rep: dict | None) -> dict[str, float]:
    """Signal -> |difference| (inf where one side has no answer or a state differs)."""
    if rec is None and rep is None:
        return {}
    if rec is None or rep is None:
        return {"answer": math.inf}
    out = {}
    for name in COMMAND_SIGNALS:
        d = abs(float(rec[name]) - float(rep[name]))
        if d > 0:
            out[name] = d if name in TOLERANT_SIGNALS else math.inf
    return out


def _entry(i: int, recorded: Answers, replayed: Answers, diffs: dict,
           times: Sequence[float]) -> dict:
    return {"sensor_frame": i, "t_s": round(times[i], 6),
            "sensor_counter": recorded.sensor_counters[i], "recorded": recorded.answers[i],
            "replayed": replayed.answers[i],
            "differs_in": sorted(diffs)}


def compare(recorded: Answers, replayed: Answers, tolerances: Mapping[str, float],
            times: Sequence[float] | None = None) -> dict:
    """The report of a replay (JSON-ready); ``verdict`` is one of :data:`VERDICTS`.
    ``times`` [s] places each Sensors frame (default: since the first one, in the trace)."""
    n = len(recorded.answers)
    times = _times(recorded, times)
    if len(replayed.answers) != n:
        raise ConfigError(f"the replay fed {len(replayed.answers)} Sensors frames, the record "
                          f"has {n}: the pairing cannot compare them")
    largest = {name: {"value": 0.0, "sensor_frame": None, "t_s": None}
               for name in TOLERANT_SIGNALS}
    first = beyond = None
    counts = {"missing_in_replay": 0, "extra_in_replay": 0, "differing": 0}
    for i in range(n):
        diffs = _differences(recorded.answers[i], replayed.answers[i])
        if not diffs:
            continue
        counts["differing"] += 1
        if "answer" in diffs:
            key = "missing_in_replay" if replayed.answers[i] is None else "extra_in_replay"
            counts[key] += 1
        for name in TOLERANT_SIGNALS:
            if name in diffs and diffs[name] > largest[name]["value"]:
                largest[name] = {"value": diffs[name], "sensor_frame": i,
                                 "t_s": round(times[i], 6)}
        first = first or _entry(i, recorded, replayed, diffs, times)
        if beyond is None and any(d > tolerances.get(k, 0.0) for k, d in diffs.items()):
            beyond = _entry(i, recorded, replayed, diffs, times)
    verdict = ("identical" if first is None else
               "within tolerance" if beyond is None else "different")
    return {"verdict": verdict, "sensor_frames": n,
            "answered": {"recorded": sum(a is not None for a in recorded.answers),
                         "replayed": sum(a is not None for a in replayed.answers)},
            **counts, "largest_difference": largest, "tolerances": dict(tolerances),
            "first_mismatch": first, "first_beyond_tolerance": beyond,
            "failsafe_commands": {"recorded": recorded.failsafe_commands,
                                  "replayed": replayed.failsafe_commands},
            "unpaired_commands": {"recorded": recorded.unpaired_commands,
                                  "replayed": replayed.unpaired_commands}}


def _times(recorded: Answers, times: Sequence[float] | None) -> list[float]:
    if times is not None:
        return list(times)
    t0 = recorded.sensor_times[0] if recorded.sensor_times else 0.0
    return [t - t0 for t in recorded.sensor_times]


def exit_code(report: Mapping) -> int:
    """0 for identical or within tolerance, 1 for different."""
    return 1 if report["verdict"] == "different" else 0


def write_report(folder: Path, report: Mapping, recorded: Answers, replayed: Answers,
                 times: Sequence[float] | None = None) -> Path:
    """``replay.json`` (the report) and ``replay.csv`` (every Sensors frame, both answers)
    into ``folder``; return the JSON path."""
    times = _times(recorded, times)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / REPORT_NAME
    path.write_text(json.dumps(report, indent=2, default=json_default) + "\n")
    with open(folder / TABLE_NAME, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["sensor_frame", "t [s]", "sensor_counter",
                    *[f"{side} {name}" for name in COMMAND_SIGNALS
                      for side in ("recorded", "replayed")]])
        for i, (rec, rep) in enumerate(zip(recorded.answers, replayed.answers, strict=True)):
            w.writerow([i, f"{times[i]:.6f}", recorded.sensor_counters[i],
                        *[("" if a is None else f"{a[name]:.6g}") for name in COMMAND_SIGNALS
                          for a in (rec, rep)]])
    return path
