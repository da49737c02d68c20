#include <stddef.h>

#include "model_vars.h"
#include "mr_vars.h"

void mr_params_defaults(MrParams *p)
{
    p->i_max = START_I_max;
    p->tau = START_tau;
    p->alpha_a = START_mr_alpha_a;
    p->alpha_b = START_mr_alpha_b;
    p->c0_a = START_mr_c0_a;
    p->c0_b = START_mr_c0_b;
    p->c1_a = START_mr_c1_a;
    p->c1_b = START_mr_c1_b;
    p->k0 = START_mr_k0;
    p->k1 = START_mr_k1;
    p->gamma = START_mr_gamma;
    p->beta = START_mr_beta;
    p->A = START_mr_A;
    p->n = START_mr_n;
}

double *mr_param_slot(MrParams *p, unsigned vr)
{
    switch (vr) {
    case VR_I_max: return &p->i_max;
    case VR_tau: return &p->tau;
    case VR_mr_alpha_a: return &p->alpha_a;
    case VR_mr_alpha_b: return &p->alpha_b;
    case VR_mr_c0_a: return &p->c0_a;
    case VR_mr_c0_b: return &p->c0_b;
    case VR_mr_c1_a: return &p->c1_a;
    case VR_mr_c1_b: return &p->c1_b;
    case VR_mr_k0: return &p->k0;
    case VR_mr_k1: return &p->k1;
    case VR_mr_gamma: return &p->gamma;
    case VR_mr_beta: return &p->beta;
    case VR_mr_A: return &p->A;
    case VR_mr_n: return &p->n;
    default: return NULL;
    }
}

const char *mr_param_value_check(unsigned vr, double v)
{
    switch (vr) {
    case VR_I_max: return v > 0.0 ? NULL : "must be > 0 A";
    case VR_tau: return v > 0.0 ? NULL : "must be > 0 s";
    case VR_mr_n: return v >= 1.0 ? NULL : "must be >= 1";
    case VR_mr_A:
    case VR_mr_k0:
    case VR_mr_k1:
    case VR_mr_alpha_a:
    case VR_mr_c0_a: return v >= 0.0 ? NULL : "must be >= 0";
    case VR_mr_c1_a: return v > 0.0 ? NULL : "must be > 0";
    default: return NULL;
    }
}
