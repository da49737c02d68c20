#include <math.h>

#include "mr_damper.h"

double mr_eval(const MrParams *p, const double *s, double x, double xd, double i,
               double *ds)
{
    double u = s[MR_U], z = s[MR_Z];
    double alpha = p->alpha_a + p->alpha_b * u;
    double c0 = p->c0_a + p->c0_b * u;
    double c1 = p->c1_a + p->c1_b * u;
    double yd = (alpha * z + c0 * xd + p->k0 * (x - s[MR_Y])) / (c0 + c1);

    if (ds) {
        double vr = xd - yd;
        double az = fabs(z);
        double zn1 = (p->n == 2.0) ? az : pow(az, p->n - 1.0);
        ds[MR_Y] = yd;
        ds[MR_Z] = -p->gamma * fabs(vr) * z * zn1 - p->beta * vr * zn1 * az + p->A * vr;
        ds[MR_U] = (i - u) * p->inv_tau;
    }
    return c1 * yd + p->k1 * x;
}

const char *mr_check(const MrParams *p)
{
    if (!(p->tau > 0.0)) return "tau must be > 0 s";
    if (!(p->i_max > 0.0)) return "I_max must be > 0 A";
    if (!(p->n >= 1.0)) return "mr_n must be >= 1";
    if (!(p->A >= 0.0)) return "mr_A must be >= 0";
    if (!(p->k0 >= 0.0) || !(p->k1 >= 0.0)) return "mr_k0 and mr_k1 must be >= 0 N/m";
    if (!(p->alpha_a >= 0.0) || !(p->alpha_a + p->alpha_b * p->i_max >= 0.0))
        return "alpha(u) = mr_alpha_a + mr_alpha_b u must be >= 0 on [0, I_max]";
    if (!(p->c0_a >= 0.0) || !(p->c0_a + p->c0_b * p->i_max >= 0.0))
        return "c0(u) = mr_c0_a + mr_c0_b u must be >= 0 on [0, I_max]";
    if (!(p->c1_a > 0.0) || !(p->c1_a + p->c1_b * p->i_max > 0.0))
        return "c1(u) = mr_c1_a + mr_c1_b u must be > 0 on [0, I_max]";
    if (!(p->gamma + p->beta >= 0.0)) return "mr_gamma + mr_beta must be >= 0";
    return 0;
}

void mr_prepare(MrParams *p)
{
    p->inv_tau = 1.0 / p->tau;
}
