"""Control laws against hand-worked cases at their switching boundaries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import optimize

from ecu.errors import ParameterError, UnknownLawError
from ecu.laws import (
    LAW_NAMES,
    SIGNAL_NAMES,
    ControlLaw,
    body_acc_invariant_frequencies,
    first_invariant_frequency,
    make_law,
)
from ecu.params import SuspensionParams

P = SuspensionParams()
CMIN, CMAX = P.c_min, P.c_max


def sig(vs=0.0, vu=0.0, vr=None, x=0.0, acc=0.0, wacc=0.0) -> dict[str, float]:
    """Signals; defl_vel defaults to the consistent vs - vu."""
    return {
        "body_vel": vs,
        "wheel_vel": vu,
        "defl_vel": vs - vu if vr is None else vr,
        "susp_defl": x,
        "body_acc": acc,
        "wheel_acc": wacc,
    }


def test_names_and_factory():
    assert set(LAW_NAMES) == {
        "passive",
        "skyhook",
        "groundhook",
        "hybrid",
        "add",
        "sh-add",
        "wv",
        "wc",
        "mixed",
    }
    for name in LAW_NAMES:
        law = make_law(name, P)
        assert isinstance(law, ControlLaw)
        assert law.name == name
        assert law.needs <= SIGNAL_NAMES
        assert law.__doc__ and "c" in law.__doc__  # the switching rule is documented


def test_unknown_name_lists_valid_names():
    with pytest.raises(UnknownLawError) as info:
        make_law("sky-hook", P)
    for name in LAW_NAMES:
        assert name in str(info.value)
    assert isinstance(info.value, ValueError)


def test_bad_option_is_a_parameter_error():
    with pytest.raises(ParameterError):
        make_law("wv", P, alpha=3.0)
    with pytest.raises(ParameterError):
        make_law("skyhook", P, mode="fuzzy")
    with pytest.raises(ParameterError):
        make_law("hybrid", P, weight=1.5)
    with pytest.raises(ParameterError):
        make_law("sh-add", P, alpha=-1.0)


def test_passive():
    law = make_law("passive", P)
    assert law.demand(sig(0.3, -0.2, x=0.01, acc=5.0)) == 1600.0
    assert law.fixed_current is None
    assert make_law("passive", P, c=2000.0).demand(sig()) == 2000.0
    with pytest.raises(ParameterError):
        make_law("passive", P, c=1000.0)
    fixed = make_law("passive", P, current=1.25)
    assert fixed.fixed_current == 1.25
    with pytest.raises(ParameterError):
        make_law("passive", P, current=4.0)


def test_skyhook_on_off():
    law = make_law("skyhook", P)
    assert law.demand(sig(0.1, -0.1)) == CMAX  # zs'(zs'-zu') = 0.02 > 0
    assert law.demand(sig(0.1, 0.3)) == CMIN  # 0.1 * -0.2 < 0
    assert law.demand(sig(-0.1, 0.1)) == CMAX  # -0.1 * -0.2 > 0
    assert law.demand(sig(0.0, -0.2)) == CMIN  # boundary: product 0
    assert law.demand(sig(0.2, 0.2)) == CMIN  # boundary: zs' = zu'


def test_skyhook_continuous():
    law = make_law("skyhook", P, mode="continuous", c_sky=3000.0)
    assert law.demand(sig(0.1, -0.1)) == pytest.approx(1500.0)  # 3000 * 0.1 / 0.2
    assert law.demand(sig(0.01, -0.19)) == CMIN  # 150 -> clipped up
    assert law.demand(sig(0.2, 0.1)) == CMAX  # 6000 -> clipped down
    assert law.demand(sig(0.1, 0.3)) == CMIN  # off


def test_groundhook():
    law = make_law("groundhook", P)
    assert law.demand(sig(0.1, -0.1)) == CMAX  # -zu'(zs'-zu') = 0.02 > 0
    assert law.demand(sig(0.3, 0.1)) == CMIN  # -0.1 * 0.2 < 0
    assert law.demand(sig(0.1, 0.0)) == CMIN  # boundary
    cont = make_law("groundhook", P, mode="continuous", c_gnd=3000.0)
    assert cont.demand(sig(0.1, -0.1)) == pytest.approx(1500.0)


def test_hybrid():
    law = make_law("hybrid", P, weight=0.5)
    half = CMIN + 0.5 * (CMAX - CMIN)
    assert law.demand(sig(0.1, -0.1)) == CMAX  # sky and ground on
    assert law.demand(sig(0.3, 0.1)) == pytest.approx(half)  # sky only
    assert law.demand(sig(-0.1, -0.3)) == pytest.approx(half)  # ground only
    assert law.demand(sig(0.1, 0.1)) == CMIN  # zs' = zu': neither
    cont = make_law("hybrid", P, weight=0.5, mode="continuous", gain=3000.0)
    assert cont.demand(sig(0.3, 0.1)) == pytest.approx(3000.0 * 0.5 * 0.3 / 0.2)
    assert cont.demand(sig(0.1, 0.1)) == CMIN


@given(st.floats(-1, 1), st.floats(-1, 1))
def test_hybrid_extremes_are_skyhook_and_groundhook(vs, vu):
    s = sig(vs, vu)
    for mode in ("on-off", "continuous"):
        sky = make_law("skyhook", P, mode=mode)
        gnd = make_law("groundhook", P, mode=mode)
        h1 = make_law("hybrid", P, weight=1.0, mode=mode)
        h0 = make_law("hybrid", P, weight=0.0, mode=mode)
        assert h1.demand(s) == pytest.approx(sky.demand(s))
        assert h0.demand(s) == pytest.approx(gnd.demand(s))


def test_add():
    law = make_law("add", P)
    assert law.demand(sig(0.0, -0.2, acc=1.0)) == CMAX  # zs''(zs'-zu') > 0
    assert law.demand(sig(0.0, -0.2, acc=-1.0)) == CMIN
    assert law.demand(sig(0.0, -0.2, acc=0.0)) == CMIN  # boundary
    assert law.demand(sig(0.1, 0.1, acc=3.0)) == CMIN  # zs' = zu'


def test_sh_add_switches_between_sky_hook_and_add():
    law = make_law("sh-add", P, alpha=4.0)
    # |zs''| < alpha |zs'|: sky-hook decides (ADD would say the opposite)
    assert law.demand(sig(0.5, 0.4, acc=-1.0)) == CMAX  # SH on, ADD off
    assert law.demand(sig(-0.5, -0.6, acc=1.0)) == CMIN  # SH off, ADD on
    # |zs''| > alpha |zs'|: ADD decides
    assert law.demand(sig(0.5, 0.4, acc=-3.0)) == CMIN  # SH on, ADD off
    assert law.demand(sig(-0.5, -0.6, acc=3.0)) == CMAX  # SH off, ADD on
    # boundary zs''^2 = alpha^2 zs'^2 (exact in binary: 4 = 16 * 0.25) belongs to sky-hook
    assert law.demand(sig(0.5, 0.375, acc=-2.0)) == CMAX
    assert law.demand(sig(0.5, 0.375, acc=np.nextafter(-2.0, -3.0))) == CMIN


def test_sh_add_default_alpha_is_the_first_invariant_point():
    law = make_law("sh-add", P)
    assert law.alpha == first_invariant_frequency(P)
    # the paper's value for Table 2: 1.62 Hz
    assert law.alpha / (2 * math.pi) == pytest.approx(1.62, abs=0.01)
    stiffer = P.replace(ks=30000.0)
    assert make_law("sh-add", stiffer).alpha == first_invariant_frequency(stiffer) != law.alpha


def _body_acc_gain(p: SuspensionParams, c: float, w: np.ndarray) -> np.ndarray:
    """|zs''/zr| from a state-space model built from the equations of motion."""
    # x = [zs, zu, zs', zu'], input zr
    a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-p.ks / p.ms, p.ks / p.ms, -c / p.ms, c / p.ms],
            [p.ks / p.mu, -(p.ks + p.ku) / p.mu, c / p.mu, -c / p.mu],
        ]
    )
    b = np.array([[0], [0], [0], [p.ku / p.mu]])
    cc = a[2:3, :]  # body acceleration row
    h = [(cc @ np.linalg.solve(1j * wk * np.eye(4) - a, b))[0, 0] for wk in w]
    return np.abs(np.array(h))


@pytest.mark.parametrize("p", [P, SuspensionParams(ms=250.0, ks=16000.0, ku=180000.0, mu=38.0)])
def test_invariant_point_independent_numerical_check(p):
    """Curves for several passive c cross at the derived frequency."""
    alpha = first_invariant_frequency(p)
    cs = [400.0, 1200.0, 1600.0, 3500.0, 6000.0]
    for c1, c2 in zip(cs[:-1], cs[1:], strict=True):

        def diff(w, c1=c1, c2=c2):
            g = _body_acc_gain(p, c1, np.array([w])) / _body_acc_gain(p, c2, np.array([w]))
            return math.log(g[0])

        cross = optimize.brentq(diff, 0.5 * alpha, 2.0 * alpha, xtol=1e-12)
        assert cross == pytest.approx(alpha, rel=1e-7)
    # all invariant points: the gains of every c agree there
    for w in body_acc_invariant_frequencies(p):
        gains = [_body_acc_gain(p, c, np.array([w]))[0] for c in cs]
        assert max(gains) == pytest.approx(min(gains), rel=1e-7)


def test_wv_boundaries():
    law = make_law("wv", P)
    assert law.demand(sig(0.1, -0.1)) == CMAX
    assert law.demand(sig(0.1, 0.3)) == CMIN
    assert law.demand(sig(0.0, -0.2)) == CMAX  # eq. 3.2: ">= 0" gives c_max
    assert law.demand(sig(0.2, 0.2)) == CMAX


@given(st.floats(-2, 2), st.floats(-2, 2))
def test_wv_is_on_off_skyhook_off_the_boundary(vs, vu):
    s = sig(vs, vu)
    if vs * (vs - vu) != 0.0:
        assert make_law("wv", P).demand(s) == make_law("skyhook", P).demand(s)


def test_wc_hand_cases():
    law = make_law("wc", P)  # ks = 20000
    assert law.demand(sig(vr=0.1, x=0.01)) == CMIN  # same sign
    assert law.demand(sig(vr=-0.1, x=0.01)) == pytest.approx(2000.0)  # 200 / 0.1
    assert law.demand(sig(vr=0.1, x=-0.01)) == pytest.approx(2000.0)
    assert law.demand(sig(vr=-0.05, x=0.01)) == CMAX  # 4000
    assert law.demand(sig(vr=-0.1, x=0.001)) == CMIN  # 200
    assert law.demand(sig(vr=0.1, x=0.0)) == CMIN  # r = 0


def test_wc_degenerate_equal_velocities():
    law = make_law("wc", P)
    assert law.demand(sig(vr=0.0, x=0.01)) == CMAX  # r -> +inf
    assert law.demand(sig(vr=0.0, x=-0.01)) == CMAX
    assert law.demand(sig(vr=0.0, x=0.0)) == CMIN  # 0/0
    assert law.demand(sig(vr=-0.0, x=1e-300)) == CMAX
    # continuity on the unsaturated side as zs' - zu' -> 0
    assert law.demand(sig(vr=-1e-12, x=0.01)) == CMAX
    assert law.demand(sig(vr=5e-324, x=-1e-3)) == CMAX  # no overflow, no division by zero


def test_wc_saturation_boundaries_are_continuous():
    law = make_law("wc", P)
    x = 0.01
    v_lo = -P.ks * x / CMIN  # r = c_min here
    v_hi = -P.ks * x / CMAX  # r = c_max here
    for v in (v_lo, np.nextafter(v_lo, 0.0), np.nextafter(v_lo, -1.0)):
        assert law.demand(sig(vr=v, x=x)) == pytest.approx(CMIN, rel=1e-12)
    for v in (v_hi, np.nextafter(v_hi, 0.0), np.nextafter(v_hi, -1.0)):
        assert law.demand(sig(vr=v, x=x)) == pytest.approx(CMAX, rel=1e-12)


def test_wc_unsaturated_cancels_the_spring_force():
    law = make_law("wc", P)
    x, v = 0.012, -0.09
    c = law.demand(sig(vr=v, x=x))
    assert CMIN < c < CMAX
    assert -P.ks * x - c * v == pytest.approx(0.0, abs=1e-9)  # ms zs'' = 0


def test_mixed_boundary_belongs_to_wv():
    law = make_law("mixed", P)
    # zs'^2 = zu'^2 with zs' = -zu': WV says c_max; WC (x v > 0) would say c_min
    assert law.demand(sig(0.1, -0.1, x=0.01)) == CMAX
    # zs' = zu' (vr = 0), x = 0: WV says c_max (>= 0), WC says c_min (0/0)
    assert law.demand(sig(0.1, 0.1, x=0.0)) == CMAX
    # |zs'| < |zu'|: WC
    s = sig(0.05, 0.25, x=0.001)
    assert law.demand(s) == make_law("wc", P).demand(s)


finite = st.floats(-3.0, 3.0, allow_nan=False)


@given(finite, finite, finite, st.floats(-0.1, 0.1))
def test_mixed_is_exactly_wv_or_wc(vs, vu, vr, x):
    s = sig(vs, vu, vr=vr, x=x)
    wv, wc, mixed = (make_law(n, P) for n in ("wv", "wc", "mixed"))
    expected = wv.demand(s) if vs * vs - vu * vu >= 0.0 else wc.demand(s)
    assert mixed.demand(s) == expected


@given(finite, finite, st.floats(-0.1, 0.1), st.floats(-50, 50), st.floats(-200, 200))
def test_every_law_stays_within_limits(vs, vu, x, acc, wacc):
    s = sig(vs, vu, x=x, acc=acc, wacc=wacc)
    for name in LAW_NAMES:
        modal = name in ("skyhook", "groundhook", "hybrid")
        for options in ({}, {"mode": "continuous"}) if modal else ({},):
            law = make_law(name, P, **options)
            only_needed = {k: s[k] for k in law.needs}  # reads nothing else
            c = law.demand(only_needed)
            assert CMIN <= c <= CMAX
            assert not math.isnan(c)
