/*
 * Coupled two-tank plant on CVODE. Equations, modes and tolerances: tank_model.h and docs/plant_model.md.
 *
 * Nonlinear state vector (10):  H1, H2 [cm], Qp [cm^3/s], then cumulative volumes [cm^3]: pumped,
 * drained1, drained2, spilled1, spilled2, disturbance1, disturbance2. The volume rates are the same
 * flows that enter the level equations, so c^T f = 0 for c = (A1, A2, 0, -1, 1, 1, 1, 1, -1, -1) in every
 * mode: the balance is a linear invariant, kept exactly by BDF/Newton and Adams/fixed point alike.
 *
 * Per tank i a mode: NORMAL, RIM (level held, spill rate = net inflow, which is > 0 while held) or EMPTY
 * (level held, the negative disturbance draws only the net inflow of the other flows). Root functions,
 * two per tank:  NORMAL: g = H - rim (overflow), g = H (dry-out);  RIM/EMPTY: g = net inflow (leave),
 * g = 1 (inactive). Every mode switch ends the CVODE step sequence and restarts with CVodeReInit,
 * because the RHS is discontinuous there.
 *
 * Linear state vector (9): Qp, z, dz/dt, w, dw/dt, h1, then pumped, disturbance1, disturbance2 volumes:
 *   den(z) = Qp - qop + qd1                    eq. (26): qd1 enters tank 1 like the pump flow
 *   den(w) = qd2, h2 = num z + k2 (tau1 w' + w)  eq. (19)/(20) solved for h2/q2 over the paper's den
 *   tau1 h1' = -h1 + k1 (Qp - qop + qd1) + k12 h2   eq. (19) with the total h2
 * where den(x) = den2 x'' + den1 x' + den0 x.
 */
#include "tank_model.h"

#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_version.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

enum { IH1 = 0, IH2, IQP, IVP, IVD1, IVD2, IVS1, IVS2, IVQ1, IVQ2, N_NONLINEAR };
enum {
    LQP = TANK_MODEL_LX_QP,
    LZ = TANK_MODEL_LX_Z,
    LZD = TANK_MODEL_LX_ZD,
    LW = TANK_MODEL_LX_W,
    LWD = TANK_MODEL_LX_WD,
    LH1 = TANK_MODEL_LX_H1,
    LVP = TANK_MODEL_LX_COUNT,
    LVQ1,
    LVQ2,
    N_LINEAR
};
enum { N_STATE_MAX = (int)N_NONLINEAR > (int)N_LINEAR ? (int)N_NONLINEAR : (int)N_LINEAR };
enum { MODE_NORMAL = 0, MODE_RIM = 1, MODE_EMPTY = 2 };
enum { N_ROOTS = 4 };
/* Harvested CVODE counters, see harvest_counters(). */
enum { CB_STEPS = 0, CB_ETF, CB_NNI, CB_NCF, CB_GEV, CB_COUNT };

/* A level more than this many h_eps below zero means the trial step overshot a dry-out root by far:
 * the RHS asks CVODE to retry with a smaller step instead of integrating an unphysical state. */
#define NEG_LEVEL_FACTOR 10.0

static void set_error(tank_model_t *self, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void set_error(tank_model_t *self, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(self->error, sizeof self->error, fmt, ap);
    va_end(ap);
}

static double *yv(const tank_model_t *self)
{
    return N_VGetArrayPointer((N_Vector)self->y);
}

/* CVodeGetReturnFlagName returns a malloc'd string (only ever called on an error path): copy and free. */
typedef struct {
    char text[32];
} flag_name_t;

static flag_name_t flag_name(int flag)
{
    flag_name_t n = {"CV_UNKNOWN"};
    char *s = CVodeGetReturnFlagName(flag);
    if (s != NULL) {
        (void)snprintf(n.text, sizeof n.text, "%s", s);
        free(s);
    }
    return n;
}

/* ---- regularised signed square root ------------------------------------------------------------ */

/* r(x) = sign(x) sqrt(|x|) for |x| >= h; below, the odd quadratic x (3h - |x|) / (2 h^1.5) that matches
 * value and slope at |x| = h and is 0 at 0: C1, bounded slope 1.5/sqrt(h), so Newton sees a finite
 * Jacobian at an empty tank and at equal levels. */
static double rsqrt(double x, double h)
{
    const double ax = fabs(x);
    if (ax >= h) {
        return copysign(sqrt(ax), x);
    }
    return x * (3.0 * h - ax) / (2.0 * h * sqrt(h));
}

static double rsqrt_slope(double x, double h)
{
    const double ax = fabs(x);
    if (ax >= h) {
        return 0.5 / sqrt(ax);
    }
    return (3.0 * h - 2.0 * ax) / (2.0 * h * sqrt(h));
}

/* ---- nonlinear flows --------------------------------------------------------------------------- */

typedef struct {
    double q1, q2, q12;    /* outlet 1, outlet 2, interconnection, cm^3/s */
    double dq1, dq2, dq12; /* their slopes d/dH1, d/dH2, d/d(H1-H2), cm^2/s */
    double net1, net2;     /* net inflow of each tank with the raw disturbances, cm^3/s */
} flows_t;

static flows_t flows(const tank_model_t *self, double h1, double h2, double qp)
{
    const double he = self->cfg.h_eps_cm;
    flows_t f;
    f.q1 = self->a[0] * rsqrt(h1, he);
    f.q2 = self->a[1] * rsqrt(h2, he);
    f.q12 = self->a[2] * rsqrt(h1 - h2, he);
    f.dq1 = self->a[0] * rsqrt_slope(h1, he);
    f.dq2 = self->a[1] * rsqrt_slope(h2, he);
    f.dq12 = self->a[2] * rsqrt_slope(h1 - h2, he);
    f.net1 = qp - f.q1 - f.q12 + self->qd[0];
    f.net2 = f.q12 - f.q2 + self->qd[1];
    return f;
}

static void nonlinear_rhs(const tank_model_t *self, const double *y, double *dy)
{
    const flows_t f = flows(self, y[IH1], y[IH2], y[IQP]);
    const double area[2] = {self->cfg.area1_cm2, self->cfg.area2_cm2};
    const double net[2] = {f.net1, f.net2};
    dy[IQP] = (self->qc - y[IQP]) / self->cfg.tc_s;
    dy[IVP] = y[IQP];
    dy[IVD1] = f.q1;
    dy[IVD2] = f.q2;
    for (int i = 0; i < 2; i++) {
        double dh = net[i] / area[i];
        double spill = 0.0;
        double dist = self->qd[i];
        if (self->mode[i] == MODE_RIM) {
            spill = net[i];
            dh = 0.0;
        } else if (self->mode[i] == MODE_EMPTY) {
            dist = self->qd[i] - net[i];
            dh = 0.0;
        }
        dy[IH1 + i] = dh;
        dy[IVS1 + i] = spill;
        dy[IVQ1 + i] = dist;
    }
}

/* Jacobian of nonlinear_rhs, written into a column-major accessor through set(). */
typedef void (*jac_set_fn)(void *m, int row, int col, double v);

static void nonlinear_jac(const tank_model_t *self, const double *y, jac_set_fn set, void *m)
{
    const flows_t f = flows(self, y[IH1], y[IH2], y[IQP]);
    const double area[2] = {self->cfg.area1_cm2, self->cfg.area2_cm2};
    /* d net_i / d(H1, H2, Qp) */
    const double dnet[2][3] = {{-f.dq1 - f.dq12, f.dq12, 1.0}, {f.dq12, -f.dq12 - f.dq2, 0.0}};
    set(m, IQP, IQP, -1.0 / self->cfg.tc_s);
    set(m, IVP, IQP, 1.0);
    set(m, IVD1, IH1, f.dq1);
    set(m, IVD2, IH2, f.dq2);
    for (int i = 0; i < 2; i++) {
        for (int j = 0; j < 3; j++) {
            const double d = dnet[i][j];
            if (self->mode[i] == MODE_NORMAL) {
                set(m, IH1 + i, j, d / area[i]);
            } else if (self->mode[i] == MODE_RIM) {
                set(m, IVS1 + i, j, d);
            } else {
                set(m, IVQ1 + i, j, -d);
            }
        }
    }
}

/* ---- linear plant (eq. 26, 19, 20, 25) --------------------------------------------------------- */

/* h2 = H2 - H2op: the pump/qd1 part num*z plus the qd2 part K2 (tau1 w' + w). */
static double linear_h2(const tank_model_linear_config_t *l, const double *y)
{
    return l->num_cm_s_cm3 * y[LZ] + l->k2_s_cm2 * (l->tau1_s * y[LWD] + y[LW]);
}

static void linear_rhs(const tank_model_t *self, const double *y, double *dy)
{
    const tank_model_linear_config_t *l = &self->cfg.linear;
    /* Tank 1's inflow deviation: qd1 is water poured into tank 1, indistinguishable from pump flow. */
    const double q1 = y[LQP] - l->qop_cm3s + self->qd[0];
    dy[LQP] = (self->qc - y[LQP]) / self->cfg.tc_s;
    dy[LZ] = y[LZD];
    dy[LZD] = (q1 - l->den1_s * y[LZD] - l->den0 * y[LZ]) / l->den2_s2;
    dy[LW] = y[LWD];
    dy[LWD] = (self->qd[1] - l->den1_s * y[LWD] - l->den0 * y[LW]) / l->den2_s2;
    dy[LH1] = (-y[LH1] + l->k1_s_cm2 * q1 + l->k12 * linear_h2(l, y)) / l->tau1_s;
    dy[LVP] = y[LQP];
    dy[LVQ1] = self->qd[0];
    dy[LVQ2] = self->qd[1];
}

static void linear_jac(const tank_model_t *self, jac_set_fn set, void *m)
{
    const tank_model_linear_config_t *l = &self->cfg.linear;
    set(m, LQP, LQP, -1.0 / self->cfg.tc_s);
    set(m, LZ, LZD, 1.0);
    set(m, LZD, LQP, 1.0 / l->den2_s2);
    set(m, LZD, LZ, -l->den0 / l->den2_s2);
    set(m, LZD, LZD, -l->den1_s / l->den2_s2);
    set(m, LW, LWD, 1.0);
    set(m, LWD, LW, -l->den0 / l->den2_s2);
    set(m, LWD, LWD, -l->den1_s / l->den2_s2);
    set(m, LH1, LQP, l->k1_s_cm2 / l->tau1_s);
    set(m, LH1, LZ, l->k12 * l->num_cm_s_cm3 / l->tau1_s);
    set(m, LH1, LW, l->k12 * l->k2_s_cm2 / l->tau1_s);
    set(m, LH1, LWD, l->k12 * l->k2_s_cm2);
    set(m, LH1, LH1, -1.0 / l->tau1_s);
    set(m, LVP, LQP, 1.0);
}

/* ---- CVODE callbacks --------------------------------------------------------------------------- */

static int cv_rhs(sunrealtype t, N_Vector yvec, N_Vector ydot, void *user)
{
    (void)t;
    tank_model_t *self = user;
    const double *y = N_VGetArrayPointer(yvec);
    double *dy = N_VGetArrayPointer(ydot);
    self->stats.rhs_evals++;
    for (int i = 0; i < self->n_state; i++) {
        if (!isfinite(y[i])) {
            return -1; /* a NaN/inf state cannot be repaired by a smaller step */
        }
    }
    if (self->cfg.kind == TANK_MODEL_LINEAR_PAPER) {
        linear_rhs(self, y, dy);
        return 0;
    }
    const double neg_limit = -NEG_LEVEL_FACTOR * self->cfg.h_eps_cm;
    if (y[IH1] < neg_limit || y[IH2] < neg_limit) {
        return 1;
    }
    nonlinear_rhs(self, y, dy);
    return 0;
}

static void dense_set(void *m, int row, int col, double v)
{
    SUNMatrix mat = m;
    SM_ELEMENT_D(mat, row, col) = v;
}

static int cv_jac(sunrealtype t, N_Vector yvec, N_Vector fy, SUNMatrix jac, void *user, N_Vector tmp1,
                  N_Vector tmp2, N_Vector tmp3)
{
    (void)t;
    (void)fy;
    (void)tmp1;
    (void)tmp2;
    (void)tmp3;
    tank_model_t *self = user;
    self->stats.jac_evals++;
    if (SUNMatZero(jac) != SUNMAT_SUCCESS) {
        return -1;
    }
    if (self->cfg.kind == TANK_MODEL_LINEAR_PAPER) {
        linear_jac(self, dense_set, jac);
    } else {
        nonlinear_jac(self, N_VGetArrayPointer(yvec), dense_set, jac);
    }
    return 0;
}

static int cv_roots(sunrealtype t, N_Vector yvec, sunrealtype *g, void *user)
{
    (void)t;
    const tank_model_t *self = user;
    const double *y = N_VGetArrayPointer(yvec);
    const flows_t f = flows(self, y[IH1], y[IH2], y[IQP]);
    const double net[2] = {f.net1, f.net2};
    const double rim[2] = {self->cfg.rim1_cm, self->cfg.rim2_cm};
    for (int i = 0; i < 2; i++) {
        if (self->mode[i] == MODE_NORMAL) {
            g[2 * i] = y[IH1 + i] - rim[i];
            g[2 * i + 1] = y[IH1 + i];
        } else {
            g[2 * i] = net[i];
            g[2 * i + 1] = 1.0;
        }
    }
    return 0;
}

/* CVODE's own messages go into the instance instead of stderr; the status code carries the flag name. */
static void cv_err_handler(int code, const char *module, const char *function, char *msg, void *user)
{
    tank_model_t *self = user;
    set_error(self, "%s (CVODE %s/%s): %s", flag_name(code).text, module, function, msg);
}

/* ---- configuration ----------------------------------------------------------------------------- */

void tank_model_default_config(tank_model_config_t *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->kind = TANK_MODEL_NONLINEAR;
    cfg->integrator = TANK_MODEL_ADAMS_FIXED_POINT;
    cfg->area1_cm2 = 32.0;
    cfg->area2_cm2 = 32.0;
    cfg->a1 = 14.3;
    cfg->a2 = 14.3;
    cfg->a3 = 20.0;
    cfg->tc_s = 1.0;
    cfg->qmax_cm3s = 300.0;
    cfg->rim1_cm = 30.0;
    cfg->rim2_cm = 30.0;
    cfg->h_eps_cm = 1e-3;
    cfg->h1_init_cm = 0.0;
    cfg->h2_init_cm = 0.0;
    cfg->qp_init_cm3s = 0.0;
    cfg->rtol = 1e-8;
    cfg->atol_cm = 1e-10;
    cfg->max_steps_per_advance = 100000;
    cfg->max_events_per_advance = 1000;
    cfg->linear.h1op_cm = 13.60;
    cfg->linear.h2op_cm = 9.0;
    cfg->linear.qop_cm3s = 95.64;
    cfg->linear.num_cm_s_cm3 = 0.045;
    cfg->linear.den2_s2 = 46.159;
    cfg->linear.den1_s = 13.645;
    cfg->linear.den0 = 0.65295;
    cfg->linear.tau1_s = 7.445;
    cfg->linear.k1_s_cm2 = 0.23267;
    cfg->linear.k12 = 0.6453;
    cfg->linear.k2_s_cm2 = 0.1939;
}

typedef struct {
    const char *name;
    double value, lo, hi;
    bool lo_open; /* value must be > lo instead of >= lo */
} range_check_t;

static void put_msg(char *msg, size_t len, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

static void put_msg(char *msg, size_t len, const char *fmt, ...)
{
    if (msg == NULL || len == 0) {
        return;
    }
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(msg, len, fmt, ap);
    va_end(ap);
}

tank_model_status_t tank_model_config_check(const tank_model_config_t *cfg, char *msg, size_t msg_len)
{
    if (cfg == NULL) {
        put_msg(msg, msg_len, "config is NULL");
        return TANK_MODEL_ERR_CONFIG;
    }
    if (cfg->kind != TANK_MODEL_NONLINEAR && cfg->kind != TANK_MODEL_LINEAR_PAPER) {
        put_msg(msg, msg_len, "kind = %d: allowed nonlinear (0) or linear_paper (1)", (int)cfg->kind);
        return TANK_MODEL_ERR_CONFIG;
    }
    if (cfg->integrator != TANK_MODEL_BDF_NEWTON_DENSE && cfg->integrator != TANK_MODEL_ADAMS_FIXED_POINT) {
        put_msg(msg, msg_len, "integrator = %d: allowed bdf (0) or adams (1)", (int)cfg->integrator);
        return TANK_MODEL_ERR_CONFIG;
    }
    const tank_model_linear_config_t *l = &cfg->linear;
    const bool linear = cfg->kind == TANK_MODEL_LINEAR_PAPER;
    const range_check_t checks[] = {
        {"area1_cm2", cfg->area1_cm2, 0.0, 1e6, true},
        {"area2_cm2", cfg->area2_cm2, 0.0, 1e6, true},
        {"a1", cfg->a1, 0.0, 1e4, false},
        {"a2", cfg->a2, 0.0, 1e4, false},
        {"a3", cfg->a3, 0.0, 1e4, false},
        {"tc_s", cfg->tc_s, 0.0, 1e4, true},
        {"qmax_cm3s", cfg->qmax_cm3s, 0.0, 1e7, true},
        {"rim1_cm", cfg->rim1_cm, 0.0, 1e4, true},
        {"rim2_cm", cfg->rim2_cm, 0.0, 1e4, true},
        {"h_eps_cm", cfg->h_eps_cm, 0.0, 0.1, true},
        {"h1_init_cm", cfg->h1_init_cm, 0.0, cfg->rim1_cm, false},
        {"h2_init_cm", cfg->h2_init_cm, 0.0, cfg->rim2_cm, false},
        {"qp_init_cm3s", cfg->qp_init_cm3s, 0.0, cfg->qmax_cm3s, false},
        {"rtol", cfg->rtol, 1e-12, 1e-2, false},
        {"atol_cm", cfg->atol_cm, 1e-14, 1.0, false},
    };
    /* The linear plant's parameters are only checked when that plant is selected. */
    const range_check_t linear_checks[] = {
        {"linear.h1op_cm", l->h1op_cm, 0.0, cfg->rim1_cm, false},
        {"linear.h2op_cm", l->h2op_cm, 0.0, cfg->rim2_cm, false},
        {"linear.qop_cm3s", l->qop_cm3s, 0.0, cfg->qmax_cm3s, false},
        {"linear.num_cm_s_cm3", l->num_cm_s_cm3, 0.0, 1e3, true},
        {"linear.den2_s2", l->den2_s2, 0.0, 1e8, true},
        {"linear.den1_s", l->den1_s, 0.0, 1e8, true},
        {"linear.den0", l->den0, 0.0, 1e8, true},
        {"linear.tau1_s", l->tau1_s, 0.0, 1e6, true},
        {"linear.k1_s_cm2", l->k1_s_cm2, 0.0, 1e3, false},
        {"linear.k12", l->k12, 0.0, 1e3, false},
        {"linear.k2_s_cm2", l->k2_s_cm2, 0.0, 1e3, false},
    };
    const size_t n_common = sizeof checks / sizeof checks[0];
    const size_t n_all = n_common + (linear ? sizeof linear_checks / sizeof linear_checks[0] : 0);
    for (size_t i = 0; i < n_all; i++) {
        const range_check_t *c = i < n_common ? &checks[i] : &linear_checks[i - n_common];
        const bool low_ok = c->lo_open ? c->value > c->lo : c->value >= c->lo;
        if (!isfinite(c->value) || !low_ok || c->value > c->hi) {
            put_msg(msg, msg_len, "%s = %g: allowed %s%g, %g]", c->name, c->value, c->lo_open ? "(" : "[",
                    c->lo, c->hi);
            return TANK_MODEL_ERR_CONFIG;
        }
    }
    if (cfg->max_steps_per_advance < 1) {
        put_msg(msg, msg_len, "max_steps_per_advance = %ld: allowed >= 1", cfg->max_steps_per_advance);
        return TANK_MODEL_ERR_CONFIG;
    }
    if (cfg->max_events_per_advance < 1) {
        put_msg(msg, msg_len, "max_events_per_advance = %d: allowed >= 1", cfg->max_events_per_advance);
        return TANK_MODEL_ERR_CONFIG;
    }
    put_msg(msg, msg_len, "%s", "");
    return TANK_MODEL_OK;
}

/* ---- solver bookkeeping ------------------------------------------------------------------------ */

static tank_model_status_t cv_fail(tank_model_t *self, const char *call, int flag)
{
    /* Keep CVODE's own detail if its error handler just wrote one for this flag. */
    const flag_name_t name = flag_name(flag);
    if (strstr(self->error, name.text) == NULL) {
        set_error(self, "%s failed: %s (%d)", call, name.text, flag);
    }
    return TANK_MODEL_ERR_SOLVER;
}

/* CVodeReInit zeroes CVODE's counters: add them to the running totals first. */
static tank_model_status_t harvest_counters(tank_model_t *self)
{
    long v[CB_COUNT] = {0};
    int flag = CVodeGetNumSteps(self->cvode_mem, &v[CB_STEPS]);
    if (flag == CV_SUCCESS) {
        flag = CVodeGetNumErrTestFails(self->cvode_mem, &v[CB_ETF]);
    }
    if (flag == CV_SUCCESS) {
        flag = CVodeGetNumNonlinSolvIters(self->cvode_mem, &v[CB_NNI]);
    }
    if (flag == CV_SUCCESS) {
        flag = CVodeGetNumNonlinSolvConvFails(self->cvode_mem, &v[CB_NCF]);
    }
    if (flag == CV_SUCCESS && self->cfg.kind == TANK_MODEL_NONLINEAR) {
        flag = CVodeGetNumGEvals(self->cvode_mem, &v[CB_GEV]);
    }
    if (flag != CV_SUCCESS) {
        return cv_fail(self, "CVodeGet counters", flag);
    }
    for (int i = 0; i < CB_COUNT; i++) {
        self->cv_base[i] += (uint64_t)v[i];
    }
    return TANK_MODEL_OK;
}

static void clamp_level_into(tank_model_t *self, int tank, double lo, double hi, int account, double sign)
{
    /* Moves the tiny excursion a root leaves (within the tolerance) into a volume account, so the
     * balance stays exact while the held level is exactly at its bound. */
    double *y = yv(self);
    const double area = tank == 0 ? self->cfg.area1_cm2 : self->cfg.area2_cm2;
    const double h = y[IH1 + tank];
    const double c = fmin(fmax(h, lo), hi);
    y[account] += sign * (h - c) * area;
    y[IH1 + tank] = c;
}

/* Switches tank i to mode next: counts the event and, when a held mode ends or starts, puts the level
 * exactly on its bound (a root leaves it there only to within the tolerance), booking the difference
 * where that water went (spilled over the rim, or drawn by the disturbance). */
static void switch_mode(tank_model_t *self, int i, int next, bool count)
{
    const double rim = i == 0 ? self->cfg.rim1_cm : self->cfg.rim2_cm;
    if (next == MODE_RIM || self->mode[i] == MODE_RIM) {
        clamp_level_into(self, i, rim, rim, IVS1 + i, 1.0);
    } else {
        clamp_level_into(self, i, 0.0, 0.0, IVQ1 + i, -1.0);
    }
    if (count) {
        if (next == MODE_RIM) {
            self->stats.overflow_events[i]++;
        } else if (next == MODE_EMPTY) {
            self->stats.dry_events[i]++;
        } else {
            self->stats.mode_leave_events++;
        }
        self->last_event_t_s = self->t_s;
    }
    self->mode[i] = next;
    self->need_reinit = true;
}

/* After an input or coefficient jump (or at a start) a tank may be on a bound with a net flow that
 * no root saw change sign: bring each mode in line with the state and the new inputs. */
static void settle_modes(tank_model_t *self, bool count)
{
    if (self->cfg.kind != TANK_MODEL_NONLINEAR) {
        return;
    }
    const double rim[2] = {self->cfg.rim1_cm, self->cfg.rim2_cm};
    for (int pass = 0; pass < 3; pass++) {
        bool any = false;
        for (int i = 0; i < 2; i++) {
            const double *y = yv(self);
            const flows_t f = flows(self, y[IH1], y[IH2], y[IQP]);
            const double net = i == 0 ? f.net1 : f.net2;
            int next = self->mode[i];
            if (self->mode[i] == MODE_NORMAL && y[IH1 + i] >= rim[i] && net > 0.0) {
                next = MODE_RIM;
            } else if (self->mode[i] == MODE_NORMAL && y[IH1 + i] <= 0.0 && net < 0.0) {
                next = MODE_EMPTY;
            } else if ((self->mode[i] == MODE_RIM && net < 0.0) ||
                       (self->mode[i] == MODE_EMPTY && net > 0.0)) {
                next = MODE_NORMAL;
            }
            if (next != self->mode[i]) {
                switch_mode(self, i, next, count);
                any = true;
            }
        }
        if (!any) {
            break;
        }
    }
}

/* Only the crossing direction that means an event is reported: NORMAL H - rim rising (overflow) and
 * H falling (dry-out); RIM net inflow falling (leave the rim); EMPTY net inflow rising (refill). */
static tank_model_status_t set_root_directions(tank_model_t *self)
{
    int dir[N_ROOTS];
    for (int i = 0; i < 2; i++) {
        dir[2 * i] = self->mode[i] == MODE_RIM ? -1 : 1;
        dir[2 * i + 1] = -1;
    }
    const int flag = CVodeSetRootDirection(self->cvode_mem, dir);
    return flag == CV_SUCCESS ? TANK_MODEL_OK : cv_fail(self, "CVodeSetRootDirection", flag);
}

static tank_model_status_t reinit(tank_model_t *self)
{
    tank_model_status_t st = harvest_counters(self);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    const int flag = CVodeReInit(self->cvode_mem, self->t_s, (N_Vector)self->y);
    if (flag != CV_SUCCESS) {
        return cv_fail(self, "CVodeReInit", flag);
    }
    if (self->cfg.kind == TANK_MODEL_NONLINEAR) {
        st = set_root_directions(self);
        if (st != TANK_MODEL_OK) {
            return st;
        }
    }
    self->stats.reinits++;
    self->need_reinit = false;
    return TANK_MODEL_OK;
}

static void load_initial_state(tank_model_t *self, double h1, double h2, double qp)
{
    double *y = yv(self);
    memset(y, 0, sizeof(double) * (size_t)self->n_state);
    self->h_start[0] = h1;
    self->h_start[1] = h2;
    if (self->cfg.kind == TANK_MODEL_LINEAR_PAPER) {
        const tank_model_linear_config_t *l = &self->cfg.linear;
        y[LQP] = qp;
        /* The whole level offset goes to the pump part: a reset is a steady state without disturbance
         * (the qd2 states w, dw/dt start at 0), from which a held qd1/qd2 then moves the levels. */
        y[LZ] = (h2 - l->h2op_cm) / l->num_cm_s_cm3;
        y[LH1] = h1 - l->h1op_cm;
    } else {
        y[IH1] = h1;
        y[IH2] = h2;
        y[IQP] = qp;
    }
    self->t_s = 0.0;
    self->mode[0] = MODE_NORMAL;
    self->mode[1] = MODE_NORMAL;
    self->last_event_t_s = -1.0;
    self->faulted = false;
    self->need_reinit = true;
    settle_modes(self, false);
}

/* ---- life cycle -------------------------------------------------------------------------------- */

void tank_model_destroy(tank_model_t *self)
{
    if (self == NULL) {
        return;
    }
    if (self->cvode_mem != NULL) {
        CVodeFree(&self->cvode_mem);
    }
    if (self->linsol != NULL) {
        (void)SUNLinSolFree((SUNLinearSolver)self->linsol);
    }
    if (self->nonlinsol != NULL) {
        (void)SUNNonlinSolFree((SUNNonlinearSolver)self->nonlinsol);
    }
    if (self->jac_matrix != NULL) {
        SUNMatDestroy((SUNMatrix)self->jac_matrix);
    }
    if (self->abstol != NULL) {
        N_VDestroy((N_Vector)self->abstol);
    }
    if (self->y != NULL) {
        N_VDestroy((N_Vector)self->y);
    }
    if (self->sunctx != NULL) {
        SUNContext ctx = self->sunctx;
        (void)SUNContext_Free(&ctx);
    }
    self->cvode_mem = NULL;
    self->linsol = NULL;
    self->nonlinsol = NULL;
    self->jac_matrix = NULL;
    self->abstol = NULL;
    self->y = NULL;
    self->sunctx = NULL;
    self->initialised = false;
}

static tank_model_status_t alloc_fail(tank_model_t *self, const char *what)
{
    set_error(self, "%s returned NULL (out of memory)", what);
    tank_model_destroy(self);
    return TANK_MODEL_ERR_ALLOC;
}

static tank_model_status_t init_fail(tank_model_t *self, const char *call, int flag)
{
    (void)cv_fail(self, call, flag);
    tank_model_destroy(self);
    return TANK_MODEL_ERR_SOLVER;
}

static void fill_abstol(tank_model_t *self)
{
    /* Flows and volumes get absolute tolerances that mean the same level error: a flow error of
     * atol*A/1 s, a volume error of atol*A. The volume states then never limit the step size. */
    double *tol = N_VGetArrayPointer((N_Vector)self->abstol);
    const tank_model_config_t *c = &self->cfg;
    const double amax = fmax(c->area1_cm2, c->area2_cm2);
    if (c->kind == TANK_MODEL_LINEAR_PAPER) {
        tol[LQP] = c->atol_cm * amax;
        tol[LZ] = c->atol_cm / c->linear.num_cm_s_cm3;
        tol[LZD] = c->atol_cm / c->linear.num_cm_s_cm3;
        /* w, dw/dt are flows (cm^3/s) seen through K2 (1 + tau1) in h2; with K2 = 0 they are not seen at
         * all and get a flow's tolerance. */
        const double w_gain = fmax(c->linear.k2_s_cm2 * (1.0 + c->linear.tau1_s), 1.0 / amax);
        tol[LW] = c->atol_cm / w_gain;
        tol[LWD] = c->atol_cm / w_gain;
        tol[LH1] = c->atol_cm;
        tol[LVP] = c->atol_cm * amax;
        tol[LVQ1] = c->atol_cm * amax;
        tol[LVQ2] = c->atol_cm * amax;
        return;
    }
    tol[IH1] = c->atol_cm;
    tol[IH2] = c->atol_cm;
    tol[IQP] = c->atol_cm * amax;
    for (int i = IVP; i < N_NONLINEAR; i++) {
        tol[i] = c->atol_cm * amax;
    }
}

/* CVODE's linear solver interface allocates its saved Jacobian at the first CVode call. One throwaway
 * step here moves that allocation to start-up; the state, time and counters are then put back. */
static int warm_up(tank_model_t *self)
{
    double saved[N_STATE_MAX];
    double *y = yv(self);
    memcpy(saved, y, sizeof(double) * (size_t)self->n_state);
    sunrealtype t_ret = 0.0;
    int flag = CVode(self->cvode_mem, 1e-6, (N_Vector)self->y, &t_ret, CV_ONE_STEP);
    if (flag < 0) {
        return flag;
    }
    memcpy(y, saved, sizeof(double) * (size_t)self->n_state);
    flag = CVodeReInit(self->cvode_mem, 0.0, (N_Vector)self->y);
    memset(&self->stats, 0, sizeof self->stats);
    return flag;
}

tank_model_status_t tank_model_init(tank_model_t *self, const tank_model_config_t *cfg)
{
    memset(self, 0, sizeof *self);
    if (tank_model_config_check(cfg, self->error, sizeof self->error) != TANK_MODEL_OK) {
        return TANK_MODEL_ERR_CONFIG;
    }
    self->cfg = *cfg;
    self->n_state = cfg->kind == TANK_MODEL_LINEAR_PAPER ? N_LINEAR : N_NONLINEAR;
    self->a[0] = cfg->a1;
    self->a[1] = cfg->a2;
    self->a[2] = cfg->a3;
    self->qc = cfg->qp_init_cm3s;

    SUNContext ctx = NULL;
#if SUNDIALS_VERSION_MAJOR >= 7
    int flag = SUNContext_Create(SUN_COMM_NULL, &ctx);
#else
    int flag = SUNContext_Create(NULL, &ctx);
#endif
    if (flag != 0 || ctx == NULL) {
        return alloc_fail(self, "SUNContext_Create");
    }
    self->sunctx = ctx;
    self->y = N_VNew_Serial(self->n_state, ctx);
    if (self->y == NULL) {
        return alloc_fail(self, "N_VNew_Serial(y)");
    }
    self->abstol = N_VNew_Serial(self->n_state, ctx);
    if (self->abstol == NULL) {
        return alloc_fail(self, "N_VNew_Serial(abstol)");
    }
    fill_abstol(self);
    load_initial_state(self, cfg->h1_init_cm, cfg->h2_init_cm, cfg->qp_init_cm3s);

    const bool bdf = cfg->integrator == TANK_MODEL_BDF_NEWTON_DENSE;
    self->cvode_mem = CVodeCreate(bdf ? CV_BDF : CV_ADAMS, ctx);
    if (self->cvode_mem == NULL) {
        return alloc_fail(self, "CVodeCreate");
    }
    flag = CVodeSetErrHandlerFn(self->cvode_mem, cv_err_handler, self);
    if (flag != CV_SUCCESS) {
        return init_fail(self, "CVodeSetErrHandlerFn", flag);
    }
    flag = CVodeInit(self->cvode_mem, cv_rhs, 0.0, (N_Vector)self->y);
    if (flag != CV_SUCCESS) {
        return init_fail(self, "CVodeInit", flag);
    }
    flag = CVodeSetUserData(self->cvode_mem, self);
    if (flag != CV_SUCCESS) {
        return init_fail(self, "CVodeSetUserData", flag);
    }
    flag = CVodeSVtolerances(self->cvode_mem, cfg->rtol, (N_Vector)self->abstol);
    if (flag != CV_SUCCESS) {
        return init_fail(self, "CVodeSVtolerances", flag);
    }
    flag = CVodeSetMaxNumSteps(self->cvode_mem, cfg->max_steps_per_advance);
    if (flag != CV_SUCCESS) {
        return init_fail(self, "CVodeSetMaxNumSteps", flag);
    }
    if (bdf) {
        self->jac_matrix = SUNDenseMatrix(self->n_state, self->n_state, ctx);
        if (self->jac_matrix == NULL) {
            return alloc_fail(self, "SUNDenseMatrix");
        }
        self->linsol = SUNLinSol_Dense((N_Vector)self->y, (SUNMatrix)self->jac_matrix, ctx);
        if (self->linsol == NULL) {
            return alloc_fail(self, "SUNLinSol_Dense");
        }
        flag =
            CVodeSetLinearSolver(self->cvode_mem, (SUNLinearSolver)self->linsol, (SUNMatrix)self->jac_matrix);
        if (flag != CVLS_SUCCESS) {
            return init_fail(self, "CVodeSetLinearSolver", flag);
        }
        flag = CVodeSetJacFn(self->cvode_mem, cv_jac);
        if (flag != CVLS_SUCCESS) {
            return init_fail(self, "CVodeSetJacFn", flag);
        }
    } else {
        self->nonlinsol = SUNNonlinSol_FixedPoint((N_Vector)self->y, 0, ctx);
        if (self->nonlinsol == NULL) {
            return alloc_fail(self, "SUNNonlinSol_FixedPoint");
        }
        flag = CVodeSetNonlinearSolver(self->cvode_mem, (SUNNonlinearSolver)self->nonlinsol);
        if (flag != CV_SUCCESS) {
            return init_fail(self, "CVodeSetNonlinearSolver", flag);
        }
    }
    if (cfg->kind == TANK_MODEL_NONLINEAR) {
        flag = CVodeRootInit(self->cvode_mem, N_ROOTS, cv_roots);
        if (flag != CV_SUCCESS) {
            return init_fail(self, "CVodeRootInit", flag);
        }
        flag = CVodeSetNoInactiveRootWarn(self->cvode_mem);
        if (flag != CV_SUCCESS) {
            return init_fail(self, "CVodeSetNoInactiveRootWarn", flag);
        }
    }
    flag = warm_up(self);
    if (flag != CV_SUCCESS) {
        return init_fail(self, "CVode (start-up step)", flag);
    }
    self->initialised = true;
    self->error[0] = '\0';
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_reset(tank_model_t *self, double h1_cm, double h2_cm, double qp_cm3s)
{
    if (self == NULL || !self->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    if (!(h1_cm >= 0.0 && h1_cm <= self->cfg.rim1_cm) || !(h2_cm >= 0.0 && h2_cm <= self->cfg.rim2_cm) ||
        !(qp_cm3s >= 0.0 && qp_cm3s <= self->cfg.qmax_cm3s)) {
        set_error(self,
                  "reset(h1 = %g, h2 = %g, qp = %g): allowed h1 in [0, %g] cm, h2 in [0, %g] cm, qp in [0, "
                  "%g] cm^3/s",
                  h1_cm, h2_cm, qp_cm3s, self->cfg.rim1_cm, self->cfg.rim2_cm, self->cfg.qmax_cm3s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    load_initial_state(self, h1_cm, h2_cm, qp_cm3s);
    self->error[0] = '\0';
    return TANK_MODEL_OK;
}

/* ---- inputs and integration -------------------------------------------------------------------- */

tank_model_status_t tank_model_set_inputs(tank_model_t *self, double qc_cm3s, double qd1_cm3s,
                                          double qd2_cm3s)
{
    if (self == NULL || !self->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    if (!isfinite(qc_cm3s) || !isfinite(qd1_cm3s) || !isfinite(qd2_cm3s)) {
        set_error(self, "set_inputs(qc = %g, qd1 = %g, qd2 = %g): every flow must be finite (cm^3/s)",
                  qc_cm3s, qd1_cm3s, qd2_cm3s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    const double qc = fmin(fmax(qc_cm3s, 0.0), self->cfg.qmax_cm3s);
    self->qc_clamped = qc != qc_cm3s;
    if (self->qc_clamped) {
        self->stats.qc_clamps++;
    }
    if (qc != self->qc || qd1_cm3s != self->qd[0] || qd2_cm3s != self->qd[1]) {
        self->qc = qc;
        self->qd[0] = qd1_cm3s;
        self->qd[1] = qd2_cm3s;
        self->need_reinit = true;
    }
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_set_coefficients(tank_model_t *self, double a1, double a2, double a3)
{
    if (self == NULL || !self->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    const double a[3] = {a1, a2, a3};
    for (int i = 0; i < 3; i++) {
        if (!isfinite(a[i]) || a[i] < 0.0 || a[i] > 1e4) {
            set_error(self, "set_coefficients: a%d = %g: allowed [0, 1e4] cm^(5/2)/s", i + 1, a[i]);
            self->stats.input_rejects++;
            return TANK_MODEL_ERR_INPUT;
        }
    }
    for (int i = 0; i < 3; i++) {
        if (a[i] != self->a[i]) {
            self->a[i] = a[i];
            self->need_reinit = true;
        }
    }
    return TANK_MODEL_OK;
}

static tank_model_status_t fault(tank_model_t *self, tank_model_status_t st)
{
    self->faulted = true;
    return st;
}

/* The root directions (set_root_directions) make every reported root a real event for its mode. The
 * switch does not look at the sign of the net inflow: at a leave root it is zero to within round-off. */
static tank_model_status_t handle_roots(tank_model_t *self)
{
    int found[N_ROOTS] = {0};
    const int flag = CVodeGetRootInfo(self->cvode_mem, found);
    if (flag != CV_SUCCESS) {
        return cv_fail(self, "CVodeGetRootInfo", flag);
    }
    for (int i = 0; i < 2; i++) {
        if (self->mode[i] == MODE_NORMAL && found[2 * i] > 0) {
            switch_mode(self, i, MODE_RIM, true);
        } else if (self->mode[i] == MODE_NORMAL && found[2 * i + 1] < 0) {
            switch_mode(self, i, MODE_EMPTY, true);
        } else if ((self->mode[i] == MODE_RIM && found[2 * i] < 0) ||
                   (self->mode[i] == MODE_EMPTY && found[2 * i] > 0)) {
            switch_mode(self, i, MODE_NORMAL, true);
        }
    }
    self->need_reinit = true;
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_advance(tank_model_t *self, double dt_s)
{
    if (self == NULL || !self->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    if (self->faulted) {
        return TANK_MODEL_ERR_FAULTED;
    }
    if (!(dt_s > 0.0 && dt_s <= 1e6)) {
        set_error(self, "advance(dt = %g s): allowed (0, 1e6] s", dt_s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    self->stats.advances++;
    const double t_end = self->t_s + dt_s;
    /* Closer than this to t_end counts as there: CVODE cannot take a step of round-off size. */
    const double t_eps = 1e-12 * fmax(1.0, fabs(t_end));
    if (self->need_reinit) {
        settle_modes(self, true);
    }
    int events = 0;
    while (t_end - self->t_s > t_eps) {
        if (self->need_reinit) {
            const tank_model_status_t st = reinit(self);
            if (st != TANK_MODEL_OK) {
                return fault(self, st);
            }
        }
        int flag = CVodeSetStopTime(self->cvode_mem, t_end);
        if (flag != CV_SUCCESS) {
            return fault(self, cv_fail(self, "CVodeSetStopTime", flag));
        }
        sunrealtype t_ret = self->t_s;
        flag = CVode(self->cvode_mem, t_end, (N_Vector)self->y, &t_ret, CV_NORMAL);
        if (flag < 0) {
            return fault(self, cv_fail(self, "CVode", flag));
        }
        self->t_s = t_ret;
        if (flag == CV_ROOT_RETURN) {
            if (++events > self->cfg.max_events_per_advance) {
                set_error(self,
                          "advance: more than max_events_per_advance = %d mode switches before t = %g s",
                          self->cfg.max_events_per_advance, self->t_s);
                return fault(self, TANK_MODEL_ERR_EVENTS);
            }
            const tank_model_status_t st = handle_roots(self);
            if (st != TANK_MODEL_OK) {
                return fault(self, st);
            }
        }
    }
    self->t_s = t_end;
    return TANK_MODEL_OK;
}

/* ---- outputs ----------------------------------------------------------------------------------- */

tank_model_status_t tank_model_state(const tank_model_t *self, tank_model_state_t *out)
{
    if (self == NULL || !self->initialised || out == NULL) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    const double *y = yv(self);
    const tank_model_config_t *c = &self->cfg;
    memset(out, 0, sizeof *out);
    out->t_s = self->t_s;
    out->qc_cm3s = self->qc;
    out->qc_clamped = self->qc_clamped;
    out->last_event_t_s = self->last_event_t_s;
    if (c->kind == TANK_MODEL_LINEAR_PAPER) {
        const tank_model_linear_config_t *l = &c->linear;
        const double h1 = y[LH1];
        const double h2 = linear_h2(l, y);
        const double d1 = l->h1op_cm - l->h2op_cm;
        const double slope12 = d1 > 0.0 ? self->a[2] / (2.0 * sqrt(d1)) : 0.0;
        out->h1_cm = l->h1op_cm + h1;
        out->h2_cm = l->h2op_cm + h2;
        out->qp_cm3s = y[LQP];
        out->q12_cm3s = self->a[2] * rsqrt(d1, c->h_eps_cm) + slope12 * (h1 - h2);
        out->q1_out_cm3s = self->a[0] * rsqrt(out->h1_cm, c->h_eps_cm);
        out->q2_out_cm3s = self->a[1] * rsqrt(out->h2_cm, c->h_eps_cm);
        /* The linear model has no edges; the flags say it left the physical range. */
        out->dry1 = out->h1_cm < 0.0;
        out->dry2 = out->h2_cm < 0.0;
        out->overflow1 = out->h1_cm > c->rim1_cm;
        out->overflow2 = out->h2_cm > c->rim2_cm;
        out->vol_pumped_cm3 = y[LVP];
        out->vol_disturbance1_cm3 = y[LVQ1];
        out->vol_disturbance2_cm3 = y[LVQ2];
        out->vol_stored_change_cm3 =
            c->area1_cm2 * (out->h1_cm - self->h_start[0]) + c->area2_cm2 * (out->h2_cm - self->h_start[1]);
        return TANK_MODEL_OK;
    }
    const double rim[2] = {c->rim1_cm, c->rim2_cm};
    const double h1 = fmin(fmax(y[IH1], 0.0), rim[0]);
    const double h2 = fmin(fmax(y[IH2], 0.0), rim[1]);
    /* The flows of the raw state, not of the clamped levels: telemetry reports exactly what the RHS
     * integrates (and what the volume accounts accumulate). */
    const flows_t f = flows(self, y[IH1], y[IH2], y[IQP]);
    out->h1_cm = h1;
    out->h2_cm = h2;
    out->qp_cm3s = y[IQP];
    out->q12_cm3s = f.q12;
    out->q1_out_cm3s = f.q1;
    out->q2_out_cm3s = f.q2;
    out->dry1 = self->mode[0] == MODE_EMPTY || h1 < c->h_eps_cm;
    out->dry2 = self->mode[1] == MODE_EMPTY || h2 < c->h_eps_cm;
    out->overflow1 = self->mode[0] == MODE_RIM;
    out->overflow2 = self->mode[1] == MODE_RIM;
    out->vol_pumped_cm3 = y[IVP];
    out->vol_drained1_cm3 = y[IVD1];
    out->vol_drained2_cm3 = y[IVD2];
    out->vol_spilled1_cm3 = y[IVS1];
    out->vol_spilled2_cm3 = y[IVS2];
    out->vol_disturbance1_cm3 = y[IVQ1];
    out->vol_disturbance2_cm3 = y[IVQ2];
    out->vol_stored_change_cm3 =
        c->area1_cm2 * (y[IH1] - self->h_start[0]) + c->area2_cm2 * (y[IH2] - self->h_start[1]);
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_stats(const tank_model_t *self, tank_model_stats_t *out)
{
    if (self == NULL || !self->initialised || out == NULL) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    *out = self->stats;
    long v[CB_COUNT] = {0};
    /* Counters since the last CVodeReInit; a failing getter only means none to add. */
    if (CVodeGetNumSteps(self->cvode_mem, &v[CB_STEPS]) != CV_SUCCESS ||
        CVodeGetNumErrTestFails(self->cvode_mem, &v[CB_ETF]) != CV_SUCCESS ||
        CVodeGetNumNonlinSolvIters(self->cvode_mem, &v[CB_NNI]) != CV_SUCCESS ||
        CVodeGetNumNonlinSolvConvFails(self->cvode_mem, &v[CB_NCF]) != CV_SUCCESS ||
        (self->cfg.kind == TANK_MODEL_NONLINEAR &&
         CVodeGetNumGEvals(self->cvode_mem, &v[CB_GEV]) != CV_SUCCESS)) {
        memset(v, 0, sizeof v);
    }
    out->steps = self->cv_base[CB_STEPS] + (uint64_t)v[CB_STEPS];
    out->err_test_fails = self->cv_base[CB_ETF] + (uint64_t)v[CB_ETF];
    out->nonlin_iters = self->cv_base[CB_NNI] + (uint64_t)v[CB_NNI];
    out->nonlin_conv_fails = self->cv_base[CB_NCF] + (uint64_t)v[CB_NCF];
    out->root_fn_evals = self->cv_base[CB_GEV] + (uint64_t)v[CB_GEV];
    return TANK_MODEL_OK;
}

const char *tank_model_last_error(const tank_model_t *self)
{
    return self == NULL ? "tank_model_t is NULL" : self->error;
}

const char *tank_model_strerror(tank_model_status_t status)
{
    switch (status) {
    case TANK_MODEL_OK:
        return "TANK_MODEL_OK: success";
    case TANK_MODEL_ERR_CONFIG:
        return "TANK_MODEL_ERR_CONFIG: bad configuration value";
    case TANK_MODEL_ERR_INPUT:
        return "TANK_MODEL_ERR_INPUT: input value rejected (not finite or out of range)";
    case TANK_MODEL_ERR_ALLOC:
        return "TANK_MODEL_ERR_ALLOC: SUNDIALS allocation failed";
    case TANK_MODEL_ERR_SOLVER:
        return "TANK_MODEL_ERR_SOLVER: CVODE integration failed";
    case TANK_MODEL_ERR_EVENTS:
        return "TANK_MODEL_ERR_EVENTS: too many mode switches in one advance";
    case TANK_MODEL_ERR_FAULTED:
        return "TANK_MODEL_ERR_FAULTED: model faulted earlier, reset it";
    case TANK_MODEL_ERR_NOT_INIT:
        return "TANK_MODEL_ERR_NOT_INIT: model not initialised";
    case TANK_MODEL_ERR_KIND:
        return "TANK_MODEL_ERR_KIND: not available for this plant kind (nonlinear/linear)";
    case TANK_MODEL_ERR_UNREACHABLE:
        return "TANK_MODEL_ERR_UNREACHABLE: steady state not reachable";
    }
    return "unknown tank_model status";
}

/* ---- analysis helpers -------------------------------------------------------------------------- */

static void array_set(void *m, int row, int col, double v)
{
    if (row < 3 && col < 3) {
        double(*jac)[3] = m;
        jac[row][col] = v;
    }
}

/* A copy of the nonlinear instance with both tanks in NORMAL mode: the analysis helpers see the plain
 * equations, whatever mode the running plant is in. */
static tank_model_status_t normal_mode_copy(const tank_model_t *self, tank_model_t *normal)
{
    if (self == NULL || !self->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    if (self->cfg.kind != TANK_MODEL_NONLINEAR) {
        return TANK_MODEL_ERR_KIND;
    }
    *normal = *self;
    normal->mode[0] = MODE_NORMAL;
    normal->mode[1] = MODE_NORMAL;
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_rhs(const tank_model_t *self, const double x[3], double dxdt[3])
{
    tank_model_t normal;
    const tank_model_status_t st = normal_mode_copy(self, &normal);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    double y[N_NONLINEAR] = {x[0], x[1], x[2]};
    double dy[N_NONLINEAR] = {0};
    nonlinear_rhs(&normal, y, dy);
    dxdt[0] = dy[IH1];
    dxdt[1] = dy[IH2];
    dxdt[2] = dy[IQP];
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_jacobian(const tank_model_t *self, const double x[3], double jac[3][3])
{
    tank_model_t normal;
    const tank_model_status_t st = normal_mode_copy(self, &normal);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    const double y[N_NONLINEAR] = {x[0], x[1], x[2]};
    memset(jac, 0, sizeof(double) * 9);
    nonlinear_jac(&normal, y, array_set, jac);
    return TANK_MODEL_OK;
}

static tank_model_status_t linear_instance(const tank_model_t *self)
{
    if (self == NULL || !self->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    return self->cfg.kind == TANK_MODEL_LINEAR_PAPER ? TANK_MODEL_OK : TANK_MODEL_ERR_KIND;
}

tank_model_status_t tank_model_linear_rhs(const tank_model_t *self, const double x[TANK_MODEL_LX_COUNT],
                                          double dxdt[TANK_MODEL_LX_COUNT])
{
    const tank_model_status_t st = linear_instance(self);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    double y[N_LINEAR] = {0};
    double dy[N_LINEAR] = {0};
    memcpy(y, x, sizeof(double) * TANK_MODEL_LX_COUNT);
    linear_rhs(self, y, dy);
    memcpy(dxdt, dy, sizeof(double) * TANK_MODEL_LX_COUNT);
    return TANK_MODEL_OK;
}

static void linear_array_set(void *m, int row, int col, double v)
{
    if (row < TANK_MODEL_LX_COUNT && col < TANK_MODEL_LX_COUNT) {
        double(*jac)[TANK_MODEL_LX_COUNT] = m;
        jac[row][col] = v;
    }
}

tank_model_status_t tank_model_linear_jacobian(const tank_model_t *self,
                                               double jac[TANK_MODEL_LX_COUNT][TANK_MODEL_LX_COUNT])
{
    const tank_model_status_t st = linear_instance(self);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    memset(jac, 0, sizeof(double) * TANK_MODEL_LX_COUNT * TANK_MODEL_LX_COUNT);
    linear_jac(self, linear_array_set, jac);
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_steady_state(const tank_model_config_t *cfg, double h2_cm, double *h1_cm,
                                            double *qp_cm3s)
{
    if (tank_model_config_check(cfg, NULL, 0) != TANK_MODEL_OK || h1_cm == NULL || qp_cm3s == NULL ||
        !(h2_cm >= 0.0 && h2_cm <= cfg->rim2_cm)) {
        return TANK_MODEL_ERR_CONFIG;
    }
    double h1 = 0.0;
    double qp = 0.0;
    if (cfg->kind == TANK_MODEL_LINEAR_PAPER) {
        const tank_model_linear_config_t *l = &cfg->linear;
        const double dh2 = h2_cm - l->h2op_cm;
        qp = l->qop_cm3s + l->den0 / l->num_cm_s_cm3 * dh2;
        h1 = l->h1op_cm + l->k1_s_cm2 * (qp - l->qop_cm3s) + l->k12 * dh2;
    } else {
        if (h2_cm > 0.0 && cfg->a3 <= 0.0) {
            return TANK_MODEL_ERR_UNREACHABLE;
        }
        const double ratio = cfg->a3 > 0.0 ? cfg->a2 / cfg->a3 : 0.0;
        h1 = h2_cm * (1.0 + ratio * ratio);
        qp = cfg->a1 * sqrt(h1) + cfg->a2 * sqrt(h2_cm);
    }
    if (qp < 0.0 || qp > cfg->qmax_cm3s || h1 < 0.0 || h1 > cfg->rim1_cm) {
        return TANK_MODEL_ERR_UNREACHABLE;
    }
    *h1_cm = h1;
    *qp_cm3s = qp;
    return TANK_MODEL_OK;
}
