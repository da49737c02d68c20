/* 2-DOF quarter car (eq. 2.1 of the source paper), states as deviations from the static
 * equilibrium. Knows nothing of FMI. SI units.
 *
 *   ms zs'' = -ks (zs - zu) - Fd
 *   mu zu'' =  ks (zs - zu) - ku (zu - zr) + Fd
 *
 * Fd is the damper force against the extension zs - zu:
 *   passive  Fd = c_passive (zs' - zu')
 *   ideal    Fd = clip(c_cmd, c_min, c_max) (zs' - zu')
 *   mr       Fd from the MR damper model (mr_damper.h) driven by the coil current
 *   external Fd given as an input (a damper model outside, e.g. a second FMU). */
#ifndef QUARTER_CAR_H
#define QUARTER_CAR_H

#include "mr_damper.h"

typedef enum {
    DAMPER_PASSIVE = 0,
    DAMPER_IDEAL = 1,
    DAMPER_MR = 2,
    DAMPER_EXTERNAL = 3
} DamperMode;

enum { QC_ZS, QC_VS, QC_ZU, QC_VU, QC_NBODY };
#define QC_NSTATES (QC_NBODY + MR_NSTATES)

typedef struct {
    double ms, mu, ks, ku;       /* kg, kg, N/m, N/m */
    double c_passive, c_min, c_max; /* N s/m */
    DamperMode mode;
    MrParams mr;
    double inv_ms, inv_mu;       /* 1/kg, derived by qc_prepare */
} QcParams;

typedef struct {
    double zr;      /* road height, m */
    double current; /* coil current, A */
    double c_cmd;   /* commanded damping, N s/m */
    double f_ext;   /* external damper force, N */
    double zr_rate; /* slope of zr, m/s (the caller extrapolates zr over a step with it) */
} QcInputs;

typedef struct {
    double body_acc, wheel_acc, damper_force, tire_load;
} QcForces;

/* Number of integrated states: 4, plus the 3 MR damper states in MR mode. */
int qc_n_states(const QcParams *p);

/* State derivatives dx of the state x (QC_NSTATES long); returns the accelerations and
 * forces at x in f when f is not NULL. */
void qc_eval(const QcParams *p, const QcInputs *in, const double *x,
             double *dx, QcForces *f);

/* NULL if the parameters are usable, otherwise a message naming the bad one. */
const char *qc_check(const QcParams *p);

/* Compute the derived fields (call after qc_check succeeded). */
void qc_prepare(QcParams *p);

#endif
