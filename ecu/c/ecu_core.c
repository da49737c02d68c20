/* The ECU core compiled; see ecu_core.h. Each function names the Python it mirrors. */
#include "ecu_core.h"
#include "layout.h"

#include <math.h>

/* ComplementaryEstimator._calibrate */
static void calibrate(ecu_estimator *e, double body_acc)
{
    double level;
    if (!e->has_offset) {
        e->cal_sum += body_acc;
        e->cal_n += 1;
        level = e->cal_sum / (double)e->cal_n;
    } else {
        level = e->offset;
    }
    e->p = level / e->h2;
    e->w = 0.0;
}

/* ComplementaryEstimator.update */
void ecu_estimate(ecu_estimator *e, const double meas[ECU_N_MEAS], double dt,
                  double s[ECU_N_SIGNALS])
{
    const double body_acc = meas[ECU_BODY_ACC], wheel_acc = meas[ECU_WHEEL_ACC];
    const double susp_defl = meas[ECU_SUSP_DEFL];
    const double a_rel = body_acc - wheel_acc;
    if (!e->started) {
        e->started = 1;
        e->x = susp_defl;
        calibrate(e, body_acc);
    } else if (dt > 0.0) {
        e->elapsed += dt;
        const double v_pred = e->v + 0.5 * dt * (e->a_rel + a_rel) - dt * e->b;
        const double x_pred = e->x + 0.5 * dt * (e->v + v_pred);
        const double err = susp_defl - x_pred;
        e->x = x_pred + e->l1 * dt * err;
        e->v = v_pred + e->l2 * dt * err;
        e->b -= e->l3 * dt * err;
        if (!e->has_offset && e->elapsed < e->calibration_s) {
            calibrate(e, body_acc);
        } else {
            if (!e->has_offset) {
                e->offset = e->cal_sum / (double)e->cal_n;
                e->has_offset = 1;
            }
            const double a_mid = 0.5 * (e->a_body + body_acc);
            e->w += dt * (a_mid - e->h1 * e->w - e->h2 * e->p);
            e->p += dt * e->w;
        }
    }
    e->a_rel = a_rel;
    e->a_body = body_acc;
    s[SIG_BODY_VEL] = e->w;
    s[SIG_WHEEL_VEL] = e->w - e->v;
    s[SIG_DEFL_VEL] = e->v;
    s[SIG_SUSP_DEFL] = susp_defl;
    s[SIG_BODY_ACC] = body_acc;
    s[SIG_WHEEL_ACC] = wheel_acc;
}

/* ControlLaw._clip */
static double clip(const ecu_law *law, double c)
{
    if (c < law->c_min) return law->c_min;
    if (c > law->c_max) return law->c_max;
    return c;
}

/* laws._weak_current */
static double weak_current(const ecu_law *law, double x, double v)
{
    if (x * v > 0.0) return law->c_min;
    const double num = law->ks * fabs(x);
    const double den = fabs(v);
    if (num < law->c_min * den) return law->c_min;
    if (num > law->c_max * den) return law->c_max;
    if (den == 0.0) return law->c_min;
    return num / den;
}

/* HybridLaw.demand */
static double hybrid(const ecu_law *law, double vs, double vu, double vr)
{
    const double sky = vs * vr > 0.0, gnd = -vu * vr > 0.0, w = law->weight;
    if (!law->continuous)
        return law->c_min + (law->c_max - law->c_min) * (w * sky + (1.0 - w) * gnd);
    if (!(sky != 0.0 || gnd != 0.0)) return law->c_min;
    const double force = law->gain * (w * vs * sky - (1.0 - w) * vu * gnd);
    return clip(law, force / vr);
}

/* The demand methods of ecu/laws.py */
double ecu_law_demand(const ecu_law *law, const double s[ECU_N_SIGNALS])
{
    const double vs = s[SIG_BODY_VEL], vu = s[SIG_WHEEL_VEL], vr = s[SIG_DEFL_VEL];
    const double acc = s[SIG_BODY_ACC];
    switch (law->kind) {
    case LAW_PASSIVE:
        return law->c;
    case LAW_SKYHOOK:
        if (vs * vr > 0.0) return law->continuous ? clip(law, law->gain * vs / vr) : law->c_max;
        return law->c_min;
    case LAW_GROUNDHOOK:
        if (-vu * vr > 0.0)
            return law->continuous ? clip(law, -law->gain * vu / vr) : law->c_max;
        return law->c_min;
    case LAW_HYBRID:
        return hybrid(law, vs, vu, vr);
    case LAW_ADD:
        return acc * vr > 0.0 ? law->c_max : law->c_min;
    case LAW_SH_ADD: {
        const int low_freq = acc * acc - law->alpha2 * vs * vs <= 0.0;
        const int on = low_freq ? vs * vr > 0.0 : acc * vr > 0.0;
        return on ? law->c_max : law->c_min;
    }
    case LAW_WV:
        return vs * vr >= 0.0 ? law->c_max : law->c_min;
    case LAW_WC:
        return weak_current(law, s[SIG_SUSP_DEFL], vr);
    case LAW_MIXED:
        if (vs * vs - vu * vu >= 0.0) return vs * vr >= 0.0 ? law->c_max : law->c_min;
        return weak_current(law, s[SIG_SUSP_DEFL], vr);
    default:
        return NAN;
    }
}

/* mr_model._horner5 */
static double horner5(const double r[8], double v)
{
    return (((((0.0 * v + r[5]) * v + r[4]) * v + r[3]) * v + r[2]) * v + r[1]) * v + r[0];
}

/* mr_model._quadratic_roots: the number of roots written to x. */
static int quadratic_roots(double a, double b, double c, double x[2])
{
    const double disc = b * b - 4.0 * a * c;
    if (disc < 0.0) return 0;
    const double q = -0.5 * (b + copysign(sqrt(disc), b));
    if (a == 0.0) {
        if (q == 0.0) return 0;
        x[0] = c / q;
        return 1;
    }
    x[0] = q / a;
    if (q == 0.0) return 1;
    x[1] = c / q;
    return 2;
}

/* MRInverseModel.current_scalar */
double ecu_mr_current(const ecu_mr_model *mr, double f, double v, double acc)
{
    if (!(isfinite(f) && isfinite(v) && isfinite(acc))) return 0.0;
    if (mr->has_v_range) {
        if (v > mr->v_hi) {
            f = f * mr->v_hi / v;
            v = mr->v_hi;
        } else if (v < mr->v_lo) {
            f = f * mr->v_lo / v;
            v = mr->v_lo;
        }
    }
    const double (*k)[8] = mr->coef[acc < 0.0 ? 0 : 1];
    const double nb = horner5(k[0], v), nc = horner5(k[1], v), nd = horner5(k[2], v);
    const double db = k[0][6] * v + k[0][7], dc = k[1][6] * v + k[1][7];
    const double dd = v * v + k[2][6] * v + k[2][7];
    const double i_max = mr->i_max;
    double cand[6];
    int n = quadratic_roots(f * db - nb, f * dc - nc, f * dd - nd, cand);
    cand[n++] = 0.0;
    cand[n++] = i_max;
    n += quadratic_roots(nb * dc - nc * db, 2.0 * (nb * dd - nd * db), nc * dd - nd * dc,
                         cand + n);
    double best = 0.0, best_err = INFINITY;
    const double tol = 1e-9 * i_max;
    for (int j = 0; j < n; j++) {
        double x = cand[j];
        if (!(-tol <= x && x <= i_max + tol)) continue;
        x = x < 0.0 ? 0.0 : (x > i_max ? i_max : x);
        const double den = db * x * x + dc * x + dd;
        if (den == 0.0) continue;
        const double err = fabs((nb * x * x + nc * x + nd) / den - f);
        if (err < best_err) {
            best = x;
            best_err = err;
        }
    }
    return best;
}

/* IdealEstimator.update */
static void pass_true_velocities(const double *meas, double s[ECU_N_SIGNALS])
{
    s[SIG_BODY_VEL] = meas[ECU_BODY_VEL];
    s[SIG_WHEEL_VEL] = meas[ECU_WHEEL_VEL];
    s[SIG_DEFL_VEL] = meas[ECU_DEFL_VEL];
    s[SIG_SUSP_DEFL] = meas[ECU_SUSP_DEFL];
    s[SIG_BODY_ACC] = meas[ECU_BODY_ACC];
    s[SIG_WHEEL_ACC] = meas[ECU_WHEEL_ACC];
}

/* EcuCore.step */
void ecu_core_step(ecu_core *core, const double *meas, double dt, double cmd[ECU_N_CMD])
{
    double s[ECU_N_SIGNALS];
    if (core->ideal)
        pass_true_velocities(meas, s);
    else
        ecu_estimate(&core->est, meas, dt, s);
    const double c = ecu_law_demand(&core->law, s);
    const double v = s[SIG_DEFL_VEL];
    const double force = c * v;
    double current;
    if (core->law.has_fixed_current)
        current = core->law.fixed_current;
    else if (!core->has_mr)
        current = 0.0;
    else
        current = ecu_mr_current(&core->mr, force, v, s[SIG_BODY_ACC] - s[SIG_WHEEL_ACC]);
    cmd[CMD_CURRENT] = current;
    cmd[CMD_C_DEMAND] = c;
    cmd[CMD_FORCE] = force;
}

/* The layout ecu/compiled.py checks its ctypes structures against when it loads the
 * library (and takes the law kinds from): struct sizes, field offsets, enum values. */
static const native_layout_entry LAYOUT[] = {
    LAYOUT_SIZE(ecu_estimator), LAYOUT_AT(ecu_estimator, l1), LAYOUT_AT(ecu_estimator, l2),
    LAYOUT_AT(ecu_estimator, l3), LAYOUT_AT(ecu_estimator, h1),
    LAYOUT_AT(ecu_estimator, h2), LAYOUT_AT(ecu_estimator, calibration_s),
    LAYOUT_AT(ecu_estimator, started), LAYOUT_AT(ecu_estimator, has_offset),
    LAYOUT_AT(ecu_estimator, cal_n), LAYOUT_AT(ecu_estimator, elapsed),
    LAYOUT_AT(ecu_estimator, x), LAYOUT_AT(ecu_estimator, v), LAYOUT_AT(ecu_estimator, b),
    LAYOUT_AT(ecu_estimator, p), LAYOUT_AT(ecu_estimator, w),
    LAYOUT_AT(ecu_estimator, a_rel), LAYOUT_AT(ecu_estimator, a_body),
    LAYOUT_AT(ecu_estimator, offset), LAYOUT_AT(ecu_estimator, cal_sum),
    LAYOUT_SIZE(ecu_law), LAYOUT_AT(ecu_law, kind), LAYOUT_AT(ecu_law, continuous),
    LAYOUT_AT(ecu_law, has_fixed_current), LAYOUT_AT(ecu_law, pad),
    LAYOUT_AT(ecu_law, c_min), LAYOUT_AT(ecu_law, c_max), LAYOUT_AT(ecu_law, ks),
    LAYOUT_AT(ecu_law, c), LAYOUT_AT(ecu_law, gain), LAYOUT_AT(ecu_law, weight),
    LAYOUT_AT(ecu_law, alpha2), LAYOUT_AT(ecu_law, fixed_current),
    LAYOUT_SIZE(ecu_mr_model), LAYOUT_AT(ecu_mr_model, coef),
    LAYOUT_AT(ecu_mr_model, i_max), LAYOUT_AT(ecu_mr_model, has_v_range),
    LAYOUT_AT(ecu_mr_model, pad), LAYOUT_AT(ecu_mr_model, v_lo),
    LAYOUT_AT(ecu_mr_model, v_hi),
    LAYOUT_SIZE(ecu_core), LAYOUT_AT(ecu_core, est), LAYOUT_AT(ecu_core, law),
    LAYOUT_AT(ecu_core, has_mr), LAYOUT_AT(ecu_core, ideal), LAYOUT_AT(ecu_core, mr),
    LAYOUT_ENUM(LAW_PASSIVE), LAYOUT_ENUM(LAW_SKYHOOK), LAYOUT_ENUM(LAW_GROUNDHOOK),
    LAYOUT_ENUM(LAW_HYBRID), LAYOUT_ENUM(LAW_ADD), LAYOUT_ENUM(LAW_SH_ADD),
    LAYOUT_ENUM(LAW_WV), LAYOUT_ENUM(LAW_WC), LAYOUT_ENUM(LAW_MIXED),
    LAYOUT_ENUM(ECU_N_MEAS), LAYOUT_ENUM(ECU_N_MEAS_IDEAL), LAYOUT_ENUM(ECU_N_CMD),
    LAYOUT_ENUM(ECU_BODY_ACC), LAYOUT_ENUM(ECU_WHEEL_ACC), LAYOUT_ENUM(ECU_SUSP_DEFL),
    LAYOUT_ENUM(ECU_BODY_VEL), LAYOUT_ENUM(ECU_WHEEL_VEL), LAYOUT_ENUM(ECU_DEFL_VEL),
    LAYOUT_ENUM(CMD_CURRENT), LAYOUT_ENUM(CMD_C_DEMAND), LAYOUT_ENUM(CMD_FORCE),
};
NATIVE_LAYOUT_FUNCTION(ecu_core_layout, LAYOUT)
