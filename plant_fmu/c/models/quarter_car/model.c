/* The quarter-car FMU's variables mapped onto the physics of quarter_car.h. */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

#include "model_api.h"
#include "model_vars.h"
#include "mr_vars.h"
#include "quarter_car.h"

struct Model {
    QcParams p;
    QcInputs in;
    double h_int;
    double x[QC_NSTATES];
    bool outputs_valid;
    QcForces f;
};

size_t model_size(void) { return sizeof(Model); }

void model_reset(Model *m)
{
    int i;
    m->p.ms = START_ms;
    m->p.mu = START_mu;
    m->p.ks = START_ks;
    m->p.ku = START_ku;
    m->p.c_passive = START_c_passive;
    m->p.c_min = START_c_min;
    m->p.c_max = START_c_max;
    m->p.mode = (DamperMode)START_damper_mode;
    mr_params_defaults(&m->p.mr);
    m->h_int = START_h_int;
    m->in.zr = START_zr;
    m->in.zr_rate = START_zr_rate;
    m->in.current = START_current;
    m->in.c_cmd = START_c_cmd;
    m->in.f_ext = START_ext_damper_force;
    for (i = 0; i < QC_NSTATES; i++) m->x[i] = 0.0;
    m->outputs_valid = false;
}

static double *param_slot(Model *m, unsigned vr)
{
    switch (vr) {
    case VR_ms: return &m->p.ms;
    case VR_mu: return &m->p.mu;
    case VR_ks: return &m->p.ks;
    case VR_ku: return &m->p.ku;
    case VR_c_passive: return &m->p.c_passive;
    case VR_c_min: return &m->p.c_min;
    case VR_c_max: return &m->p.c_max;
    case VR_h_int: return &m->h_int;
    case VR_zr: return &m->in.zr;
    case VR_zr_rate: return &m->in.zr_rate;
    case VR_current: return &m->in.current;
    case VR_c_cmd: return &m->in.c_cmd;
    case VR_ext_damper_force: return &m->in.f_ext;
    default: return mr_param_slot(&m->p.mr, vr);
    }
}

static const char *value_check(const Model *m, unsigned vr, double v)
{
    if (!isfinite(v)) return "must be finite";
    switch (vr) {
    case VR_ms:
    case VR_mu:
    case VR_ku:
    case VR_h_int: return v > 0.0 ? NULL : "must be > 0";
    case VR_ks:
    case VR_c_passive:
    case VR_c_min:
    case VR_c_max: return v >= 0.0 ? NULL : "must be >= 0";
    case VR_current:
        return current_in_range(v, m->p.mr.i_max) ? NULL : "is outside [0, I_max]";
    default: return mr_param_value_check(vr, v);
    }
}

ModelStatus model_set_real(Model *m, unsigned vr, double value, const Reporter *r)
{
    double *slot = param_slot(m, vr);
    const char *why;

    if (!slot) {
        report(r, MS_ERROR, "variable '%s' cannot be set", MODEL_VARS[vr].name);
        return MS_ERROR;
    }
    why = value_check(m, vr, value);
    if (why) {
        if (vr == VR_current)
            report(r, MS_ERROR, "current = %g A rejected: outside [0, I_max] = [0, %g] A",
                   value, m->p.mr.i_max);
        else
            report(r, MS_ERROR, "%s = %g rejected: %s", MODEL_VARS[vr].name, value, why);
        return MS_ERROR;
    }
    *slot = vr == VR_current ? clip_current(value, m->p.mr.i_max) : value;
    m->outputs_valid = false;
    return MS_OK;
}

ModelStatus model_set_integer(Model *m, unsigned vr, int value, const Reporter *r)
{
    if (vr != VR_damper_mode) {
        report(r, MS_ERROR, "variable '%s' cannot be set", MODEL_VARS[vr].name);
        return MS_ERROR;
    }
    if (value < DAMPER_PASSIVE || value > DAMPER_EXTERNAL) {
        report(r, MS_ERROR,
               "damper_mode = %d rejected: must be 0 (passive), 1 (ideal), 2 (mr) or 3 (external)",
               value);
        return MS_ERROR;
    }
    m->p.mode = (DamperMode)value;
    m->outputs_valid = false;
    return MS_OK;
}

ModelStatus model_get_integer(Model *m, unsigned vr, int *value)
{
    if (vr != VR_damper_mode) return MS_ERROR;
    *value = (int)m->p.mode;
    return MS_OK;
}

ModelStatus model_get_real(Model *m, unsigned vr, double *value)
{
    double *slot = param_slot(m, vr);
    const double *x = m->x;

    if (slot) {
        *value = *slot;
        return MS_OK;
    }
    if (!m->outputs_valid) {
        qc_eval(&m->p, &m->in, m->x, NULL, &m->f);
        m->outputs_valid = true;
    }
    switch (vr) {
    case VR_body_acc: *value = m->f.body_acc; break;
    case VR_wheel_acc: *value = m->f.wheel_acc; break;
    case VR_susp_defl: *value = x[QC_ZS] - x[QC_ZU]; break;
    case VR_body_vel: *value = x[QC_VS]; break;
    case VR_wheel_vel: *value = x[QC_VU]; break;
    case VR_defl_vel: *value = x[QC_VS] - x[QC_VU]; break;
    case VR_tire_load: *value = m->f.tire_load; break;
    case VR_damper_force: *value = m->f.damper_force; break;
    case VR_body_pos: *value = x[QC_ZS]; break;
    case VR_wheel_pos: *value = x[QC_ZU]; break;
    case VR_field_current: *value = x[QC_NBODY + MR_U]; break;
    default: return MS_ERROR;
    }
    return MS_OK;
}

ModelStatus model_initialize(Model *m, const Reporter *r)
{
    const char *why = qc_check(&m->p);
    int i;

    if (why) {
        report(r, MS_ERROR, "invalid parameters: %s", why);
        return MS_ERROR;
    }
    if (m->in.current > m->p.mr.i_max) {
        report(r, MS_ERROR, "current = %g A exceeds I_max = %g A", m->in.current, m->p.mr.i_max);
        return MS_ERROR;
    }
    qc_prepare(&m->p);
    /* at rest in the static equilibrium; the MR field starts settled at the current */
    for (i = 0; i < QC_NSTATES; i++) m->x[i] = 0.0;
    m->x[QC_NBODY + MR_U] = m->p.mode == DAMPER_MR ? m->in.current : 0.0;
    m->outputs_valid = false;
    return MS_OK;
}

int model_n_states(const Model *m) { return qc_n_states(&m->p); }
double *model_states(Model *m) { return m->x; }
double model_step_size(const Model *m) { return m->h_int; }
void model_states_changed(Model *m) { m->outputs_valid = false; }

void model_derivatives(const Model *m, double t, const double *x, double *dx)
{
    QcInputs in = m->in;

    in.zr += in.zr_rate * t; /* the road with its slope inside the step */
    qc_eval(&m->p, &in, x, dx, NULL);
}

void model_end_step(Model *m, double span)
{
    m->in.zr += m->in.zr_rate * span; /* outputs after the step see the road of its end */
    m->outputs_valid = false;
}
