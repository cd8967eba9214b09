/*
 * The nonlinear plant's equations (tank_nonlinear.h; derivation in docs/plant_model.md). Every expression
 * is evaluated in the order the golden runs were recorded with: do not reorder floating-point operations.
 */
#include "tank_nonlinear.h"

#include <math.h>
#include <stdbool.h>

/* A level more than this many h_eps below zero means the trial step overshot a dry-out root by far. */
#define NEG_LEVEL_FACTOR 10.0

/* ---- regularised signed square root ------------------------------------------------------------ */

/* r(x) = sign(x) sqrt(|x|) for |x| >= h; below, the odd quadratic x (3h - |x|) / (2 h^1.5) that matches
 * value and slope at |x| = h and is 0 at 0: C1, bounded slope 1.5/sqrt(h), so Newton sees a finite
 * Jacobian at an empty tank and at equal levels. */
double tank_nonlinear_rsqrt(double x, double h)
{
    const double ax = fabs(x);
    if (ax >= h) {
        return copysign(sqrt(ax), x);
    }
    return x * (3.0 * h - ax) / (2.0 * h * sqrt(h));
}

double tank_nonlinear_rsqrt_slope(double x, double h)
{
    const double ax = fabs(x);
    if (ax >= h) {
        return 0.5 / sqrt(ax);
    }
    return (3.0 * h - 2.0 * ax) / (2.0 * h * sqrt(h));
}

/* ---- flows ------------------------------------------------------------------------------------- */

typedef struct {
    double q1, q2, q12;    /* outlet 1, outlet 2, interconnection, cm^3/s */
    double dq1, dq2, dq12; /* their slopes d/dH1, d/dH2, d/d(H1-H2), cm^2/s */
    double net1, net2;     /* net inflow of each tank with the raw disturbances, cm^3/s */
} flows_t;

/* The flows and net inflows; the slopes only for the Jacobian (the right-hand side, called most, skips
 * their square roots and divisions; the flows are the same either way). */
static flows_t flows_of(const tank_model_t *self, double h1, double h2, double qp, bool slopes)
{
    const double he = self->cfg.h_eps_cm;
    flows_t f = {0};
    f.q1 = self->a[0] * tank_nonlinear_rsqrt(h1, he);
    f.q2 = self->a[1] * tank_nonlinear_rsqrt(h2, he);
    f.q12 = self->a[2] * tank_nonlinear_rsqrt(h1 - h2, he);
    if (slopes) {
        f.dq1 = self->a[0] * tank_nonlinear_rsqrt_slope(h1, he);
        f.dq2 = self->a[1] * tank_nonlinear_rsqrt_slope(h2, he);
        f.dq12 = self->a[2] * tank_nonlinear_rsqrt_slope(h1 - h2, he);
    }
    f.net1 = qp - f.q1 - f.q12 + self->qd[0];
    f.net2 = f.q12 - f.q2 + self->qd[1];
    return f;
}

static flows_t flows(const tank_model_t *self, double h1, double h2, double qp)
{
    return flows_of(self, h1, h2, qp, false);
}

/* ---- right-hand side and Jacobian -------------------------------------------------------------- */

bool tank_nonlinear_admissible(const tank_model_t *self, const double *y)
{
    const double neg_limit = -NEG_LEVEL_FACTOR * self->cfg.h_eps_cm;
    return !(y[TANK_NONLINEAR_H1] < neg_limit || y[TANK_NONLINEAR_H2] < neg_limit);
}

void tank_nonlinear_rhs(const tank_model_t *self, const double *y, double *dy)
{
    const flows_t f = flows(self, y[TANK_NONLINEAR_H1], y[TANK_NONLINEAR_H2], y[TANK_NONLINEAR_QP]);
    const double area[2] = {self->cfg.area1_cm2, self->cfg.area2_cm2};
    const double net[2] = {f.net1, f.net2};
    dy[TANK_NONLINEAR_QP] = (self->qc - y[TANK_NONLINEAR_QP]) / self->cfg.tc_s;
    dy[TANK_NONLINEAR_VP] = y[TANK_NONLINEAR_QP];
    dy[TANK_NONLINEAR_VD1] = f.q1;
    dy[TANK_NONLINEAR_VD2] = f.q2;
    for (int i = 0; i < 2; i++) {
        double dh = net[i] / area[i];
        double spill = 0.0;
        double dist = self->qd[i];
        if (self->mode[i] == TANK_NONLINEAR_RIM) {
            spill = net[i];
            dh = 0.0;
        } else if (self->mode[i] == TANK_NONLINEAR_EMPTY) {
            dist = self->qd[i] - net[i];
            dh = 0.0;
        }
        dy[TANK_NONLINEAR_H1 + i] = dh;
        dy[TANK_NONLINEAR_VS1 + i] = spill;
        dy[TANK_NONLINEAR_VQ1 + i] = dist;
    }
}

void tank_nonlinear_jacobian(const tank_model_t *self, const double *y, tank_nonlinear_jac_set_fn set,
                             void *m)
{
    const flows_t f = flows_of(self, y[TANK_NONLINEAR_H1], y[TANK_NONLINEAR_H2], y[TANK_NONLINEAR_QP], true);
    const double area[2] = {self->cfg.area1_cm2, self->cfg.area2_cm2};
    /* d net_i / d(H1, H2, Qp) */
    const double dnet[2][3] = {{-f.dq1 - f.dq12, f.dq12, 1.0}, {f.dq12, -f.dq12 - f.dq2, 0.0}};
    set(m, TANK_NONLINEAR_QP, TANK_NONLINEAR_QP, -1.0 / self->cfg.tc_s);
    set(m, TANK_NONLINEAR_VP, TANK_NONLINEAR_QP, 1.0);
    set(m, TANK_NONLINEAR_VD1, TANK_NONLINEAR_H1, f.dq1);
    set(m, TANK_NONLINEAR_VD2, TANK_NONLINEAR_H2, f.dq2);
    for (int i = 0; i < 2; i++) {
        for (int j = 0; j < 3; j++) {
            const double d = dnet[i][j];
            if (self->mode[i] == TANK_NONLINEAR_NORMAL) {
                set(m, TANK_NONLINEAR_H1 + i, j, d / area[i]);
            } else if (self->mode[i] == TANK_NONLINEAR_RIM) {
                set(m, TANK_NONLINEAR_VS1 + i, j, d);
            } else {
                set(m, TANK_NONLINEAR_VQ1 + i, j, -d);
            }
        }
    }
}

/* ---- hybrid modes ------------------------------------------------------------------------------ */

void tank_nonlinear_roots(const tank_model_t *self, const double *y, double *g)
{
    /* The net inflows matter only to a tank at its rim or empty (in NORMAL mode, most of the time, the roots
     * are the level against its bounds and no square root is needed). */
    double net[2] = {0.0, 0.0};
    if (self->mode[0] != TANK_NONLINEAR_NORMAL || self->mode[1] != TANK_NONLINEAR_NORMAL) {
        const flows_t f = flows(self, y[TANK_NONLINEAR_H1], y[TANK_NONLINEAR_H2], y[TANK_NONLINEAR_QP]);
        net[0] = f.net1;
        net[1] = f.net2;
    }
    const double rim[2] = {self->cfg.rim1_cm, self->cfg.rim2_cm};
    for (int i = 0; i < 2; i++) {
        if (self->mode[i] == TANK_NONLINEAR_NORMAL) {
            g[2 * i] = y[TANK_NONLINEAR_H1 + i] - rim[i];
            g[2 * i + 1] = y[TANK_NONLINEAR_H1 + i];
        } else {
            g[2 * i] = net[i];
            g[2 * i + 1] = 1.0;
        }
    }
}

void tank_nonlinear_root_directions(const tank_model_t *self, int dir[TANK_NONLINEAR_N_ROOTS])
{
    for (int i = 0; i < 2; i++) {
        dir[2 * i] = self->mode[i] == TANK_NONLINEAR_RIM ? -1 : 1;
        dir[2 * i + 1] = -1;
    }
}

static void clamp_level_into(const tank_model_t *self, double *y, int tank, double lo, double hi, int account,
                             double sign)
{
    /* Moves the tiny excursion a root leaves (within the tolerance) into a volume account, so the
     * balance stays exact while the held level is exactly at its bound. */
    const double area = tank == 0 ? self->cfg.area1_cm2 : self->cfg.area2_cm2;
    const double h = y[TANK_NONLINEAR_H1 + tank];
    const double c = fmin(fmax(h, lo), hi);
    y[account] += sign * (h - c) * area;
    y[TANK_NONLINEAR_H1 + tank] = c;
}

/* Switches tank i to mode next: counts the event and, when a held mode ends or starts, puts the level
 * exactly on its bound (a root leaves it there only to within the tolerance), booking the difference
 * where that water went (spilled over the rim, or drawn by the disturbance). */
static void switch_mode(tank_model_t *self, double *y, int i, int next, bool count)
{
    const double rim = i == 0 ? self->cfg.rim1_cm : self->cfg.rim2_cm;
    if (next == TANK_NONLINEAR_RIM || self->mode[i] == TANK_NONLINEAR_RIM) {
        clamp_level_into(self, y, i, rim, rim, TANK_NONLINEAR_VS1 + i, 1.0);
    } else {
        clamp_level_into(self, y, i, 0.0, 0.0, TANK_NONLINEAR_VQ1 + i, -1.0);
    }
    if (count) {
        if (next == TANK_NONLINEAR_RIM) {
            self->stats.overflow_events[i]++;
        } else if (next == TANK_NONLINEAR_EMPTY) {
            self->stats.dry_events[i]++;
        } else {
            self->stats.mode_leave_events++;
        }
        self->last_event_t_s = self->t_s;
    }
    self->mode[i] = next;
    self->need_reinit = true;
}

void tank_nonlinear_on_roots(tank_model_t *self, double *y, const int found[TANK_NONLINEAR_N_ROOTS])
{
    for (int i = 0; i < 2; i++) {
        if (self->mode[i] == TANK_NONLINEAR_NORMAL && found[2 * i] > 0) {
            switch_mode(self, y, i, TANK_NONLINEAR_RIM, true);
        } else if (self->mode[i] == TANK_NONLINEAR_NORMAL && found[2 * i + 1] < 0) {
            switch_mode(self, y, i, TANK_NONLINEAR_EMPTY, true);
        } else if ((self->mode[i] == TANK_NONLINEAR_RIM && found[2 * i] < 0) ||
                   (self->mode[i] == TANK_NONLINEAR_EMPTY && found[2 * i] > 0)) {
            switch_mode(self, y, i, TANK_NONLINEAR_NORMAL, true);
        }
    }
}

void tank_nonlinear_settle_modes(tank_model_t *self, double *y, bool count)
{
    const double rim[2] = {self->cfg.rim1_cm, self->cfg.rim2_cm};
    for (int pass = 0; pass < 3; pass++) {
        bool any = false;
        for (int i = 0; i < 2; i++) {
            const flows_t f = flows(self, y[TANK_NONLINEAR_H1], y[TANK_NONLINEAR_H2], y[TANK_NONLINEAR_QP]);
            const double net = i == 0 ? f.net1 : f.net2;
            int next = self->mode[i];
            if (self->mode[i] == TANK_NONLINEAR_NORMAL && y[TANK_NONLINEAR_H1 + i] >= rim[i] && net > 0.0) {
                next = TANK_NONLINEAR_RIM;
            } else if (self->mode[i] == TANK_NONLINEAR_NORMAL && y[TANK_NONLINEAR_H1 + i] <= 0.0 &&
                       net < 0.0) {
                next = TANK_NONLINEAR_EMPTY;
            } else if ((self->mode[i] == TANK_NONLINEAR_RIM && net < 0.0) ||
                       (self->mode[i] == TANK_NONLINEAR_EMPTY && net > 0.0)) {
                next = TANK_NONLINEAR_NORMAL;
            }
            if (next != self->mode[i]) {
                switch_mode(self, y, i, next, count);
                any = true;
            }
        }
        if (!any) {
            break;
        }
    }
}

/* ---- state, tolerances, telemetry -------------------------------------------------------------- */

void tank_nonlinear_initial_state(double *y, double h1_cm, double h2_cm, double qp_cm3s)
{
    y[TANK_NONLINEAR_H1] = h1_cm;
    y[TANK_NONLINEAR_H2] = h2_cm;
    y[TANK_NONLINEAR_QP] = qp_cm3s;
}

void tank_nonlinear_abstol(const tank_model_config_t *cfg, double *tol)
{
    const double amax = fmax(cfg->area1_cm2, cfg->area2_cm2);
    tol[TANK_NONLINEAR_H1] = cfg->atol_cm;
    tol[TANK_NONLINEAR_H2] = cfg->atol_cm;
    tol[TANK_NONLINEAR_QP] = cfg->atol_cm * amax;
    for (int i = TANK_NONLINEAR_VP; i < TANK_NONLINEAR_N_STATE; i++) {
        tol[i] = cfg->atol_cm * amax;
    }
}

void tank_nonlinear_state(const tank_model_t *self, const double *y, tank_model_state_t *out)
{
    const tank_model_config_t *c = &self->cfg;
    const double rim[2] = {c->rim1_cm, c->rim2_cm};
    const double h1 = fmin(fmax(y[TANK_NONLINEAR_H1], 0.0), rim[0]);
    const double h2 = fmin(fmax(y[TANK_NONLINEAR_H2], 0.0), rim[1]);
    /* The flows of the raw state, not of the clamped levels: telemetry reports exactly what the RHS
     * integrates (and what the volume accounts accumulate). */
    const flows_t f = flows(self, y[TANK_NONLINEAR_H1], y[TANK_NONLINEAR_H2], y[TANK_NONLINEAR_QP]);
    out->h1_cm = h1;
    out->h2_cm = h2;
    out->qp_cm3s = y[TANK_NONLINEAR_QP];
    out->q12_cm3s = f.q12;
    out->q1_out_cm3s = f.q1;
    out->q2_out_cm3s = f.q2;
    out->dry1 = self->mode[0] == TANK_NONLINEAR_EMPTY || h1 < c->h_eps_cm;
    out->dry2 = self->mode[1] == TANK_NONLINEAR_EMPTY || h2 < c->h_eps_cm;
    out->overflow1 = self->mode[0] == TANK_NONLINEAR_RIM;
    out->overflow2 = self->mode[1] == TANK_NONLINEAR_RIM;
    out->vol_pumped_cm3 = y[TANK_NONLINEAR_VP];
    out->vol_drained1_cm3 = y[TANK_NONLINEAR_VD1];
    out->vol_drained2_cm3 = y[TANK_NONLINEAR_VD2];
    out->vol_spilled1_cm3 = y[TANK_NONLINEAR_VS1];
    out->vol_spilled2_cm3 = y[TANK_NONLINEAR_VS2];
    out->vol_disturbance1_cm3 = y[TANK_NONLINEAR_VQ1];
    out->vol_disturbance2_cm3 = y[TANK_NONLINEAR_VQ2];
    out->vol_stored_change_cm3 = c->area1_cm2 * (y[TANK_NONLINEAR_H1] - self->h_start[0]) +
                                 c->area2_cm2 * (y[TANK_NONLINEAR_H2] - self->h_start[1]);
}
