"""``summary.json``: written whole and atomically, as JSON (numpy values as numbers)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from hil.errors import ConfigError

SUMMARY_NAME = "summary.json"


def json_default(obj: object) -> object:
    """``json.dumps(default=...)`` for numpy values and anything else (as text)."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def write_summary(folder: Path, summary: dict) -> Path:
    """Write ``summary`` to ``folder/summary.json`` atomically (a reader never sees half)."""
    tmp = Path(folder) / (SUMMARY_NAME + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2, default=json_default))
    path = Path(folder) / SUMMARY_NAME
    os.replace(tmp, path)
    return path


def set_phase(folder: Path, summary: dict, phase: str) -> None:
    """Enter ``phase`` (one of :data:`hil.record.verdict.PHASES`) and write the summary, so
    that the folder says where a run was if it is stopped or killed there."""
    summary["phase"] = phase
    write_summary(folder, summary)


def read_summary(folder: Path) -> dict:
    """``folder/summary.json``; ConfigError (one line) when it is missing or not a run's."""
    path = Path(folder) / SUMMARY_NAME
    try:
        summary = json.loads(path.read_text())
    except OSError:
        raise ConfigError(f"{folder} is not a run folder: no readable {SUMMARY_NAME}") from None
    except ValueError as exc:
        raise ConfigError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(summary, dict) or "status" not in summary:
        raise ConfigError(f"{path} has no status; is it a hil-run summary?")
    return summary
