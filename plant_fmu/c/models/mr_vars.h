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

#endif
