#include "fuzzy_pid.h"

#include <math.h>
#include <stddef.h>

void fuzzy_pid_default_config(fuzzy_pid_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    pid_default_config(&cfg->pid);
    cfg->pid.deriv = PID_DERIV_ON_MEASUREMENT;
    cfg->pid.filter_tf_s = FUZZY_PID_DERIV_FILTER_S;
    cfg->pid.b = 0.85;
    /* With b < 1 the integral carries Kp (1 - b) r on top of the pump flow (0.15 * 140 * 30 cm = 630
     * cm^3/s at most with the shipped FIS and the 30 cm setpoint limit), so its limits must be wider than
     * the output's; windup is handled by the clamping anti-windup instead. */
    cfg->pid.integral_auto = false;
    cfg->pid.integral_min = -FUZZY_PID_INTEGRAL_LIMIT;
    cfg->pid.integral_max = FUZZY_PID_INTEGRAL_LIMIT;
    cfg->pid.c = 0.0;
    cfg->pid.antiwindup = PID_AW_CLAMPING;
    cfg->fis = NULL;
    cfg->ge = 1.0;
    cfg->gce = 1.0;
    cfg->ce_filter_tf_s = 0.5;
    cfg->ki_min = 1.0;
    cfg->retune = PID_RETUNE_ERROR_POSITIONAL;
    cfg->gains_mode = FUZZY_PID_GAINS_ABSOLUTE;
    cfg->e_scale_min_cm = 1.0;
    cfg->ce_time_s = 10.0;
}

const char *fuzzy_pid_strerror(fuzzy_pid_status_t status)
{
    switch (status) {
    case FUZZY_PID_OK:
        return "ok";
    case FUZZY_PID_ERR_NULL:
        return "NULL argument (is the fuzzy system loaded?)";
    case FUZZY_PID_ERR_PID:
        return "invalid PID configuration or retune mode";
    case FUZZY_PID_ERR_FIS:
        return "invalid fuzzy system";
    case FUZZY_PID_ERR_SHAPE:
        return "the fuzzy system must have 2 inputs (E cm, CE cm/s) and 3 outputs (Kp, Ki, Kd)";
    case FUZZY_PID_ERR_GAINS:
        return "the Kp, Ki and Kd output ranges must not include negative gains nor gains above the bounds "
               "of "
               "the pump range";
    case FUZZY_PID_ERR_SCALING:
        return "ge and gce: input scaling gains must be finite and > 0";
    case FUZZY_PID_ERR_CE_FILTER:
        return "ce_filter_tf_s: CE filter time constant must be finite and >= 0 s";
    case FUZZY_PID_ERR_KI_MIN:
        return "ki_min: the Ki floor must be finite and > 0 (integral action is never switched off)";
    case FUZZY_PID_ERR_INPUT:
        return "setpoint or measurement is not finite; output held";
    case FUZZY_PID_ERR_RELATIVE:
        return "gains_mode must be ABSOLUTE or RELATIVE; RELATIVE needs e_scale_min_cm > 0 cm and ce_time_s "
               "> 0 s";
    case FUZZY_PID_ERR_BASE:
        return "base gains must be finite and >= 0";
    }
    return "unknown fuzzy_pid status";
}

static fuzzy_pid_status_t fail(tank_error_t *err, fuzzy_pid_status_t st)
{
    tank_error_set(err, "%s", fuzzy_pid_strerror(st));
    return st;
}

fuzzy_pid_status_t fuzzy_pid_init(fuzzy_pid_t *self, const fuzzy_pid_config_t *cfg, tank_error_t *err)
{
    tank_error_clear(err);
    if (self == NULL || cfg == NULL || cfg->fis == NULL) {
        return fail(err, FUZZY_PID_ERR_NULL);
    }
    if (!isfinite(cfg->ge) || cfg->ge <= 0.0 || !isfinite(cfg->gce) || cfg->gce <= 0.0) {
        return fail(err, FUZZY_PID_ERR_SCALING);
    }
    if (!isfinite(cfg->ce_filter_tf_s) || cfg->ce_filter_tf_s < 0.0) {
        return fail(err, FUZZY_PID_ERR_CE_FILTER);
    }
    if (!isfinite(cfg->ki_min) || cfg->ki_min <= 0.0) {
        return fail(err, FUZZY_PID_ERR_KI_MIN);
    }
    const bool relative = cfg->gains_mode == FUZZY_PID_GAINS_RELATIVE;
    if ((!relative && cfg->gains_mode != FUZZY_PID_GAINS_ABSOLUTE) ||
        (relative && (!(isfinite(cfg->e_scale_min_cm) && cfg->e_scale_min_cm > 0.0) ||
                      !(isfinite(cfg->ce_time_s) && cfg->ce_time_s > 0.0)))) {
        return fail(err, FUZZY_PID_ERR_RELATIVE);
    }
    if (cfg->retune != PID_RETUNE_KEEP_INTEGRAL && cfg->retune != PID_RETUNE_BUMPLESS &&
        cfg->retune != PID_RETUNE_ERROR_POSITIONAL) {
        tank_error_set(err, "retune = %d: allowed 0 (keep integral), 1 (bumpless), 2 (error positional)",
                       (int)cfg->retune);
        return FUZZY_PID_ERR_PID;
    }
    if (fuzzy_validate(cfg->fis, err) != FUZZY_OK) {
        return FUZZY_PID_ERR_FIS;
    }
    if (cfg->fis->num_inputs != 2 || cfg->fis->num_outputs != 3) {
        return fail(err, FUZZY_PID_ERR_SHAPE);
    }
    for (size_t o = 0; o < 3; o++) {
        if (cfg->fis->outputs[o].min < 0.0) {
            return fail(err, FUZZY_PID_ERR_GAINS);
        }
    }
    const pid_status_t pst = pid_init(&self->pid, &cfg->pid);
    if (pst != PID_OK) {
        tank_error_set(err, "%s", pid_strerror(pst));
        return FUZZY_PID_ERR_PID;
    }
    /* Gains beyond what the pump range can use make the loop bang-bang (fuzzy_pid.h, "Gain bounds"). The
     * output limits are valid here (pid_init checked them). */
    const double span = cfg->pid.out_max - cfg->pid.out_min;
    const double bound[3] = {
        relative ? FUZZY_PID_FACTOR_MAX : span / FUZZY_PID_GAIN_ERROR_CM,
        relative ? FUZZY_PID_FACTOR_MAX : span / (FUZZY_PID_GAIN_ERROR_CM * FUZZY_PID_GAIN_TIME_S),
        relative ? FUZZY_PID_FACTOR_MAX : span * FUZZY_PID_GAIN_TIME_S / FUZZY_PID_GAIN_ERROR_CM,
    };
    for (size_t o = 0; o < 3; o++) {
        const fuzzy_variable_t *v = &cfg->fis->outputs[o];
        if (!(v->max <= bound[o])) {
            if (relative) {
                tank_error_set(
                    err,
                    "[Output%zu] '%s' Range=[%g %g]: a factor on the base gain above %g; allowed: max "
                    "<= %g",
                    o + 1, v->name, v->min, v->max, bound[o], bound[o]);
            } else {
                tank_error_set(
                    err,
                    "[Output%zu] '%s' Range=[%g %g]: above %g, the most the pump range (%g .. %g "
                    "cm^3/s) can use (it would swing the whole range on a %g cm error); allowed: max "
                    "<= %g",
                    o + 1, v->name, v->min, v->max, bound[o], cfg->pid.out_min, cfg->pid.out_max,
                    FUZZY_PID_GAIN_ERROR_CM, bound[o]);
            }
            return FUZZY_PID_ERR_GAINS;
        }
    }
    if (fuzzy_init(&self->fis, cfg->fis, err) != FUZZY_OK) {
        return FUZZY_PID_ERR_FIS;
    }
    self->ge = cfg->ge;
    self->gce = cfg->gce;
    self->ce_tf_s = cfg->ce_filter_tf_s;
    self->ki_min = cfg->ki_min;
    self->retune = cfg->retune;
    self->relative = relative;
    self->e_scale_min = cfg->e_scale_min_cm;
    self->ce_time = cfg->ce_time_s;
    self->e_scale = cfg->e_scale_min_cm;
    self->r_prev = NAN;
    self->base = (pid_gains_t){.kp = cfg->pid.kp, .ki = cfg->pid.ki, .kd = cfg->pid.kd};
    self->ce = 0.0;
    self->y_f = 0.0;
    self->have_y = false;
    self->last = (fuzzy_pid_info_t){0};
    self->stats = (fuzzy_pid_stats_t){0};
    return FUZZY_PID_OK;
}

/* RELATIVE mode: the error scale Es (set at a setpoint change from the error it leaves), the normalised
 * inputs and the gains = factors x base. Does not commit Es (the caller does on success). */
static double relative_scale(const fuzzy_pid_t *self, double r_cm, double e)
{
    const bool changed = isnan(self->r_prev) || islessgreater(r_cm, self->r_prev);
    return changed ? fmax(fabs(e), self->e_scale_min) : self->e_scale;
}

static bool relative_gains(fuzzy_pid_t *self, double r_cm, double e, double ce, fuzzy_result_t *fr,
                           pid_gains_t *g)
{
    const double es = relative_scale(self, r_cm, e);
    const double x[2] = {self->ge * e / es, self->gce * ce * self->ce_time / es};
    if (fuzzy_evaluate(&self->fis, x, 2, fr) != FUZZY_OK) {
        return false;
    }
    *g = (pid_gains_t){.kp = fr->outputs[0] * self->base.kp,
                       .ki = fr->outputs[1] * self->base.ki,
                       .kd = fr->outputs[2] * self->base.kd};
    return true;
}

fuzzy_pid_status_t fuzzy_pid_update(fuzzy_pid_t *self, double r_cm, double y_cm, double *u,
                                    fuzzy_pid_info_t *info)
{
    if (self == NULL || u == NULL) {
        return FUZZY_PID_ERR_NULL;
    }
    if (!isfinite(r_cm) || !isfinite(y_cm)) {
        *u = self->last.terms.output;
        return FUZZY_PID_ERR_INPUT;
    }
    const double h = self->pid.cfg.dt_s;
    const double tf = self->ce_tf_s;
    const double y_prev = self->have_y ? self->y_f : y_cm;
    const double y_f = self->have_y ? (tf * self->y_f + h * y_cm) / (tf + h) : y_cm;
    const double ce = tf / (tf + h) * self->ce - (y_f - y_prev) / (tf + h);
    const double e = r_cm - y_cm;

    fuzzy_result_t fr;
    pid_gains_t g;
    if (self->relative) {
        if (!relative_gains(self, r_cm, e, ce, &fr, &g)) {
            *u = self->last.terms.output;
            return FUZZY_PID_ERR_INPUT;
        }
    } else {
        const double x[2] = {self->ge * e, self->gce * ce};
        if (fuzzy_evaluate(&self->fis, x, 2, &fr) != FUZZY_OK) {
            *u = self->last.terms.output;
            return FUZZY_PID_ERR_INPUT;
        }
        g = (pid_gains_t){.kp = fr.outputs[0], .ki = fr.outputs[1], .kd = fr.outputs[2]};
    }
    if (g.ki < self->ki_min) {
        g.ki = self->ki_min;
        self->stats.ki_floor_hits++;
    }
    /* The output ranges are checked >= 0 at init and the centroid lies inside them, so the gains are valid.
     */
    if (pid_set_gains(&self->pid, &g, self->retune) != PID_OK) {
        *u = self->last.terms.output;
        return FUZZY_PID_ERR_INPUT;
    }
    double out = 0.0;
    if (pid_update(&self->pid, r_cm, y_cm, &out) != PID_OK) {
        *u = self->last.terms.output;
        return FUZZY_PID_ERR_INPUT;
    }
    if (self->relative) {
        self->e_scale = relative_scale(self, r_cm, e);
        self->r_prev = r_cm;
    }
    self->ce = ce;
    self->y_f = y_f;
    self->have_y = true;
    self->stats.updates++;
    if (fr.clamped_mask != 0) {
        self->stats.inputs_clamped++;
    }
    if (fr.no_rule_mask != 0) {
        self->stats.no_rule_active++;
    }
    self->last = (fuzzy_pid_info_t){
        .e_cm = e, .ce_cm_s = ce, .gains = g, .fuzzy = fr, .terms = pid_last_terms(&self->pid)};
    if (info != NULL) {
        *info = self->last;
    }
    *u = out;
    return FUZZY_PID_OK;
}

fuzzy_pid_status_t fuzzy_pid_reset(fuzzy_pid_t *self, double r_cm, double y_cm, double u_cm3s)
{
    if (self == NULL) {
        return FUZZY_PID_ERR_NULL;
    }
    if (!isfinite(r_cm) || !isfinite(y_cm) || !isfinite(u_cm3s)) {
        return FUZZY_PID_ERR_INPUT;
    }
    /* Start from the gains the next update will schedule for the same r, y (CE = 0), so that update
     * returns u_cm3s exactly. */
    fuzzy_result_t fr;
    pid_gains_t g;
    if (self->relative) {
        /* A start is a setpoint change: Es from the error now, CE = 0, as the next update will see it. */
        self->r_prev = NAN;
        if (!relative_gains(self, r_cm, r_cm - y_cm, 0.0, &fr, &g)) {
            return FUZZY_PID_ERR_INPUT;
        }
        self->e_scale = relative_scale(self, r_cm, r_cm - y_cm);
        self->r_prev = r_cm;
        g.ki = fmax(g.ki, self->ki_min);
    } else {
        const double x[2] = {self->ge * (r_cm - y_cm), 0.0};
        if (fuzzy_evaluate(&self->fis, x, 2, &fr) != FUZZY_OK) {
            return FUZZY_PID_ERR_INPUT;
        }
        g = (pid_gains_t){.kp = fr.outputs[0], .ki = fmax(fr.outputs[1], self->ki_min), .kd = fr.outputs[2]};
    }
    if (pid_set_gains(&self->pid, &g, PID_RETUNE_KEEP_INTEGRAL) != PID_OK ||
        pid_reset(&self->pid, r_cm, y_cm, u_cm3s) != PID_OK) {
        return FUZZY_PID_ERR_INPUT;
    }
    self->ce = 0.0;
    self->y_f = y_cm;
    self->have_y = true;
    self->last.terms = pid_last_terms(&self->pid);
    return FUZZY_PID_OK;
}

fuzzy_pid_status_t fuzzy_pid_track(fuzzy_pid_t *self, double u_applied)
{
    if (self == NULL) {
        return FUZZY_PID_ERR_NULL;
    }
    if (pid_track(&self->pid, u_applied) != PID_OK) {
        return FUZZY_PID_ERR_INPUT;
    }
    self->last.terms = pid_last_terms(&self->pid);
    return FUZZY_PID_OK;
}

fuzzy_pid_status_t fuzzy_pid_set_base(fuzzy_pid_t *self, const pid_gains_t *base)
{
    if (self == NULL || base == NULL) {
        return FUZZY_PID_ERR_NULL;
    }
    if (!(isfinite(base->kp) && base->kp >= 0.0 && isfinite(base->ki) && base->ki >= 0.0 &&
          isfinite(base->kd) && base->kd >= 0.0)) {
        return FUZZY_PID_ERR_BASE;
    }
    self->base = *base;
    return FUZZY_PID_OK;
}

fuzzy_pid_status_t fuzzy_pid_set_output_limits(fuzzy_pid_t *self, double out_min, double out_max)
{
    if (self == NULL) {
        return FUZZY_PID_ERR_NULL;
    }
    return pid_set_output_limits(&self->pid, out_min, out_max) == PID_OK ? FUZZY_PID_OK : FUZZY_PID_ERR_PID;
}
