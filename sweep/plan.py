"""The runs of a sweep, each what ``hil-run --offline`` makes of the same options, checked
before the first one starts; each keyed by its options and the content of its files."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shlex
from collections.abc import Callable
from dataclasses import dataclass

from ecu.errors import EcuError
from hil.config import RunConfig
from hil.errors import HilError
from hil.kinds import CHOICES
from hil.run import plan_run
from sweep.assets import Asset, AssetReader, files_of
from sweep.errors import SweepFileError
from sweep.spec import RunPoint, SweepSpec

#: How a run point becomes the command-line options of ``hil-run`` and the RunConfig they
#: make (the CLI's own conversion, so that a sweep row is that command's run).
RunMaker = Callable[[RunPoint], tuple[list[str], RunConfig]]
#: RunConfig fields that do not change what a run computes (left out of its key).
NOT_IN_KEY = ("out", "quiet", "plots")


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its place in the grid, its key, its axes' values, the
    ``hil-run`` command that makes the same run, its config (the client's paths) and the
    digests of the files it reads (by RunConfig field)."""

    index: int
    key: str
    axes: dict
    command: str
    config: RunConfig
    files: dict


@dataclass(frozen=True)
class SweepPlan:
    """Every run of a sweep and the files they read (by digest)."""

    spec: SweepSpec
    runs: list[SweepRun]
    assets: dict[str, Asset]


def run_key(config: RunConfig, files: dict[str, str]) -> str:
    """16 hex digits that change with any option that changes the run, or a file's content."""
    fields = {k: v for k, v in dataclasses.asdict(config).items() if k not in NOT_IN_KEY}
    fields["road_options"] = {k: v for k, v in fields["road_options"].items()
                              if k != "csv_path"}
    for field in ("fmu", "mapping", "coefficients"):
        fields[field] = None
    fields["files"] = dict(sorted(files.items()))
    text = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _where(spec: SweepSpec, point: RunPoint) -> str:
    axes = ", ".join(f"{k}={v!r}" for k, v in point.axes.items())
    return f"{spec.path}: the run {axes or '(the only one)'}"


def plan_sweep(spec: SweepSpec, make_run: RunMaker) -> SweepPlan:
    """Every run of ``spec``, checked as ``hil-run`` checks a run before it starts (options,
    road, the plant with its start values, its roles, the law with its options; all but the
    options once per distinct run up to its seed and speed): SweepFileError on the first
    problem."""
    reader = AssetReader()
    runs: list[SweepRun] = []
    checked: set[str] = set()
    for index, point in enumerate(spec.points()):
        argv, config = make_run(point)
        paths = files_of(config)
        try:
            files = {field: reader.digest(field, path) for field, path in paths.items()}
            group = run_key(dataclasses.replace(config, seed=0, speed=1.0), files)
            if group not in checked:
                plan_run(config)
                checked.add(group)
            config.validate(CHOICES)
        except (HilError, EcuError) as exc:  # what hil-run would refuse before the run
            raise SweepFileError(f"{_where(spec, point)}: {exc}") from exc
        runs.append(SweepRun(index, run_key(config, files), dict(point.axes),
                             shlex.join(["hil-run", *argv]), config, files))
    return SweepPlan(spec, runs, reader.assets)
