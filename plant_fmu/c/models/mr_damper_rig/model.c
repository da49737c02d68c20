/* The MR damper rig FMU's variables mapped onto the physics of mr_damper.h. The piston
 * motion (defl, defl_vel) is an input held over each communication step. */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

#include "model_api.h"
#include "model_vars.h"
#include "mr_damper.h"
#include "mr_vars.h"

struct Model {
    MrParams p;
    double defl, defl_vel, current;
    double h_int;
    double s[MR_NSTATES];
};

size_t model_size(void) { return sizeof(Model); }

void model_reset(Model *m)
{
    int i;
    mr_params_defaults(&m->p);
    m->h_int = START_h_int;
    m->defl = START_defl;
    m->defl_vel = START_defl_vel;
    m->current = START_current;
    for (i = 0; i < MR_NSTATES; i++) m->s[i] = 0.0;
}

static double *slot_of(Model *m, unsigned vr)
{
    switch (vr) {
    case VR_h_int: return &m->h_int;
    case VR_defl: return &m->defl;
    case VR_defl_vel: return &m->defl_vel;
    case VR_current: return &m->current;
    default: return mr_param_slot(&m->p, vr);
    }
}

ModelStatus model_set_real(Model *m, unsigned vr, double value, const Reporter *r)
{
    double *slot = slot_of(m, vr);
    const char *why = NULL;

    if (!slot) {
        report(r, MS_ERROR, "variable '%s' cannot be set", MODEL_VARS[vr].name);
        return MS_ERROR;
    }
    if (!isfinite(value))
        why = "must be finite";
    else if (vr == VR_h_int && !(value > 0.0))
        why = "must be > 0";
    else if (vr == VR_current && !current_in_range(value, m->p.i_max))
        why = "is outside [0, I_max]";
    else
        why = mr_param_value_check(vr, value);
    if (why) {
        if (vr == VR_current)
            report(r, MS_ERROR, "current = %g A rejected: outside [0, I_max] = [0, %g] A",
                   value, m->p.i_max);
        else
            report(r, MS_ERROR, "%s = %g rejected: %s", MODEL_VARS[vr].name, value, why);
        return MS_ERROR;
    }
    *slot = vr == VR_current ? clip_current(value, m->p.i_max) : value;
    return MS_OK;
}

ModelStatus model_set_integer(Model *m, unsigned vr, int value, const Reporter *r)
{
    (void)m;
    (void)value;
    report(r, MS_ERROR, "variable '%s' cannot be set", MODEL_VARS[vr].name);
    return MS_ERROR;
}

ModelStatus model_get_integer(Model *m, unsigned vr, int *value)
{
    (void)m;
    (void)vr;
    (void)value;
    return MS_ERROR;
}

ModelStatus model_get_real(Model *m, unsigned vr, double *value)
{
    double *slot = slot_of(m, vr);

    if (slot) {
        *value = *slot;
        return MS_OK;
    }
    switch (vr) {
    case VR_damper_force:
        *value = mr_eval(&m->p, m->s, m->defl, m->defl_vel, m->current, NULL);
        return MS_OK;
    case VR_field_current: *value = m->s[MR_U]; return MS_OK;
    default: return MS_ERROR;
    }
}

ModelStatus model_initialize(Model *m, const Reporter *r)
{
    const char *why = mr_check(&m->p);

    if (why) {
        report(r, MS_ERROR, "invalid parameters: %s", why);
        return MS_ERROR;
    }
    if (m->current > m->p.i_max) {
        report(r, MS_ERROR, "current = %g A exceeds I_max = %g A", m->current, m->p.i_max);
        return MS_ERROR;
    }
    mr_prepare(&m->p);
    m->s[MR_Y] = m->defl;
    m->s[MR_Z] = 0.0;
    m->s[MR_U] = m->current;
    return MS_OK;
}

int model_n_states(const Model *m)
{
    (void)m;
    return MR_NSTATES;
}
double *model_states(Model *m) { return m->s; }
double model_step_size(const Model *m) { return m->h_int; }
void model_states_changed(Model *m) { (void)m; }

void model_derivatives(const Model *m, double t, const double *x, double *dx)
{
    (void)t; /* the piston motion is held over a communication step */
    mr_eval(&m->p, x, m->defl, m->defl_vel, m->current, dx);
}

void model_end_step(Model *m, double span)
{
    (void)m;
    (void)span;
}
