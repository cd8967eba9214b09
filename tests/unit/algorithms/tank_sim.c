#include "tank_sim.h"

#include <math.h>

#define LIN_A2 46.159
#define LIN_A1 13.645
#define LIN_A0 0.65295
#define LIN_B0_PAPER 0.045

double tank_sim_equilibrium_flow(double h2_cm)
{
    const double r = 14.3 / 20.0;
    const double h1 = h2_cm * (1.0 + r * r);
    return 14.3 * sqrt(h1) + 14.3 * sqrt(h2_cm);
}

void tank_sim_init(tank_sim_t *self, tank_sim_kind_t kind, double h2_cm)
{
    const double r = 14.3 / 20.0;
    *self = (tank_sim_t){.kind = kind,
                         .a1_cm2 = 32.0,
                         .a2_cm2 = 32.0,
                         .k1 = 14.3,
                         .k2 = 14.3,
                         .k3 = 20.0,
                         .tc_s = 1.0,
                         .qmin = 0.0,
                         .qmax = 300.0,
                         .rim_cm = 30.0,
                         .h2_0 = h2_cm,
                         .q0 = tank_sim_equilibrium_flow(h2_cm),
                         .lin_num = LIN_B0_PAPER,
                         .substep_s = 0.001};
    if (kind == TANK_SIM_NONLINEAR) {
        self->x[0] = h2_cm * (1.0 + r * r);
        self->x[1] = h2_cm;
    } else {
        self->x[0] = 0.0;
        self->x[1] = 0.0;
    }
    self->x[2] = self->q0;
}

static double ssqrt(double v)
{
    return v >= 0.0 ? sqrt(v) : -sqrt(-v);
}

static void deriv(const tank_sim_t *s, const double *x, double qc, double *dx)
{
    dx[2] = (qc - x[2]) / s->tc_s;
    if (s->kind == TANK_SIM_NONLINEAR) {
        const double h1 = fmax(x[0], 0.0);
        const double h2 = fmax(x[1], 0.0);
        const double q12 = s->k3 * ssqrt(h1 - h2);
        dx[0] = (x[2] - s->k1 * sqrt(h1) - q12 + s->qd1) / s->a1_cm2;
        dx[1] = (q12 - s->k2 * sqrt(h2) + s->qd2) / s->a2_cm2;
    } else {
        dx[0] = x[1];
        dx[1] = (s->lin_num * (x[2] - s->q0 + s->qd_lin) - LIN_A1 * x[1] - LIN_A0 * x[0]) / LIN_A2;
    }
}

void tank_sim_step(tank_sim_t *self, double qc, double dt_s)
{
    qc = fmin(fmax(qc, self->qmin), self->qmax);
    const int n = (int)lround(dt_s / self->substep_s);
    const double h = dt_s / (double)(n > 0 ? n : 1);
    for (int i = 0; i < (n > 0 ? n : 1); i++) {
        double k1[3], k2[3], k3[3], k4[3], t[3];
        deriv(self, self->x, qc, k1);
        for (int j = 0; j < 3; j++) {
            t[j] = self->x[j] + 0.5 * h * k1[j];
        }
        deriv(self, t, qc, k2);
        for (int j = 0; j < 3; j++) {
            t[j] = self->x[j] + 0.5 * h * k2[j];
        }
        deriv(self, t, qc, k3);
        for (int j = 0; j < 3; j++) {
            t[j] = self->x[j] + h * k3[j];
        }
        deriv(self, t, qc, k4);
        for (int j = 0; j < 3; j++) {
            self->x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        if (self->kind == TANK_SIM_NONLINEAR) {
            self->x[0] = fmin(fmax(self->x[0], 0.0), self->rim_cm);
            self->x[1] = fmin(fmax(self->x[1], 0.0), self->rim_cm);
        }
    }
}

double tank_sim_h2(const tank_sim_t *self)
{
    return self->kind == TANK_SIM_NONLINEAR ? self->x[1] : self->h2_0 + self->x[0];
}

double tank_sim_h1(const tank_sim_t *self)
{
    return self->kind == TANK_SIM_NONLINEAR ? self->x[0] : (double)NAN;
}

tank_sim_step_metrics_t tank_sim_step_metrics(const double *y, size_t n, double dt_s, double y0, double r)
{
    tank_sim_step_metrics_t m = {0};
    const double span = r - y0;
    double peak = y0;
    double t10 = -1.0;
    double t90 = -1.0;
    size_t last_out = 0;
    bool ever_out = false;
    for (size_t k = 0; k < n; k++) {
        const double frac = (y[k] - y0) / span;
        peak = span > 0.0 ? fmax(peak, y[k]) : fmin(peak, y[k]);
        if (t10 < 0.0 && frac >= 0.1) {
            t10 = (double)k * dt_s;
        }
        if (t90 < 0.0 && frac >= 0.9) {
            t90 = (double)k * dt_s;
        }
        if (fabs(y[k] - r) > 0.02 * fabs(span)) {
            last_out = k;
            ever_out = true;
        }
    }
    m.overshoot_pct = fmax(0.0, (peak - r) / span * 100.0);
    m.rise_s = (t10 >= 0.0 && t90 >= 0.0) ? t90 - t10 : -1.0;
    m.settling_s = ever_out ? (double)(last_out + 1) * dt_s : 0.0;
    m.final_error_cm = y[n - 1] - r;
    return m;
}

tank_sim_dist_metrics_t tank_sim_dist_metrics(const double *y, size_t n, size_t k_dist, double dt_s, double r,
                                              double band_cm)
{
    tank_sim_dist_metrics_t m = {0};
    size_t last_out = k_dist;
    bool out = false;
    for (size_t k = k_dist; k < n; k++) {
        const double dev = fabs(y[k] - r);
        m.max_dev_cm = fmax(m.max_dev_cm, dev);
        if (dev >= band_cm) {
            last_out = k;
            out = true;
        }
    }
    m.recovery_s = !out ? 0.0 : (last_out + 1 < n ? (double)(last_out + 1 - k_dist) * dt_s : -1.0);
    m.final_error_cm = y[n - 1] - r;
    return m;
}
