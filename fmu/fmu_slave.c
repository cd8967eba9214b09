#include "fmu_slave.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static void fmu_slave_log(fmu_slave_t *self, fmu_slave_status_t status, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void fmu_slave_log(fmu_slave_t *self, fmu_slave_status_t status, const char *fmt, ...)
{
    if (self->log == NULL || (status == FMU_SLAVE_OK && !self->logging_on)) {
        return;
    }
    char text[768];
    va_list ap;
    va_start(ap, fmt);
    if (vsnprintf(text, sizeof text, fmt, ap) < 0) {
        text[0] = '\0';
    }
    va_end(ap);
    self->log(self->log_user, status, status == FMU_SLAVE_OK ? "logCalls" : "logStatusError", text);
}

const char *fmu_slave_state_name(fmu_slave_state_t state)
{
    switch (state) {
    case FMU_SLAVE_INSTANTIATED:
        return "Instantiated";
    case FMU_SLAVE_INIT:
        return "InitializationMode";
    case FMU_SLAVE_STEP:
        return "StepMode";
    case FMU_SLAVE_TERMINATED:
        return "Terminated";
    case FMU_SLAVE_FAILED:
        return "Error";
    }
    return "?";
}

fmu_slave_status_t fmu_slave_refuse(fmu_slave_t *self, const char *call, const char *what)
{
    fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: %s", call, what);
    return FMU_SLAVE_ERROR;
}

static fmu_slave_status_t fmu_slave_wrong_state(fmu_slave_t *self, const char *call, const char *allowed)
{
    fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: not allowed in state %s (allowed in: %s)", call,
                  fmu_slave_state_name(self->state), allowed);
    return FMU_SLAVE_ERROR;
}

static void fmu_slave_starts(fmu_slave_t *self)
{
    for (unsigned i = 0; i < (unsigned)FMU_VARS_COUNT; ++i) {
        const fmu_vars_t *v = fmu_vars_get(i);
        self->value[i] = v->has_start ? v->start : 0.0;
    }
}

/* Outputs before the model runs: the start values. */
static void fmu_slave_initial_outputs(fmu_slave_t *self)
{
    double *x = self->value;
    const double dh = x[FMU_VAR_H1_START] - x[FMU_VAR_H2_START];
    x[FMU_VAR_TIME] = self->start_s;
    x[FMU_VAR_H1] = x[FMU_VAR_H1_START];
    x[FMU_VAR_H2] = x[FMU_VAR_H2_START];
    x[FMU_VAR_QP] = x[FMU_VAR_QP_START];
    x[FMU_VAR_Q12] = x[FMU_VAR_A3] * copysign(sqrt(fabs(dh)), dh);
    x[FMU_VAR_OVERFLOW1] = 0.0;
    x[FMU_VAR_OVERFLOW2] = 0.0;
}

void fmu_slave_init(fmu_slave_t *self, fmu_slave_log_fn log, void *log_user, bool logging_on)
{
    memset(self, 0, sizeof(*self));
    self->log = log;
    self->log_user = log_user;
    self->logging_on = logging_on;
    self->state = FMU_SLAVE_INSTANTIATED;
    fmu_slave_starts(self);
    fmu_slave_initial_outputs(self);
}

void fmu_slave_destroy(fmu_slave_t *self)
{
    if (self->model_up) {
        tank_model_destroy(&self->model);
        self->model_up = false;
    }
}

/* May the variable be set in the current state? NULL if yes, else what is allowed. */
static const char *fmu_slave_settable(const fmu_slave_t *self, const fmu_vars_t *v)
{
    if (v->causality == FMU_VARS_OUTPUT || v->causality == FMU_VARS_INDEPENDENT) {
        return v->causality == FMU_VARS_OUTPUT ? "is an output: it cannot be set"
                                               : "is the independent variable: it cannot be set";
    }
    const bool early = self->state == FMU_SLAVE_INSTANTIATED || self->state == FMU_SLAVE_INIT;
    if (early) {
        return NULL;
    }
    if (self->state == FMU_SLAVE_STEP &&
        (v->causality == FMU_VARS_INPUT || v->variability == FMU_VARS_TUNABLE)) {
        return NULL;
    }
    if (v->causality == FMU_VARS_PARAMETER && v->variability == FMU_VARS_FIXED) {
        return "is a fixed parameter: it can be set only in Instantiated and InitializationMode";
    }
    return "can be set only in Instantiated, InitializationMode and StepMode";
}

/* Checks one value; NULL if it is allowed, else writes the reason into buf. */
static const char *fmu_slave_check_value(const fmu_vars_t *v, double x, char *buf, size_t size)
{
    if (!isfinite(x)) {
        (void)snprintf(buf, size, "must be finite");
        return buf;
    }
    if (v->has_range && (x < v->min || x > v->max)) {
        (void)snprintf(buf, size, "allowed [%g, %g]%s%s", v->min, v->max, v->unit[0] != '\0' ? " " : "",
                       v->unit);
        return buf;
    }
    return NULL;
}

typedef enum { FMU_SLAVE_SET = 0, FMU_SLAVE_GET = 1 } fmu_slave_access_t;

/* The checks every set and get shares: the arguments, the state, each reference and its type. */
static fmu_slave_status_t fmu_slave_check_refs(fmu_slave_t *self, const char *call, const unsigned *vr,
                                               size_t n, const void *values, fmu_vars_type_t type,
                                               fmu_slave_access_t access)
{
    if (n > 0 && (vr == NULL || values == NULL)) {
        return fmu_slave_refuse(self, call, "NULL value reference or value array");
    }
    if (access == FMU_SLAVE_SET && (self->state == FMU_SLAVE_FAILED || self->state == FMU_SLAVE_TERMINATED)) {
        return fmu_slave_wrong_state(self, call, "Instantiated, InitializationMode, StepMode");
    }
    for (size_t i = 0; i < n; ++i) {
        const fmu_vars_t *v = fmu_vars_get(vr[i]);
        if (v == NULL) {
            fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: value reference %u does not exist (allowed 0 .. %u)",
                          call, vr[i], (unsigned)FMU_VARS_COUNT - 1u);
            return FMU_SLAVE_ERROR;
        }
        if (v->type != type) {
            fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: %s (value reference %u) is a %s variable", call,
                          v->name, vr[i], v->type == FMU_VARS_REAL ? "Real/Float64" : "Boolean");
            return FMU_SLAVE_ERROR;
        }
        if (access == FMU_SLAVE_SET) {
            const char *why = fmu_slave_settable(self, v);
            if (why != NULL) {
                fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: %s %s (state %s)", call, v->name, why,
                              fmu_slave_state_name(self->state));
                return FMU_SLAVE_ERROR;
            }
        }
    }
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_set_real(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                      const double *values)
{
    if (fmu_slave_check_refs(self, call, vr, n, values, FMU_VARS_REAL, FMU_SLAVE_SET) != FMU_SLAVE_OK) {
        return FMU_SLAVE_ERROR;
    }
    /* All or nothing: every value is checked before the first is stored. */
    for (size_t i = 0; i < n; ++i) {
        const fmu_vars_t *v = fmu_vars_get(vr[i]);
        char why[128];
        if (fmu_slave_check_value(v, values[i], why, sizeof why) != NULL) {
            fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: %s = %g: %s", call, v->name, values[i], why);
            return FMU_SLAVE_ERROR;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        self->value[vr[i]] = values[i];
    }
    if (self->state != FMU_SLAVE_STEP) {
        fmu_slave_initial_outputs(self);
    }
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_get_real(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                      double *values)
{
    if (fmu_slave_check_refs(self, call, vr, n, values, FMU_VARS_REAL, FMU_SLAVE_GET) != FMU_SLAVE_OK) {
        return FMU_SLAVE_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        values[i] = self->value[vr[i]];
    }
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_set_boolean(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                         const bool *values)
{
    /* Every Boolean of this FMU is an output, so a set can only be refused with its reason. */
    return fmu_slave_check_refs(self, call, vr, n, values, FMU_VARS_BOOLEAN, FMU_SLAVE_SET);
}

fmu_slave_status_t fmu_slave_get_boolean(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                         bool *values)
{
    if (fmu_slave_check_refs(self, call, vr, n, values, FMU_VARS_BOOLEAN, FMU_SLAVE_GET) != FMU_SLAVE_OK) {
        return FMU_SLAVE_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        values[i] = self->value[vr[i]] > 0.5;
    }
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_setup(fmu_slave_t *self, const char *call, double start_s)
{
    if (self->state != FMU_SLAVE_INSTANTIATED) {
        return fmu_slave_wrong_state(self, call, "Instantiated");
    }
    if (!isfinite(start_s)) {
        fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: startTime = %g: must be finite", call, start_s);
        return FMU_SLAVE_ERROR;
    }
    self->start_s = start_s;
    fmu_slave_initial_outputs(self);
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_enter_init(fmu_slave_t *self, const char *call)
{
    if (self->state != FMU_SLAVE_INSTANTIATED) {
        return fmu_slave_wrong_state(self, call, "Instantiated");
    }
    self->state = FMU_SLAVE_INIT;
    fmu_slave_log(self, FMU_SLAVE_OK, "%s: initialization mode", call);
    return FMU_SLAVE_OK;
}

static void fmu_slave_outputs(fmu_slave_t *self)
{
    tank_model_state_t s;
    if (tank_model_state(&self->model, &s) != TANK_MODEL_OK) {
        return; /* only an uninitialised model has no state, and exit_init does not get here then */
    }
    double *x = self->value;
    x[FMU_VAR_TIME] = self->start_s + s.t_s;
    x[FMU_VAR_H1] = s.h1_cm;
    x[FMU_VAR_H2] = s.h2_cm;
    x[FMU_VAR_QP] = s.qp_cm3s;
    x[FMU_VAR_Q12] = s.q12_cm3s;
    x[FMU_VAR_OVERFLOW1] = s.overflow1 ? 1.0 : 0.0;
    x[FMU_VAR_OVERFLOW2] = s.overflow2 ? 1.0 : 0.0;
}

fmu_slave_status_t fmu_slave_exit_init(fmu_slave_t *self, const char *call)
{
    if (self->state != FMU_SLAVE_INIT) {
        return fmu_slave_wrong_state(self, call, "InitializationMode");
    }
    const double *x = self->value;
    const struct {
        fmu_vars_id_t id, limit;
    } bounded[] = {
        {FMU_VAR_H1_START, FMU_VAR_RIM1},
        {FMU_VAR_H2_START, FMU_VAR_RIM2},
        {FMU_VAR_QP_START, FMU_VAR_QMAX},
    };
    for (size_t i = 0; i < sizeof(bounded) / sizeof(bounded[0]); ++i) {
        if (x[bounded[i].id] > x[bounded[i].limit]) {
            const fmu_vars_t *v = fmu_vars_get((unsigned)bounded[i].id);
            const fmu_vars_t *lim = fmu_vars_get((unsigned)bounded[i].limit);
            fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: %s = %g: above %s = %g; allowed 0 .. %s", call, v->name,
                          x[bounded[i].id], lim->name, x[bounded[i].limit], lim->name);
            return FMU_SLAVE_ERROR;
        }
    }
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    cfg.area1_cm2 = x[FMU_VAR_AREA1];
    cfg.area2_cm2 = x[FMU_VAR_AREA2];
    cfg.a1 = x[FMU_VAR_A1];
    cfg.a2 = x[FMU_VAR_A2];
    cfg.a3 = x[FMU_VAR_A3];
    cfg.tc_s = x[FMU_VAR_TC];
    cfg.qmax_cm3s = x[FMU_VAR_QMAX];
    cfg.rim1_cm = x[FMU_VAR_RIM1];
    cfg.rim2_cm = x[FMU_VAR_RIM2];
    cfg.h1_init_cm = x[FMU_VAR_H1_START];
    cfg.h2_init_cm = x[FMU_VAR_H2_START];
    cfg.qp_init_cm3s = x[FMU_VAR_QP_START];
    cfg.rtol = x[FMU_VAR_RTOL];
    cfg.atol_cm = x[FMU_VAR_ATOL];
    tank_error_t err;
    const tank_model_status_t st = tank_model_init(&self->model, &cfg, &err);
    if (st != TANK_MODEL_OK) {
        tank_model_destroy(&self->model);
        fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: the model refused to start: %s: %s", call,
                      tank_model_strerror(st), err.message);
        return FMU_SLAVE_ERROR;
    }
    self->model_up = true;
    self->state = FMU_SLAVE_STEP;
    fmu_slave_outputs(self);
    fmu_slave_log(self, FMU_SLAVE_OK, "%s: step mode at t = %g s", call, self->start_s);
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_do_step(fmu_slave_t *self, const char *call, double t_s, double h_s)
{
    if (self->state != FMU_SLAVE_STEP) {
        return fmu_slave_wrong_state(self, call, "StepMode");
    }
    const double now_s = self->value[FMU_VAR_TIME];
    if (!(h_s > 0.0) || !isfinite(h_s)) {
        fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: communicationStepSize = %g s: allowed > 0", call, h_s);
        return FMU_SLAVE_ERROR;
    }
    if (!isfinite(t_s) || fabs(t_s - now_s) > 1e-9 * fmax(1.0, fabs(now_s))) {
        fmu_slave_log(
            self, FMU_SLAVE_ERROR,
            "%s: currentCommunicationPoint = %.17g s, but the FMU is at t = %.17g s (steps must follow "
            "each other)",
            call, t_s, now_s);
        return FMU_SLAVE_ERROR;
    }
    const double *x = self->value;
    tank_error_t err;
    tank_model_status_t st =
        tank_model_set_coefficients(&self->model, x[FMU_VAR_A1], x[FMU_VAR_A2], x[FMU_VAR_A3], &err);
    if (st == TANK_MODEL_OK) {
        st = tank_model_set_inputs(&self->model, x[FMU_VAR_Q_CMD], x[FMU_VAR_QD1], x[FMU_VAR_QD2], &err);
    }
    if (st == TANK_MODEL_OK) {
        st = tank_model_advance(&self->model, h_s, &err);
    }
    fmu_slave_outputs(self);
    if (st != TANK_MODEL_OK) {
        self->state = FMU_SLAVE_FAILED;
        fmu_slave_log(self, FMU_SLAVE_ERROR, "%s: step from t = %.9g s by %g s failed: %s: %s", call, t_s,
                      h_s, tank_model_strerror(st), err.message);
        return FMU_SLAVE_ERROR;
    }
    /* The model's own time accumulates the steps; the master's communication points are the reference. */
    self->value[FMU_VAR_TIME] = t_s + h_s;
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_terminate(fmu_slave_t *self, const char *call)
{
    if (self->state != FMU_SLAVE_STEP && self->state != FMU_SLAVE_INIT) {
        return fmu_slave_wrong_state(self, call, "InitializationMode, StepMode");
    }
    self->state = FMU_SLAVE_TERMINATED;
    return FMU_SLAVE_OK;
}

fmu_slave_status_t fmu_slave_reset(fmu_slave_t *self, const char *call)
{
    fmu_slave_destroy(self);
    memset(&self->model, 0, sizeof(self->model));
    self->state = FMU_SLAVE_INSTANTIATED;
    self->start_s = 0.0;
    fmu_slave_starts(self);
    fmu_slave_initial_outputs(self);
    fmu_slave_log(self, FMU_SLAVE_OK, "%s: reset to the start values", call);
    return FMU_SLAVE_OK;
}
