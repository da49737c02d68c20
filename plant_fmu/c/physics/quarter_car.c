#include "quarter_car.h"

int qc_n_states(const QcParams *p)
{
    return p->mode == DAMPER_MR ? QC_NSTATES : QC_NBODY;
}

void qc_eval(const QcParams *p, const QcInputs *in, const double *x,
             double *dx, QcForces *f)
{
    double defl = x[QC_ZS] - x[QC_ZU];
    double dv = x[QC_VS] - x[QC_VU];
    double fd, c, fs, ft, as, au;

    switch (p->mode) {
    case DAMPER_IDEAL:
        c = in->c_cmd < p->c_min ? p->c_min : (in->c_cmd > p->c_max ? p->c_max : in->c_cmd);
        fd = c * dv;
        break;
    case DAMPER_EXTERNAL:
        fd = in->f_ext;
        break;
    case DAMPER_MR:
        fd = mr_eval(&p->mr, &x[QC_NBODY], defl, dv, in->current, dx ? &dx[QC_NBODY] : 0);
        break;
    case DAMPER_PASSIVE:
    default:
        fd = p->c_passive * dv;
        break;
    }
    fs = p->ks * defl;
    ft = p->ku * (x[QC_ZU] - in->zr);
    as = (-fs - fd) * p->inv_ms;
    au = (fs - ft + fd) * p->inv_mu;
    if (dx) {
        dx[QC_ZS] = x[QC_VS];
        dx[QC_VS] = as;
        dx[QC_ZU] = x[QC_VU];
        dx[QC_VU] = au;
    }
    if (f) {
        f->body_acc = as;
        f->wheel_acc = au;
        f->damper_force = fd;
        f->tire_load = ft;
    }
}

const char *qc_check(const QcParams *p)
{
    if (!(p->ms > 0.0)) return "ms (sprung mass) must be > 0 kg";
    if (!(p->mu > 0.0)) return "mu (unsprung mass) must be > 0 kg";
    if (!(p->ks >= 0.0)) return "ks must be >= 0 N/m";
    if (!(p->ku > 0.0)) return "ku must be > 0 N/m";
    if (!(p->c_passive >= 0.0)) return "c_passive must be >= 0 N s/m";
    if (!(p->c_min >= 0.0)) return "c_min must be >= 0 N s/m";
    if (!(p->c_min <= p->c_max)) return "c_min must not exceed c_max";
    if (p->mode < DAMPER_PASSIVE || p->mode > DAMPER_EXTERNAL)
        return "damper_mode must be 0, 1, 2 or 3";
    return mr_check(&p->mr);
}

void qc_prepare(QcParams *p)
{
    p->inv_ms = 1.0 / p->ms;
    p->inv_mu = 1.0 / p->mu;
    mr_prepare(&p->mr);
}
