#include <math.h>

#include "solver.h"

static void rk4_step(Model *m, double *x, int n, double t, double h)
{
    double k1[MODEL_MAX_STATES], k2[MODEL_MAX_STATES], k3[MODEL_MAX_STATES];
    double k4[MODEL_MAX_STATES], xt[MODEL_MAX_STATES];
    int i;

    model_derivatives(m, t, x, k1);
    for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * h * k1[i];
    model_derivatives(m, t + 0.5 * h, xt, k2);
    for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * h * k2[i];
    model_derivatives(m, t + 0.5 * h, xt, k3);
    for (i = 0; i < n; i++) xt[i] = x[i] + h * k3[i];
    model_derivatives(m, t + h, xt, k4);
    for (i = 0; i < n; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
}

long solver_advance(Model *m, double span, double h)
{
    double *x = model_states(m);
    int n = model_n_states(m);
    /* whole steps; the tolerance absorbs the rounding of span / h (e.g. 1e-3 / 1e-4) */
    long whole = (long)floor(span / h + 1e-9);
    double rest = span - (double)whole * h;
    long k;

    if (n <= 0) {
        model_end_step(m, span);
        return 0;
    }
    /* time inside the step from the step count, never accumulated */
    for (k = 0; k < whole; k++) rk4_step(m, x, n, (double)k * h, h);
    if (rest > 1e-9 * h) {
        rk4_step(m, x, n, (double)whole * h, rest);
        whole++;
    }
    model_end_step(m, span);
    model_states_changed(m);
    return whole;
}
