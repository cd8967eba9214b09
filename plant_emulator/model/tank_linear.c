/*
 * The paper's linear plant (tank_linear.h; docs/plant_model.md section 6). Every expression is evaluated
 * in the order the golden runs were recorded with: do not reorder floating-point operations.
 */
#include "tank_linear.h"

#include <math.h>

#include "tank_nonlinear.h"

/* h2 = H2 - H2op: the pump/qd1 part num*z plus the qd2 part K2 (tau1 w' + w). */
static double linear_h2(const tank_model_linear_config_t *l, const double *y)
{
    return l->num_cm_s_cm3 * y[TANK_LINEAR_Z] +
           l->k2_s_cm2 * (l->tau1_s * y[TANK_LINEAR_WD] + y[TANK_LINEAR_W]);
}

void tank_linear_rhs(const tank_model_t *self, const double *y, double *dy)
{
    const tank_model_linear_config_t *l = &self->cfg.linear;
    /* Tank 1's inflow deviation: qd1 is water poured into tank 1, indistinguishable from pump flow. */
    const double q1 = y[TANK_LINEAR_QP] - l->qop_cm3s + self->qd[0];
    dy[TANK_LINEAR_QP] = (self->qc - y[TANK_LINEAR_QP]) / self->cfg.tc_s;
    dy[TANK_LINEAR_Z] = y[TANK_LINEAR_ZD];
    dy[TANK_LINEAR_ZD] = (q1 - l->den1_s * y[TANK_LINEAR_ZD] - l->den0 * y[TANK_LINEAR_Z]) / l->den2_s2;
    dy[TANK_LINEAR_W] = y[TANK_LINEAR_WD];
    dy[TANK_LINEAR_WD] =
        (self->qd[1] - l->den1_s * y[TANK_LINEAR_WD] - l->den0 * y[TANK_LINEAR_W]) / l->den2_s2;
    dy[TANK_LINEAR_H1] = (-y[TANK_LINEAR_H1] + l->k1_s_cm2 * q1 + l->k12 * linear_h2(l, y)) / l->tau1_s;
    dy[TANK_LINEAR_VP] = y[TANK_LINEAR_QP];
    dy[TANK_LINEAR_VQ1] = self->qd[0];
    dy[TANK_LINEAR_VQ2] = self->qd[1];
}

void tank_linear_jacobian(const tank_model_t *self, tank_linear_jac_set_fn set, void *m)
{
    const tank_model_linear_config_t *l = &self->cfg.linear;
    set(m, TANK_LINEAR_QP, TANK_LINEAR_QP, -1.0 / self->cfg.tc_s);
    set(m, TANK_LINEAR_Z, TANK_LINEAR_ZD, 1.0);
    set(m, TANK_LINEAR_ZD, TANK_LINEAR_QP, 1.0 / l->den2_s2);
    set(m, TANK_LINEAR_ZD, TANK_LINEAR_Z, -l->den0 / l->den2_s2);
    set(m, TANK_LINEAR_ZD, TANK_LINEAR_ZD, -l->den1_s / l->den2_s2);
    set(m, TANK_LINEAR_W, TANK_LINEAR_WD, 1.0);
    set(m, TANK_LINEAR_WD, TANK_LINEAR_W, -l->den0 / l->den2_s2);
    set(m, TANK_LINEAR_WD, TANK_LINEAR_WD, -l->den1_s / l->den2_s2);
    set(m, TANK_LINEAR_H1, TANK_LINEAR_QP, l->k1_s_cm2 / l->tau1_s);
    set(m, TANK_LINEAR_H1, TANK_LINEAR_Z, l->k12 * l->num_cm_s_cm3 / l->tau1_s);
    set(m, TANK_LINEAR_H1, TANK_LINEAR_W, l->k12 * l->k2_s_cm2 / l->tau1_s);
    set(m, TANK_LINEAR_H1, TANK_LINEAR_WD, l->k12 * l->k2_s_cm2);
    set(m, TANK_LINEAR_H1, TANK_LINEAR_H1, -1.0 / l->tau1_s);
    set(m, TANK_LINEAR_VP, TANK_LINEAR_QP, 1.0);
}

void tank_linear_initial_state(const tank_model_config_t *cfg, double *y, double h1_cm, double h2_cm,
                               double qp_cm3s)
{
    const tank_model_linear_config_t *l = &cfg->linear;
    y[TANK_LINEAR_QP] = qp_cm3s;
    /* The whole level offset goes to the pump part: a reset is a steady state without disturbance
     * (the qd2 states w, dw/dt start at 0), from which a held qd1/qd2 then moves the levels. */
    y[TANK_LINEAR_Z] = (h2_cm - l->h2op_cm) / l->num_cm_s_cm3;
    y[TANK_LINEAR_H1] = h1_cm - l->h1op_cm;
}

void tank_linear_abstol(const tank_model_config_t *cfg, double *tol)
{
    const double amax = fmax(cfg->area1_cm2, cfg->area2_cm2);
    tol[TANK_LINEAR_QP] = cfg->atol_cm * amax;
    tol[TANK_LINEAR_Z] = cfg->atol_cm / cfg->linear.num_cm_s_cm3;
    tol[TANK_LINEAR_ZD] = cfg->atol_cm / cfg->linear.num_cm_s_cm3;
    /* w, dw/dt are flows (cm^3/s) seen through K2 (1 + tau1) in h2; with K2 = 0 they are not seen at
     * all and get a flow's tolerance. */
    const double w_gain = fmax(cfg->linear.k2_s_cm2 * (1.0 + cfg->linear.tau1_s), 1.0 / amax);
    tol[TANK_LINEAR_W] = cfg->atol_cm / w_gain;
    tol[TANK_LINEAR_WD] = cfg->atol_cm / w_gain;
    tol[TANK_LINEAR_H1] = cfg->atol_cm;
    tol[TANK_LINEAR_VP] = cfg->atol_cm * amax;
    tol[TANK_LINEAR_VQ1] = cfg->atol_cm * amax;
    tol[TANK_LINEAR_VQ2] = cfg->atol_cm * amax;
}

void tank_linear_state(const tank_model_t *self, const double *y, tank_model_state_t *out)
{
    const tank_model_config_t *c = &self->cfg;
    const tank_model_linear_config_t *l = &c->linear;
    const double h1 = y[TANK_LINEAR_H1];
    const double h2 = linear_h2(l, y);
    const double d1 = l->h1op_cm - l->h2op_cm;
    const double slope12 = d1 > 0.0 ? self->a[2] / (2.0 * sqrt(d1)) : 0.0;
    out->h1_cm = l->h1op_cm + h1;
    out->h2_cm = l->h2op_cm + h2;
    out->qp_cm3s = y[TANK_LINEAR_QP];
    out->q12_cm3s = self->a[2] * tank_nonlinear_rsqrt(d1, c->h_eps_cm) + slope12 * (h1 - h2);
    out->q1_out_cm3s = self->a[0] * tank_nonlinear_rsqrt(out->h1_cm, c->h_eps_cm);
    out->q2_out_cm3s = self->a[1] * tank_nonlinear_rsqrt(out->h2_cm, c->h_eps_cm);
    /* The linear model has no edges; the flags say it left the physical range. */
    out->dry1 = out->h1_cm < 0.0;
    out->dry2 = out->h2_cm < 0.0;
    out->overflow1 = out->h1_cm > c->rim1_cm;
    out->overflow2 = out->h2_cm > c->rim2_cm;
    out->vol_pumped_cm3 = y[TANK_LINEAR_VP];
    out->vol_disturbance1_cm3 = y[TANK_LINEAR_VQ1];
    out->vol_disturbance2_cm3 = y[TANK_LINEAR_VQ2];
    out->vol_stored_change_cm3 =
        c->area1_cm2 * (out->h1_cm - self->h_start[0]) + c->area2_cm2 * (out->h2_cm - self->h_start[1]);
}
