/*
 * The CVODE driver of the coupled two-tank plant and the public API of tank_model.h: configuration,
 * SUNDIALS set-up and teardown, inputs, integration over one sample period with the restarts at input
 * jumps and mode switches, state and counters. The equations are in tank_nonlinear.c (the rig) and
 * tank_linear.c (the paper's eq. (26)+(19)+(25)); this file calls them through the CVODE callbacks.
 * Equations, modes and tolerances: tank_model.h, tank_nonlinear.h, tank_linear.h and docs/plant_model.md.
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

#include "tank_linear.h"
#include "tank_nonlinear.h"
#include "tank_nvector.h"

enum {
    N_STATE_MAX = (int)TANK_NONLINEAR_N_STATE > (int)TANK_LINEAR_N_STATE ? (int)TANK_NONLINEAR_N_STATE
                                                                         : (int)TANK_LINEAR_N_STATE
};
/* Harvested CVODE counters, see harvest_counters(). */
enum { CB_STEPS = 0, CB_ETF, CB_NNI, CB_NCF, CB_GEV, CB_COUNT };

static void set_error(tank_model_t *self, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* The detail goes to the err of the call in progress (self->call_err, NULL when the caller wants none). */
static void set_error(tank_model_t *self, const char *fmt, ...)
{
    if (self->call_err == NULL) {
        return;
    }
    char text[TANK_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    if (vsnprintf(text, sizeof text, fmt, ap) < 0) {
        text[0] = '\0';
    }
    va_end(ap);
    tank_error_set(self->call_err, "%s", text);
}

/* Every public call that can fail lends its err to the instance for its duration, so that CVODE's error
 * handler (which only gets the instance) can write there too. */
static void begin_call(tank_model_t *self, tank_error_t *err)
{
    tank_error_clear(err);
    self->call_err = err;
}

static tank_model_status_t end_call(tank_model_t *self, tank_model_status_t st)
{
    self->call_err = NULL;
    return st;
}

/* NOT_INIT and FAULTED carry no more detail than their status text. */
static tank_model_status_t refuse(tank_error_t *err, const char *call, tank_model_status_t st)
{
    tank_error_set(err, "%s: %s", call, tank_model_strerror(st));
    return st;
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
        tank_linear_rhs(self, y, dy);
        return 0;
    }
    if (!tank_nonlinear_admissible(self, y)) {
        return 1; /* recoverable: CVODE retries with a smaller step */
    }
    tank_nonlinear_rhs(self, y, dy);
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
        tank_linear_jacobian(self, dense_set, jac);
    } else {
        tank_nonlinear_jacobian(self, N_VGetArrayPointer(yvec), dense_set, jac);
    }
    return 0;
}

static int cv_roots(sunrealtype t, N_Vector yvec, sunrealtype *g, void *user)
{
    (void)t;
    tank_nonlinear_roots(user, N_VGetArrayPointer(yvec), g);
    return 0;
}

/* CVODE's own error messages go to the caller's err instead of stderr; the status code carries the flag
 * name. Warnings (code >= 0) are not failures and are dropped. */
static void cv_err_handler(int code, const char *module, const char *function, char *msg, void *user)
{
    tank_model_t *self = user;
    if (code >= 0) {
        return;
    }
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

tank_model_status_t tank_model_config_check(const tank_model_config_t *cfg, tank_error_t *err)
{
    if (cfg == NULL) {
        tank_error_set(err, "config is NULL");
        return TANK_MODEL_ERR_CONFIG;
    }
    if (cfg->kind != TANK_MODEL_NONLINEAR && cfg->kind != TANK_MODEL_LINEAR_PAPER) {
        tank_error_set(err, "kind = %d: allowed nonlinear (0) or linear_paper (1)", (int)cfg->kind);
        return TANK_MODEL_ERR_CONFIG;
    }
    if (cfg->integrator != TANK_MODEL_BDF_NEWTON_DENSE && cfg->integrator != TANK_MODEL_ADAMS_FIXED_POINT) {
        tank_error_set(err, "integrator = %d: allowed bdf (0) or adams (1)", (int)cfg->integrator);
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
            tank_error_set(err, "%s = %g: allowed %s%g, %g]", c->name, c->value, c->lo_open ? "(" : "[",
                           c->lo, c->hi);
            return TANK_MODEL_ERR_CONFIG;
        }
    }
    if (cfg->max_steps_per_advance < 1) {
        tank_error_set(err, "max_steps_per_advance = %ld: allowed >= 1", cfg->max_steps_per_advance);
        return TANK_MODEL_ERR_CONFIG;
    }
    if (cfg->max_events_per_advance < 1) {
        tank_error_set(err, "max_events_per_advance = %d: allowed >= 1", cfg->max_events_per_advance);
        return TANK_MODEL_ERR_CONFIG;
    }
    tank_error_clear(err);
    return TANK_MODEL_OK;
}

/* ---- solver bookkeeping ------------------------------------------------------------------------ */

static tank_model_status_t cv_fail(tank_model_t *self, const char *call, int flag)
{
    /* Keep CVODE's own detail if its error handler just wrote one for this flag. */
    const flag_name_t name = flag_name(flag);
    if (self->call_err == NULL || strstr(self->call_err->message, name.text) == NULL) {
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

/* After an input or coefficient jump (or at a start): modes in line with the state (tank_nonlinear.h). */
static void settle_modes(tank_model_t *self, bool count)
{
    if (self->cfg.kind == TANK_MODEL_NONLINEAR) {
        tank_nonlinear_settle_modes(self, yv(self), count);
    }
}

/* Only the crossing direction that means an event is reported (tank_nonlinear_root_directions). */
static tank_model_status_t set_root_directions(tank_model_t *self)
{
    int dir[TANK_NONLINEAR_N_ROOTS];
    tank_nonlinear_root_directions(self, dir);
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
        tank_linear_initial_state(&self->cfg, y, h1, h2, qp);
    } else {
        tank_nonlinear_initial_state(y, h1, h2, qp);
    }
    self->t_s = 0.0;
    self->mode[0] = TANK_NONLINEAR_NORMAL;
    self->mode[1] = TANK_NONLINEAR_NORMAL;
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
    double *tol = N_VGetArrayPointer((N_Vector)self->abstol);
    if (self->cfg.kind == TANK_MODEL_LINEAR_PAPER) {
        tank_linear_abstol(&self->cfg, tol);
    } else {
        tank_nonlinear_abstol(&self->cfg, tol);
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

static tank_model_status_t init_instance(tank_model_t *self, const tank_model_config_t *cfg)
{
    if (tank_model_config_check(cfg, self->call_err) != TANK_MODEL_OK) {
        return TANK_MODEL_ERR_CONFIG;
    }
    self->cfg = *cfg;
    self->n_state = cfg->kind == TANK_MODEL_LINEAR_PAPER ? TANK_LINEAR_N_STATE : TANK_NONLINEAR_N_STATE;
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
    /* Before CVodeInit: CVODE's and the nonlinear solver's work vectors are clones of y and inherit it. */
    if (tank_nvector_use_fast_ops((N_Vector)self->y) != 0) {
        set_error(self, "tank_nvector_use_fast_ops: N_VNew_Serial gave no serial vector");
        tank_model_destroy(self);
        return TANK_MODEL_ERR_SOLVER;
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
        flag = CVodeRootInit(self->cvode_mem, TANK_NONLINEAR_N_ROOTS, cv_roots);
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
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_init(tank_model_t *self, const tank_model_config_t *cfg, tank_error_t *err)
{
    memset(self, 0, sizeof *self);
    begin_call(self, err);
    return end_call(self, init_instance(self, cfg));
}

tank_model_status_t tank_model_reset(tank_model_t *self, double h1_cm, double h2_cm, double qp_cm3s,
                                     tank_error_t *err)
{
    if (self == NULL || !self->initialised) {
        return refuse(err, "reset", TANK_MODEL_ERR_NOT_INIT);
    }
    if (!(h1_cm >= 0.0 && h1_cm <= self->cfg.rim1_cm) || !(h2_cm >= 0.0 && h2_cm <= self->cfg.rim2_cm) ||
        !(qp_cm3s >= 0.0 && qp_cm3s <= self->cfg.qmax_cm3s)) {
        tank_error_set(
            err,
            "reset(h1 = %g, h2 = %g, qp = %g): allowed h1 in [0, %g] cm, h2 in [0, %g] cm, qp in [0, "
            "%g] cm^3/s",
            h1_cm, h2_cm, qp_cm3s, self->cfg.rim1_cm, self->cfg.rim2_cm, self->cfg.qmax_cm3s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    load_initial_state(self, h1_cm, h2_cm, qp_cm3s);
    return TANK_MODEL_OK;
}

/* ---- inputs and integration -------------------------------------------------------------------- */

/* a != b without == on doubles (-Wfloat-equal): an exact change test is what is meant, so only a value
 * that really differs (or a NaN) counts, exactly as != would. */
static bool changed(double a, double b)
{
    return islessgreater(a, b) || isunordered(a, b);
}

tank_model_status_t tank_model_set_inputs(tank_model_t *self, double qc_cm3s, double qd1_cm3s,
                                          double qd2_cm3s, tank_error_t *err)
{
    if (self == NULL || !self->initialised) {
        return refuse(err, "set_inputs", TANK_MODEL_ERR_NOT_INIT);
    }
    if (!isfinite(qc_cm3s) || !isfinite(qd1_cm3s) || !isfinite(qd2_cm3s)) {
        tank_error_set(err, "set_inputs(qc = %g, qd1 = %g, qd2 = %g): every flow must be finite (cm^3/s)",
                       qc_cm3s, qd1_cm3s, qd2_cm3s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    const double qc = fmin(fmax(qc_cm3s, 0.0), self->cfg.qmax_cm3s);
    self->qc_clamped = changed(qc, qc_cm3s);
    if (self->qc_clamped) {
        self->stats.qc_clamps++;
    }
    if (changed(qc, self->qc) || changed(qd1_cm3s, self->qd[0]) || changed(qd2_cm3s, self->qd[1])) {
        self->qc = qc;
        self->qd[0] = qd1_cm3s;
        self->qd[1] = qd2_cm3s;
        self->need_reinit = true;
    }
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_set_coefficients(tank_model_t *self, double a1, double a2, double a3,
                                                tank_error_t *err)
{
    if (self == NULL || !self->initialised) {
        return refuse(err, "set_coefficients", TANK_MODEL_ERR_NOT_INIT);
    }
    const double a[3] = {a1, a2, a3};
    for (int i = 0; i < 3; i++) {
        if (!isfinite(a[i]) || a[i] < 0.0 || a[i] > 1e4) {
            tank_error_set(err, "set_coefficients: a%d = %g: allowed [0, 1e4] cm^(5/2)/s", i + 1, a[i]);
            self->stats.input_rejects++;
            return TANK_MODEL_ERR_INPUT;
        }
    }
    for (int i = 0; i < 3; i++) {
        if (changed(a[i], self->a[i])) {
            self->a[i] = a[i];
            self->need_reinit = true;
        }
    }
    return TANK_MODEL_OK;
}

tank_model_status_t tank_model_set_pump_tc(tank_model_t *self, double tc_s, tank_error_t *err)
{
    if (self == NULL || !self->initialised) {
        return refuse(err, "set_pump_tc", TANK_MODEL_ERR_NOT_INIT);
    }
    if (!isfinite(tc_s) || tc_s <= 0.0 || tc_s > 1e4) {
        tank_error_set(err, "set_pump_tc: tc = %g: allowed (0, 1e4] s", tc_s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    if (changed(tc_s, self->cfg.tc_s)) {
        self->cfg.tc_s = tc_s;
        self->need_reinit = true;
    }
    return TANK_MODEL_OK;
}

static tank_model_status_t fault(tank_model_t *self, tank_model_status_t st)
{
    self->faulted = true;
    return st;
}

/* A root return: the modes of the tanks whose roots were found switch (tank_nonlinear_on_roots). */
static tank_model_status_t handle_roots(tank_model_t *self)
{
    int found[TANK_NONLINEAR_N_ROOTS] = {0};
    const int flag = CVodeGetRootInfo(self->cvode_mem, found);
    if (flag != CV_SUCCESS) {
        return cv_fail(self, "CVodeGetRootInfo", flag);
    }
    tank_nonlinear_on_roots(self, yv(self), found);
    self->need_reinit = true;
    return TANK_MODEL_OK;
}

static tank_model_status_t integrate(tank_model_t *self, double dt_s, double stop_t_s);

tank_model_status_t tank_model_advance(tank_model_t *self, double dt_s, tank_error_t *err)
{
    if (self == NULL || !self->initialised) {
        return refuse(err, "advance", TANK_MODEL_ERR_NOT_INIT);
    }
    if (self->faulted) {
        return refuse(err, "advance", TANK_MODEL_ERR_FAULTED);
    }
    if (!(dt_s > 0.0 && dt_s <= 1e6)) {
        tank_error_set(err, "advance(dt = %g s): allowed (0, 1e6] s", dt_s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    begin_call(self, err);
    return end_call(self, integrate(self, dt_s, 0.0));
}

tank_model_status_t tank_model_advance_within(tank_model_t *self, double dt_s, double stop_t_s,
                                              tank_error_t *err)
{
    if (self == NULL || !self->initialised) {
        return refuse(err, "advance", TANK_MODEL_ERR_NOT_INIT);
    }
    if (self->faulted) {
        return refuse(err, "advance", TANK_MODEL_ERR_FAULTED);
    }
    if (!(dt_s > 0.0 && dt_s <= 1e6) || !isfinite(stop_t_s)) {
        tank_error_set(err, "advance(dt = %g s, stop at %g s): allowed 0 < dt <= 1e6 s, a finite stop time",
                       dt_s, stop_t_s);
        self->stats.input_rejects++;
        return TANK_MODEL_ERR_INPUT;
    }
    begin_call(self, err);
    /* The first call that really steps past t + dt_s tightens the tolerances; until then this is
     * tank_model_advance (an input changing at every sample never gets here). */
    if (!self->dense_tolerances && stop_t_s > self->t_s + dt_s) {
        fill_abstol(self);
        N_VScale(0.1, (N_Vector)self->abstol, (N_Vector)self->abstol);
        const int flag = CVodeSVtolerances(self->cvode_mem, 0.1 * self->cfg.rtol, (N_Vector)self->abstol);
        if (flag != CV_SUCCESS) {
            return end_call(self, fault(self, cv_fail(self, "CVodeSVtolerances", flag)));
        }
        self->dense_tolerances = true;
    }
    return end_call(self, integrate(self, dt_s, stop_t_s));
}

/* Integrates t -> t + dt_s (dt_s checked) through every mode switch on the way, stepping no further than
 * the model time stop_t_s, or exactly to t + dt_s if stop_t_s is not beyond it. */
static tank_model_status_t integrate(tank_model_t *self, double dt_s, double stop_t_s)
{
    self->stats.advances++;
    const double t_end = self->t_s + dt_s;
    const double t_stop = stop_t_s > t_end ? stop_t_s : t_end;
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
        int flag = CVodeSetStopTime(self->cvode_mem, t_stop);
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
        tank_linear_state(self, y, out);
    } else {
        tank_nonlinear_state(self, y, out);
    }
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
