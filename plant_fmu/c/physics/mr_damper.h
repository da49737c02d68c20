/* Hysteretic MR damper: modified Bouc-Wen model (Spencer, Dyke, Sain and Carlson 1997,
 * J. Eng. Mech. 123(3)) with coefficients affine in the effective coil current u, and a
 * first-order lag of u behind the commanded current. Knows nothing of FMI. SI units.
 *
 *   F      = c1(u) y' + k1 x
 *   y'     = (alpha(u) z + c0(u) x' + k0 (x - y)) / (c0(u) + c1(u))
 *   z'     = -gamma |x' - y'| z |z|^(n-1) - beta (x' - y') |z|^n + A (x' - y')
 *   u'     = (i - u) / tau
 *   alpha(u) = alpha_a + alpha_b u,  c0(u) = c0_a + c0_b u,  c1(u) = c1_a + c1_b u
 *
 * x is the damper extension (zs - zu in the quarter car), F the force the damper exerts
 * against the extension (positive F opposes x' > 0). */
#ifndef MR_DAMPER_H
#define MR_DAMPER_H

typedef struct {
    double alpha_a, alpha_b; /* N/m, N/(m A) */
    double c0_a, c0_b;       /* N s/m, N s/(m A) */
    double c1_a, c1_b;       /* N s/m, N s/(m A) */
    double k0, k1;           /* N/m */
    double gamma, beta;      /* 1/m^2 (for n = 2) */
    double A, n;             /* - */
    double tau;              /* s */
    double i_max;            /* A */
    double inv_tau;          /* 1/s, derived by mr_prepare */
} MrParams;

enum { MR_Y, MR_Z, MR_U, MR_NSTATES };

/* Damper force [N] from the damper states s (y [m], z [m], u [A]) and the piston
 * motion x [m], xd [m/s]. If ds is not NULL, the state derivatives are stored there
 * for the commanded current i [A]. */
double mr_eval(const MrParams *p, const double *s, double x, double xd, double i,
               double *ds);

/* NULL if the parameters are usable, otherwise a message naming the bad one. */
const char *mr_check(const MrParams *p);

/* Compute the derived fields (call after mr_check succeeded). */
void mr_prepare(MrParams *p);

#endif
