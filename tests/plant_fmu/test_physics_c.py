"""The C physics alone (no FMI around it): compiled on its own and called with ctypes."""

from __future__ import annotations

import ctypes as C
import subprocess

import numpy as np
import pytest
from plant_sim import quarter_car_matrices

from plant_fmu.build import C_DIR, find_compiler

MR_FIELDS = ("alpha_a", "alpha_b", "c0_a", "c0_b", "c1_a", "c1_b", "k0", "k1", "gamma",
             "beta", "A", "n", "tau", "i_max", "inv_tau")


class MrParams(C.Structure):
    _fields_ = [(f, C.c_double) for f in MR_FIELDS]


class QcParams(C.Structure):
    _fields_ = [*[(f, C.c_double) for f in ("ms", "mu", "ks", "ku", "c_passive", "c_min",
                                              "c_max")],
                ("mode", C.c_int), ("mr", MrParams), ("inv_ms", C.c_double),
                ("inv_mu", C.c_double)]


class QcInputs(C.Structure):
    _fields_ = [("zr", C.c_double), ("current", C.c_double), ("c_cmd", C.c_double),
                ("f_ext", C.c_double), ("zr_rate", C.c_double)]


class QcForces(C.Structure):
    _fields_ = [(f, C.c_double) for f in ("body_acc", "wheel_acc", "damper_force",
                                           "tire_load")]


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> C.CDLL:
    out = tmp_path_factory.mktemp("physics") / "physics.so"
    srcs = [C_DIR / "physics" / "quarter_car.c", C_DIR / "physics" / "mr_damper.c"]
    subprocess.run([*find_compiler().split(), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                    "-fPIC", "-shared", f"-I{C_DIR / 'physics'}", "-o", str(out),
                    *map(str, srcs), "-lm"], check=True)
    lib = C.CDLL(str(out))
    lib.qc_check.restype = C.c_char_p
    lib.mr_check.restype = C.c_char_p
    lib.mr_eval.restype = C.c_double
    lib.mr_eval.argtypes = [C.POINTER(MrParams), C.POINTER(C.c_double), C.c_double,
                            C.c_double, C.c_double, C.POINTER(C.c_double)]
    return lib


def params(mode: int = 0, c: float = 1600.0) -> QcParams:
    p = QcParams(ms=317.5, mu=45.4, ks=20000.0, ku=192000.0, c_passive=c, c_min=1200.0,
                 c_max=3500.0, mode=mode)
    p.mr = MrParams(alpha_a=4e4, alpha_b=5e5, c0_a=650, c0_b=500, c1_a=12000, c1_b=6000,
                    k0=1000, k1=0, gamma=2e6, beta=2e6, A=1, n=2, tau=0.015, i_max=3.5)
    return p


def evaluate(lib: C.CDLL, p: QcParams, x: np.ndarray, **inputs: float):
    lib.qc_prepare(C.byref(p))
    xs, dx, f = (C.c_double * 7)(*x), (C.c_double * 7)(), QcForces()
    lib.qc_eval(C.byref(p), C.byref(QcInputs(**inputs)), xs, dx, C.byref(f))
    return np.array(dx[:]), f


def test_passive_derivatives_are_the_linear_model(lib: C.CDLL) -> None:
    a, b = quarter_car_matrices()
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.concatenate([rng.normal(0, [0.05, 0.5, 0.02, 1.0]), np.zeros(3)])
        zr = rng.normal(0, 0.03)
        dx, f = evaluate(lib, params(), x, zr=zr, current=0.0, c_cmd=0.0)
        np.testing.assert_allclose(dx[:4], a @ x[:4] + b * zr, rtol=1e-12, atol=1e-12)
        assert f.tire_load == pytest.approx(192000.0 * (x[2] - zr), rel=1e-14)
        assert f.damper_force == pytest.approx(1600.0 * (x[1] - x[3]), rel=1e-14)


def test_ideal_damper_clips_the_command(lib: C.CDLL) -> None:
    x = np.array([0.01, 0.3, -0.01, -0.2, 0, 0, 0])
    for c_cmd, c in ((5000.0, 3500.0), (100.0, 1200.0), (2000.0, 2000.0)):
        _, f = evaluate(lib, params(mode=1), x, zr=0.0, current=0.0, c_cmd=c_cmd)
        assert f.damper_force == pytest.approx(c * 0.5, rel=1e-14)


def test_bouc_wen_saturates_at_z_sat_and_field_lags(lib: C.CDLL) -> None:
    p = params(mode=2).mr
    lib.mr_prepare(C.byref(p))
    z_sat = np.sqrt(p.A / (p.beta + p.gamma))
    for xd in (0.1, 0.5, -0.3):
        s = (C.c_double * 3)(0.0, np.sign(xd) * z_sat, 1.0)
        ds = (C.c_double * 3)()
        force = lib.mr_eval(C.byref(p), s, 0.0, xd, 3.0, ds)
        alpha, c0, c1 = p.alpha_a + p.alpha_b, p.c0_a + p.c0_b, p.c1_a + p.c1_b
        yd = (alpha * s[1] + c0 * xd) / (c0 + c1)
        assert ds[0] == pytest.approx(yd, rel=1e-14)
        assert ds[1] == pytest.approx(0.0, abs=1e-12)  # on the saturation curve
        assert ds[2] == pytest.approx((3.0 - 1.0) / p.tau, rel=1e-14)
        assert force == pytest.approx(c1 * yd, rel=1e-14)


@pytest.mark.parametrize(
    ("change", "word"),
    [({"ms": -1.0}, b"ms"), ({"ku": 0.0}, b"ku"), ({"c_min": 4000.0}, b"c_min"),
     ({"mode": 4}, b"damper_mode")],
)
def test_check_names_the_bad_parameter(lib: C.CDLL, change: dict, word: bytes) -> None:
    p = params()
    assert lib.qc_check(C.byref(p)) is None
    for k, v in change.items():
        setattr(p, k, v)
    assert word in lib.qc_check(C.byref(p))


def test_physics_knows_no_fmi_and_glue_knows_no_suspension() -> None:
    for path in (C_DIR / "physics").iterdir():
        text = path.read_text()
        assert "fmi2" not in text and "fmi3" not in text and "model_api" not in text, path
    for path in (C_DIR / "glue").iterdir():
        text = path.read_text().lower()
        for word in ("damper", "suspension", "quarter", "wheel", "body", "mr_"):
            assert word not in text, (path.name, word)
