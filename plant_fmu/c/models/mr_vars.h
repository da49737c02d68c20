/* Mapping of the MR damper variables (shared by both models) onto MrParams. */
#ifndef MR_VARS_H
#define MR_VARS_H

#include "model_api.h"
#include "mr_damper.h"

void mr_params_defaults(MrParams *p);
/* The parameter field behind value reference vr, or NULL if vr is not an MR parameter. */
double *mr_param_slot(MrParams *p, unsigned vr);
/* Single-value check of an MR parameter; NULL if acceptable. */
const char *mr_param_value_check(unsigned vr, double v);

/* A current within [0, I_max], allowing for 1 nA of round-off (then clipped). */
#define CURRENT_TOL 1e-9
static inline int current_in_range(double i, double i_max)
{
    return i >= -CURRENT_TOL && i <= i_max + CURRENT_TOL;
}
static inline double clip_current(double i, double i_max)
{
    return i < 0.0 ? 0.0 : (i > i_max ? i_max : i);
}

#endif
