"""The paper experiment: Table 3 reductions, Fig. 4 claims, the passive TF, the report.

Truth comes from outside the code under test: the paper's numbers (Table 3 and the text),
the analytic transfer function of the linear quarter car (checked itself against scipy's
state-space frequency response), and an independent linear simulation (scipy lsim).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from paper.experiment import (
    Options,
    SubRun,
    _config,
    _execute,
    absolute_check,
    plan,
    reductions,
    run_paper,
    step_check_column,
)
from paper.freq_response import measure_gain, passive_gains
from paper.report import PAPER_REDUCTIONS, PAPER_TABLE3, publish

P = {"ms": 317.5, "mu": 45.4, "ks": 20000.0, "ku": 192000.0, "c": 1600.0}


def _column(tmp_path: Path, road: str, duration: float) -> dict:
    """passive, SH-ADD and mixed offline with the idealised damper (the paper's simulation)."""
    col: dict = {road: {}}
    for ctl in ("passive", "sh-add", "mixed"):
        cfg = _config(road, ctl, "ideal", "ideal", duration, tmp_path / f"{road}_{ctl}")
        col[road][ctl] = _execute(SubRun("sim_ideal", road, ctl, cfg))
    return col


# ------------------------------------------------------------------- Table 3 reductions


def test_bump_order_and_reductions_match_paper(tmp_path):
    col = _column(tmp_path, "bump", 5.0)
    rms = {c: col["bump"][c]["metrics"]["body_acc_rms"] for c in col["bump"]}
    assert rms["mixed"] < rms["sh-add"] < rms["passive"]
    red = reductions(col)["bump"]
    for ctl in ("mixed", "sh-add"):
        paper = PAPER_REDUCTIONS["sim"]["bump"][ctl]["body_acc_rms"]
        assert red[ctl]["body_acc_rms"] == pytest.approx(paper, abs=3.0), ctl


@pytest.mark.slow
def test_class_c_order_and_reductions_match_paper(tmp_path):
    col = _column(tmp_path, "C", 60.0)
    rms = {c: col["C"][c]["metrics"]["body_acc_rms"] for c in col["C"]}
    assert rms["mixed"] < rms["sh-add"] < rms["passive"]
    red = reductions(col)["C"]
    for ctl in ("mixed", "sh-add"):
        paper = PAPER_REDUCTIONS["sim"]["C"][ctl]["body_acc_rms"]
        assert red[ctl]["body_acc_rms"] == pytest.approx(paper, abs=3.0), ctl


def test_paper_constants_agree_with_each_other():
    """The text's percentages are Table 3's rounded values (guards against a typo)."""
    for road, by_ctl in PAPER_REDUCTIONS["sim"].items():
        base = PAPER_TABLE3[road]["passive"][0]
        for ctl, vals in by_ctl.items():
            derived = 100.0 * (PAPER_TABLE3[road][ctl][0] - base) / base
            assert derived == pytest.approx(vals["body_acc_rms"], abs=0.01)


# ------------------------------------------------------------------------------ Fig. 4


def test_analytic_passive_gains_equal_state_space_response():
    ms, mu, ks, ku, c = P.values()  # states zs, zu, zs', zu'; input zr
    a = [[0, 0, 1, 0], [0, 0, 0, 1], [-ks / ms, ks / ms, -c / ms, c / ms],
         [ks / mu, -(ks + ku) / mu, c / mu, -c / mu]]
    b = [[0], [0], [0], [ku / mu]]
    f = np.array([0.5, 1.3, 4.0, 11.0, 20.0])
    outputs = {"body_acc": ([[-ks / ms, ks / ms, -c / ms, c / ms]], [[0]]),
               "tire_load": ([[0, ku, 0, 0]], [[-ku]]), "susp_defl": ([[1, -1, 0, 0]], [[0]])}
    ours = passive_gains(f)
    for key, (cm, d) in outputs.items():
        h = [(np.asarray(cm) @ np.linalg.solve(2j * np.pi * x * np.eye(4) - np.asarray(a),
                                               np.asarray(b)) + d)[0, 0] for x in f]
        np.testing.assert_allclose(ours[key], np.abs(h), rtol=1e-9)


@pytest.mark.parametrize("freq", [0.8, 3.0, 12.0])
def test_passive_fmu_gains_match_analytic(freq):
    measured = measure_gain("passive", freq)
    analytic = passive_gains(freq)
    for key, value in measured.items():
        assert value == pytest.approx(float(analytic[key][0]), rel=2e-3), key


def test_switching_law_gains_do_not_depend_on_amplitude():
    small = measure_gain("mixed", 5.0, amplitude=0.001)
    large = measure_gain("mixed", 5.0, amplitude=0.02)
    for key in small:
        assert small[key] == pytest.approx(large[key], rel=1e-6), key


@pytest.fixture(scope="module")
def body_gains():
    laws = ("passive", "wv", "wc", "mixed")
    return {f: {law: measure_gain(law, f, rate_hz=1000.0)["body_acc"] for law in laws}
            for f in (1.0, 5.0, 15.0)}


def test_fig4_wv_better_than_passive_at_low_frequency_only(body_gains):
    assert body_gains[1.0]["wv"] < 0.9 * body_gains[1.0]["passive"]
    assert body_gains[5.0]["wv"] > body_gains[5.0]["passive"]


def test_fig4_wc_better_than_passive_at_high_frequency(body_gains):
    assert body_gains[5.0]["wc"] < 0.9 * body_gains[5.0]["passive"]
    assert body_gains[15.0]["wc"] < 0.9 * body_gains[15.0]["passive"]
    assert body_gains[1.0]["wc"] > 0.95 * body_gains[1.0]["passive"]


def test_fig4_mixed_good_over_the_whole_band(body_gains):
    for f, g in body_gains.items():
        assert g["mixed"] < 0.9 * g["passive"], f
        # within 5 % of the better of its two parents
        assert g["mixed"] <= 1.05 * min(g["wv"], g["wc"]), f


# --------------------------------------------------------------- absolute passive values


@pytest.fixture(scope="module")
def absolute():
    return absolute_check(c_duration=20.0)


def test_linear_model_of_the_check_equals_the_fmu(tmp_path, absolute):
    """absolute_check's lsim model and the FMU give the same passive bump RMS values."""
    ab = absolute
    lsim = next(r for r in ab["bump"] if r["length_m"] == 5.0)["at_h_0.10"]
    cfg = _config("bump", "passive", "ideal", "ideal", 5.0, tmp_path / "p")
    res = _execute(SubRun("sim_ideal", "bump", "passive", cfg))
    # the plant integrates the road with its slope over the step (zr_rate), as lsim does
    fmu = res["metrics"]
    for key, value in lsim.items():
        assert value == pytest.approx(fmu[key], rel=5e-3), key


def test_no_single_bump_height_matches_the_paper_passive_row(absolute):
    h = next(r for r in absolute["bump"] if r["length_m"] == 5.0)["h_to_match_m"]
    assert h["sws_rms"] / h["body_acc_rms"] > 1.3
    assert h["tire_load_rms"] / h["body_acc_rms"] > 1.2


# -------------------------------------------------------------------------- plan, report


def test_plan_real_time_runs_are_capped_and_skippable(tmp_path):
    subs = plan(Options(out=tmp_path, rt_duration=3.0), mr=False)
    hil = [s for s in subs if s.column == "hil"]
    assert {(s.road, s.controller) for s in hil} == {(r, c) for r in ("bump", "C")
                                                     for c in ("passive", "sh-add", "mixed")}
    assert all(s.config.duration == 3.0 and not s.config.offline for s in hil)
    assert all(s.config.damper in ("ideal", "passive") for s in hil)
    assert not any(s.column.startswith("sim_mr") for s in subs)
    subs = plan(Options(out=tmp_path, skip_realtime=True), mr=True)
    assert not any(s.column == "hil" for s in subs)
    mr_hil = [s for s in plan(Options(out=tmp_path), mr=True) if s.column == "hil"]
    assert all(s.config.sensors == "estimated" for s in mr_hil)


def test_plan_repeats_the_mr_bump_at_the_step_check_rate(tmp_path):
    subs = plan(Options(out=tmp_path, skip_realtime=True), mr=True)
    check = [s for s in subs if s.column == step_check_column(10000.0)]
    assert {s.controller for s in check} == {"passive", "sh-add", "mixed"}
    assert all(s.road == "bump" and s.config.rate_hz == 10000.0 and s.config.offline
               and s.config.damper in ("mr", "passive") and s.config.sensors == "estimated"
               for s in check)
    for opts in (Options(out=tmp_path, mr_step_check_hz=None),
                 Options(out=tmp_path, mr_step_check_hz=1000.0)):  # the run's own rate
        assert not any(s.column.endswith("hz") for s in plan(opts, mr=True))
    assert not any(s.column.startswith("sim_mr") for s in plan(Options(out=tmp_path), mr=False))


@pytest.mark.slow
def test_experiment_writes_and_publishes_the_report(tmp_path):
    opts = Options(out=tmp_path / "run", c_duration=3.0, skip_realtime=True, skip_fig4=True,
                   skip_mr_rig=True, extra_seeds=(), flutter_rates=(1000.0,))
    results = run_paper(opts, say=lambda _m: None)
    saved = json.loads((tmp_path / "run" / "results.json").read_text())
    assert saved["runs"]["sim_ideal"]["bump"]["mixed"]["metrics"]["body_acc_rms"] == \
        pytest.approx(results["runs"]["sim_ideal"]["bump"]["mixed"]["metrics"]["body_acc_rms"])
    md = (tmp_path / "run" / "report.md").read_text()
    ours = results["runs"]["sim_ideal"]["bump"]["passive"]["metrics"]["body_acc_rms"]
    # ours beside the paper's, Table 3 layout
    assert f"| Passive damper | {ours:.4f} (1.21) |" in md
    assert "bump: RMS body acc within 1 % of 10 kHz's (the step converged) | yes |" in md
    docs = tmp_path / "docs"
    out = publish(tmp_path / "run", docs)
    text = out.read_text()
    links = [line.split("](")[1].rstrip(")") for line in text.splitlines()
             if line.startswith("![")]
    assert links and all((docs / link).is_file() for link in links)


@pytest.mark.slow
@pytest.mark.realtime
def test_hil_bump_keeps_the_order_and_agrees_with_simulation(tmp_path):
    """Real time over the bus (udp_multicast unless vcan0 exists), idealised damper.

    With the MR damper and estimated velocities mixed and SH-ADD differ by only ~0.5 % in
    simulation (SH-ADD ahead on the bump; see docs/paper-comparison.md), below the bench's
    timing noise; with the idealised damper they differ by ~1.6 %, so the order can be
    checked in real time.
    """
    from paper.experiment import sim_vs_hil

    damper, sensors = "ideal", "ideal"
    runs: dict = {"hil": {"bump": {}}, "sim": {"bump": {}}}
    for ctl in ("passive", "sh-add", "mixed"):
        for col, offline in (("sim", True), ("hil", False)):
            cfg = _config("bump", ctl, damper, sensors, 5.0, tmp_path / f"{col}_{ctl}",
                          offline=offline)
            runs[col]["bump"][ctl] = _execute(SubRun(col, "bump", ctl, cfg))
    # frames of another bench on the machine (udp_multicast shares port 43113); the passive
    # damper ignores commands, so only the controlled runs can be spoiled by them
    lost = {c: r["realtime"]["lost_command_frames"] for c, r in runs["hil"]["bump"].items()
            if c != "passive"}
    if any(lost.values()):
        pytest.skip(f"cross-talk on the bus: lost command frames {lost}")
    rms = {c: r["metrics"]["body_acc_rms"] for c, r in runs["hil"]["bump"].items()}
    assert rms["mixed"] < rms["sh-add"] < rms["passive"]
    errors = sim_vs_hil(runs, "sim")["bump"]
    for ctl, row in errors.items():
        assert abs(row["error_percent"]["body_acc_rms"]) < 5.0, ctl
