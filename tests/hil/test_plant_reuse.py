"""Plants reused between runs (a sweep worker's pool): a reset FMU gives the same run, to the
last bit, as a freshly instantiated one; an FMU whose reset fails is reopened instead."""

import sys
from pathlib import Path

import numpy as np
import pytest

import plant_fmu
from hil.config import RunConfig
from hil.plant.factory import opened_plant
from hil.plant.reuse import PlantPool, active_pool, reusing_plants
from hil.record.channels import load_channels
from hil.run import execute

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402

RUNS = {  # different roads, laws and start values, so a leftover state would show
    "iso": dict(road="iso8608", seed=3, speed=20.0, controller="skyhook"),
    "bump": dict(road="bump", controller="mixed", set_values={"c_max": 3000.0},
                 compare="passive-damper"),
}


def _run(folder: Path, fmi: int = 2, **options) -> tuple[dict, dict]:
    cfg = RunConfig(offline=True, duration=0.6, plots=False, quiet=True, out=folder,
                    fmi_version=fmi, **{"compare": None, **options})
    summary = execute(cfg, say=lambda _: None)
    return summary, load_channels(folder)


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_reset_plant_runs_bit_for_bit_like_a_fresh_one(tmp_path, fmi):
    fresh = {name: _run(tmp_path / f"fresh_{name}", fmi, **opts) for name, opts in RUNS.items()}
    pool = PlantPool()
    with reusing_plants(pool):
        reused = [(name, _run(tmp_path / f"pool_{i}", fmi, **RUNS[name]))
                  for i, name in enumerate(["iso", "bump", "iso"])]
    pool.close()
    for name, (summary, channels) in reused:
        assert summary["metrics"] == fresh[name][0]["metrics"]
        _same(channels, fresh[name][1])
    base_fresh = load_channels(tmp_path / "fresh_bump" / "baseline")
    _same(load_channels(tmp_path / "pool_1" / "baseline"), base_fresh)
    # one instance served the four plant openings (iso, bump's baseline and run, iso), one
    # more the three probes before the runs (hil.plant.probe)
    assert pool.counts() == {"opened": 2, "reused": 5, "discarded": 0}
    assert active_pool() is None


def test_an_fmu_that_cannot_reset_is_reopened(tmp_path):
    fmu = builders.build_me_quarter_car(tmp_path / "me")
    opts = dict(fmu=fmu, damper="passive", controller="passive")
    fresh, fresh_ch = _run(tmp_path / "fresh", **opts)
    pool = PlantPool()
    with reusing_plants(pool):
        runs = [_run(tmp_path / f"pool_{i}", **opts) for i in range(2)]
    for summary, channels in runs:
        assert summary["status"] == "completed"
        assert summary["metrics"] == fresh["metrics"]
        _same(channels, fresh_ch)
    # its fmi2Reset returns fmi2Error: each run (and its probe) opened its own instance,
    # freed at the end
    assert pool.counts() == {"opened": 4, "reused": 0, "discarded": 4}


def test_a_failed_run_does_not_hand_its_plant_back():
    pool = PlantPool()
    fmu = plant_fmu.fmu_path("quarter_car", 2)
    with (reusing_plants(pool), pytest.raises(RuntimeError),
          opened_plant(fmu) as (plant, _binding)):
        plant.initialize(0.0, {})
        raise RuntimeError("the run broke")
    with reusing_plants(pool), opened_plant(fmu) as (plant, _binding):
        plant.initialize(0.0, {})
    assert pool.counts() == {"opened": 2, "reused": 0, "discarded": 1}
    pool.close()
