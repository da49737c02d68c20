/* The ECU core compiled: estimation -> control law -> inverse MR model, one tick.
 *
 * A second form of the Python reference (ecu/estimation.py, ecu/laws.py, ecu/mr_model.py,
 * ecu/core.py), written operation for operation in the same order, so that it gives the
 * same doubles bit for bit (tests/ecu/test_compiled_core.py). The Python code stays the
 * definition of each law; change both or neither. SI units throughout.
 */
#ifndef ECU_CORE_H
#define ECU_CORE_H

#include <stdint.h>

/* Measurement order (the true velocities only for the ideal estimator), and the six
 * signals the estimator gives the laws. */
enum { ECU_BODY_ACC, ECU_WHEEL_ACC, ECU_SUSP_DEFL, ECU_N_MEAS,
       ECU_BODY_VEL = ECU_N_MEAS, ECU_WHEEL_VEL, ECU_DEFL_VEL, ECU_N_MEAS_IDEAL };
enum { SIG_BODY_VEL, SIG_WHEEL_VEL, SIG_DEFL_VEL, SIG_SUSP_DEFL, SIG_BODY_ACC, SIG_WHEEL_ACC,
       ECU_N_SIGNALS };

/* ComplementaryEstimator: gains, then state (see ecu/estimation.py). */
typedef struct {
    double l1, l2, l3, h1, h2, calibration_s;
    int32_t started, has_offset;
    int64_t cal_n;
    double elapsed, x, v, b, p, w, a_rel, a_body, offset, cal_sum;
} ecu_estimator;

enum { LAW_PASSIVE, LAW_SKYHOOK, LAW_GROUNDHOOK, LAW_HYBRID, LAW_ADD, LAW_SH_ADD, LAW_WV,
       LAW_WC, LAW_MIXED };

/* A control law: its kind, its clip range and options (the unused ones are 0). */
typedef struct {
    int32_t kind, continuous, has_fixed_current, pad;
    double c_min, c_max, ks, c, gain, weight, alpha2, fixed_current;
} ecu_law;

/* MRInverseModel: coefficients [loop][row b, c, d][i], loop 0 upper (acc < 0), 1 lower. */
typedef struct {
    double coef[2][3][8];
    double i_max;
    int32_t has_v_range, pad;
    double v_lo, v_hi;
} ecu_mr_model;

typedef struct {
    ecu_estimator est;
    ecu_law law;
    int32_t has_mr, ideal;  /* ideal: IdealEstimator (the true velocities pass), est unused */
    ecu_mr_model mr;
} ecu_core;

/* Command order out of ecu_core_step. */
enum { CMD_CURRENT, CMD_C_DEMAND, CMD_FORCE, ECU_N_CMD };

void ecu_estimate(ecu_estimator *est, const double meas[ECU_N_MEAS], double dt,
                  double signals[ECU_N_SIGNALS]);
double ecu_law_demand(const ecu_law *law, const double signals[ECU_N_SIGNALS]);
double ecu_mr_current(const ecu_mr_model *mr, double force_demand, double v, double acc);
/* meas: ECU_N_MEAS values, ECU_N_MEAS_IDEAL for an ideal core. */
void ecu_core_step(ecu_core *core, const double *meas, double dt, double cmd[ECU_N_CMD]);

/* Entry i of the struct layout and enum values (NULL past the end), for the ctypes side. */
const char *ecu_core_layout(int64_t i, int64_t *value);

#endif
