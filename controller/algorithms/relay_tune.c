#include "relay_tune.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* A cycle whose excursion exceeds the allowed amplitude scales d so that the next one peaks at this share
 * of it (the amplitude is about proportional to d). */
#define RELAY_TUNE_SHRINK 0.8

void relay_tune_default_config(relay_tune_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    *cfg = (relay_tune_config_t){
        .dt_s = 0.01,
        .y0_cm = 9.0,
        .bias_cm3s = 95.64,
        .d_cm3s = 40.0,
        .hysteresis_cm = 0.1,
        .out_min_cm3s = 0.0,
        .out_max_cm3s = 300.0,
        .level_min_cm = 1.0,
        .level_max_cm = 28.0,
        .amplitude_max_cm = 2.0,
        .cycles = 3,
        .tolerance = 0.05,
        .timeout_s = 600.0,
        .adapt_bias = true,
        .gain_from_bias = true,
        .process_gain = 0.188,
        .simc_tau_c_factor = 1.0,
    };
}

const char *relay_tune_strerror(relay_tune_status_t status)
{
    switch (status) {
    case RELAY_TUNE_OK:
        return "ok";
    case RELAY_TUNE_ERR_NULL:
        return "NULL pointer argument";
    case RELAY_TUNE_ERR_DT:
        return "dt_s: sample period must be in (0, 10] s";
    case RELAY_TUNE_ERR_AMPLITUDE:
        return "d_cm3s: relay amplitude must be finite and > 0 cm^3/s";
    case RELAY_TUNE_ERR_HYSTERESIS:
        return "hysteresis_cm: must be finite, >= 0 and below the allowed amplitude (cm)";
    case RELAY_TUNE_ERR_OUT_LIMITS:
        return "out_min / out_max: pump limits must be finite with out_min < out_max (cm^3/s)";
    case RELAY_TUNE_ERR_BIAS:
        return "bias_cm3s: must lie strictly inside the pump range (out_min, out_max)";
    case RELAY_TUNE_ERR_LEVELS:
        return "y0_cm: operating point must be finite and strictly inside (level_min_cm, level_max_cm)";
    case RELAY_TUNE_ERR_AMPLITUDE_MAX:
        return "amplitude_max_cm: must be finite and > 0 cm";
    case RELAY_TUNE_ERR_CYCLES:
        return "cycles: must be in 2 .. 20";
    case RELAY_TUNE_ERR_TOLERANCE:
        return "tolerance: must be in (0, 0.5]";
    case RELAY_TUNE_ERR_TIMEOUT_CONFIG:
        return "timeout_s: must be finite and > 0 s";
    case RELAY_TUNE_ERR_GAIN:
        return "process_gain: must be finite and > 0 cm per cm^3/s (or gain_from_bias)";
    case RELAY_TUNE_ERR_TAU_C:
        return "simc_tau_c_factor: must be finite and > 0";
    case RELAY_TUNE_ERR_INPUT:
        return "level is not finite; output held";
    case RELAY_TUNE_ERR_TIMEOUT:
        return "no limit cycle: the cycles did not agree before the timeout";
    case RELAY_TUNE_ERR_LEVEL_LIMIT:
        return "the level left the allowed band during the relay test";
    case RELAY_TUNE_ERR_STOPPED:
        return "the relay test was stopped before a result";
    case RELAY_TUNE_ERR_RULE:
        return "tuning rule: must be zn, tl or simc, with finite positive Ku, Tu (SIMC: a valid FOPDT)";
    case RELAY_TUNE_ERR_NO_RESULT:
        return "the relay test has no result";
    }
    return "unknown relay_tune status";
}

const char *relay_tune_rule_name(relay_tune_rule_t rule)
{
    switch (rule) {
    case RELAY_TUNE_RULE_ZN:
        return "zn";
    case RELAY_TUNE_RULE_TL:
        return "tl";
    case RELAY_TUNE_RULE_SIMC:
        return "simc";
    }
    return "?";
}

static bool finite_positive(double x)
{
    return isfinite(x) && x > 0.0;
}

static relay_tune_status_t check(const relay_tune_config_t *c, tank_error_t *err)
{
    if (!(isfinite(c->dt_s) && c->dt_s > 0.0 && c->dt_s <= 10.0)) {
        tank_error_set(err, "relay_tune dt_s = %g s: must be in (0, 10] s", c->dt_s);
        return RELAY_TUNE_ERR_DT;
    }
    if (!finite_positive(c->d_cm3s)) {
        tank_error_set(err, "relay_tune d = %g cm^3/s: must be finite and > 0", c->d_cm3s);
        return RELAY_TUNE_ERR_AMPLITUDE;
    }
    if (!finite_positive(c->amplitude_max_cm)) {
        tank_error_set(err, "relay_tune amplitude_max = %g cm: must be finite and > 0", c->amplitude_max_cm);
        return RELAY_TUNE_ERR_AMPLITUDE_MAX;
    }
    if (!(isfinite(c->out_min_cm3s) && isfinite(c->out_max_cm3s) && c->out_min_cm3s < c->out_max_cm3s)) {
        tank_error_set(err, "relay_tune pump range %g .. %g cm^3/s: must be finite with min < max",
                       c->out_min_cm3s, c->out_max_cm3s);
        return RELAY_TUNE_ERR_OUT_LIMITS;
    }
    if (!(isfinite(c->bias_cm3s) && c->bias_cm3s > c->out_min_cm3s && c->bias_cm3s < c->out_max_cm3s)) {
        tank_error_set(err, "relay_tune bias = %g cm^3/s: must lie strictly inside the pump range %g .. %g",
                       c->bias_cm3s, c->out_min_cm3s, c->out_max_cm3s);
        return RELAY_TUNE_ERR_BIAS;
    }
    if (!(isfinite(c->y0_cm) && isfinite(c->level_min_cm) && isfinite(c->level_max_cm) &&
          c->level_min_cm < c->y0_cm && c->y0_cm < c->level_max_cm)) {
        tank_error_set(err, "relay_tune y0 = %g cm: must lie strictly inside the level band %g .. %g cm",
                       c->y0_cm, c->level_min_cm, c->level_max_cm);
        return RELAY_TUNE_ERR_LEVELS;
    }
    const double room = 0.5 * fmin(c->y0_cm - c->level_min_cm, c->level_max_cm - c->y0_cm);
    const double a_max = fmin(c->amplitude_max_cm, room);
    if (!(isfinite(c->hysteresis_cm) && c->hysteresis_cm >= 0.0 && c->hysteresis_cm < a_max)) {
        tank_error_set(err,
                       "relay_tune hysteresis = %g cm: must be >= 0 and below the allowed amplitude %g cm "
                       "(amplitude_max, or half the room to the level limits)",
                       c->hysteresis_cm, a_max);
        return RELAY_TUNE_ERR_HYSTERESIS;
    }
    if (c->cycles < 2 || c->cycles > RELAY_TUNE_MAX_CYCLES) {
        tank_error_set(err, "relay_tune cycles = %d: must be in 2 .. %d", c->cycles, RELAY_TUNE_MAX_CYCLES);
        return RELAY_TUNE_ERR_CYCLES;
    }
    if (!(isfinite(c->tolerance) && c->tolerance > 0.0 && c->tolerance <= 0.5)) {
        tank_error_set(err, "relay_tune tolerance = %g: must be in (0, 0.5]", c->tolerance);
        return RELAY_TUNE_ERR_TOLERANCE;
    }
    if (!finite_positive(c->timeout_s)) {
        tank_error_set(err, "relay_tune timeout = %g s: must be finite and > 0", c->timeout_s);
        return RELAY_TUNE_ERR_TIMEOUT_CONFIG;
    }
    if (!c->gain_from_bias && !finite_positive(c->process_gain)) {
        tank_error_set(err, "relay_tune process_gain = %g cm per cm^3/s: must be finite and > 0",
                       c->process_gain);
        return RELAY_TUNE_ERR_GAIN;
    }
    if (!finite_positive(c->simc_tau_c_factor)) {
        tank_error_set(err, "relay_tune simc_tau_c_factor = %g: must be finite and > 0", c->simc_tau_c_factor);
        return RELAY_TUNE_ERR_TAU_C;
    }
    tank_error_clear(err);
    return RELAY_TUNE_OK;
}

/* d limited to the pump range around the bias. */
static double limited_d(const relay_tune_t *self, double d)
{
    const double room = fmin(self->bias - self->cfg.out_min_cm3s, self->cfg.out_max_cm3s - self->bias);
    return fmin(d, room);
}

static void cycle_begin(relay_tune_t *self)
{
    self->in_cycle = true;
    self->cycle_t0 = self->t_s;
    self->y_max = -HUGE_VAL;
    self->y_min = HUGE_VAL;
    self->exc_max = 0.0;
    self->u_sum = 0.0;
    self->n_samples = 0;
    self->stride = 1;
    self->n_steps = 0;
}

relay_tune_status_t relay_tune_init(relay_tune_t *self, const relay_tune_config_t *cfg, tank_error_t *err)
{
    if (self == NULL || cfg == NULL) {
        tank_error_set(err, "relay_tune_init: NULL argument");
        return RELAY_TUNE_ERR_NULL;
    }
    const relay_tune_status_t st = check(cfg, err);
    if (st != RELAY_TUNE_OK) {
        return st;
    }
    memset(self, 0, sizeof *self);
    self->cfg = *cfg;
    self->phase = RELAY_TUNE_RUNNING;
    self->bias = cfg->bias_cm3s;
    self->d = limited_d(self, cfg->d_cm3s);
    const double room = 0.5 * fmin(cfg->y0_cm - cfg->level_min_cm, cfg->level_max_cm - cfg->y0_cm);
    self->a_max = fmin(cfg->amplitude_max_cm, room);
    self->s = 1;
    self->u = self->bias + self->d;
    self->result.status = RELAY_TUNE_ERR_NO_RESULT;
    self->result.y0_cm = cfg->y0_cm;
    self->result.hysteresis_cm = cfg->hysteresis_cm;
    return RELAY_TUNE_OK;
}

/* Keeps e at the current sample (index n_steps of the cycle) when it falls on the stride; a full buffer
 * drops every second sample and doubles the stride. */
static void keep_sample(relay_tune_t *self, double e)
{
    if (self->n_samples == RELAY_TUNE_MAX_SAMPLES) {
        for (unsigned i = 0; i < RELAY_TUNE_MAX_SAMPLES / 2; i++) {
            self->e_buf[i] = self->e_buf[2 * i];
            self->t_buf[i] = self->t_buf[2 * i];
        }
        self->n_samples = RELAY_TUNE_MAX_SAMPLES / 2;
        self->stride *= 2;
    }
    if (self->n_steps % self->stride != 0) {
        return;
    }
    self->e_buf[self->n_samples] = e;
    self->t_buf[self->n_samples] = self->t_s - self->cycle_t0;
    self->n_samples++;
}

/* Amplitude of the fundamental of the kept samples over a cycle of period_s. */
static double fundamental(const relay_tune_t *self, double period_s)
{
    const double w = 2.0 * M_PI / period_s;
    double re = 0.0;
    double im = 0.0;
    for (unsigned i = 0; i < self->n_samples; i++) {
        re += self->e_buf[i] * cos(w * self->t_buf[i]);
        im -= self->e_buf[i] * sin(w * self->t_buf[i]);
    }
    const double step = (double)self->stride * self->cfg.dt_s;
    return 2.0 / period_s * step * hypot(re, im);
}

/* The last cfg.cycles cycles agree in T and a. */
static bool agreeing(const relay_tune_t *self)
{
    const int n = self->cfg.cycles;
    if (self->n_hist < n) {
        return false;
    }
    double t_lo = HUGE_VAL, t_hi = -HUGE_VAL, t_sum = 0.0;
    double a_lo = HUGE_VAL, a_hi = -HUGE_VAL, a_sum = 0.0;
    for (int i = self->n_hist - n; i < self->n_hist; i++) {
        const relay_tune_cycle_t *c = &self->hist[i];
        t_lo = fmin(t_lo, c->period_s);
        t_hi = fmax(t_hi, c->period_s);
        t_sum += c->period_s;
        a_lo = fmin(a_lo, c->amplitude_cm);
        a_hi = fmax(a_hi, c->amplitude_cm);
        a_sum += c->amplitude_cm;
    }
    const double tol = self->cfg.tolerance;
    return t_hi - t_lo <= tol * t_sum / n && a_hi - a_lo <= tol * a_sum / n;
}

/* FOPDT through the relay point and its ultimate point (see the header). */
static void fopdt(relay_tune_result_t *r, const relay_tune_config_t *cfg)
{
    r->gain_k = cfg->gain_from_bias ? 2.0 * r->y0_cm / r->bias_cm3s : cfg->process_gain;
    const double kk = r->gain_k * r->ku;
    r->fopdt_valid = isfinite(kk) && kk > 1.0 && r->gain_k > 0.0;
    if (!r->fopdt_valid) {
        return;
    }
    const double w = 2.0 * M_PI / r->tu_s;
    r->tau_s = sqrt(kk * kk - 1.0) / w;
    r->theta_s = (M_PI - r->phi_rad - atan(w * r->tau_s)) / w;
    if (!(r->theta_s >= 0.0)) {
        r->fopdt_valid = false;
        return;
    }
    /* Phase -pi: atan(w tau) + theta w = pi; the left side grows with w, and at w the phase lag is
     * pi - phi < pi, so the crossing is above w. */
    double lo = w;
    double hi = 2.0 * w;
    while (atan(hi * r->tau_s) + r->theta_s * hi < M_PI && hi < 1e6 * w) {
        lo = hi;
        hi *= 2.0;
    }
    for (int i = 0; i < 100; i++) {
        const double mid = 0.5 * (lo + hi);
        if (atan(mid * r->tau_s) + r->theta_s * mid < M_PI) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    const double wu = 0.5 * (lo + hi);
    r->ku_180 = sqrt(1.0 + wu * wu * r->tau_s * r->tau_s) / r->gain_k;
    r->tu_180_s = 2.0 * M_PI / wu;
}

static void finish(relay_tune_t *self)
{
    const int n = self->cfg.cycles;
    relay_tune_result_t *r = &self->result;
    double t = 0.0, a = 0.0, p = 0.0, u = 0.0;
    for (int i = self->n_hist - n; i < self->n_hist; i++) {
        t += self->hist[i].period_s;
        a += self->hist[i].amplitude_cm;
        p += self->hist[i].peak_cm;
        u += self->hist[i].mean_u_cm3s * self->hist[i].period_s;
    }
    r->status = RELAY_TUNE_OK;
    r->tu_s = t / n;
    r->amplitude_cm = a / n;
    r->peak_cm = p / n;
    r->bias_cm3s = u / t;
    r->d_cm3s = self->d;
    r->ku = 4.0 * self->d / (M_PI * r->amplitude_cm);
    r->phi_rad = asin(fmin(1.0, self->cfg.hysteresis_cm / r->amplitude_cm));
    r->duration_s = self->t_s;
    fopdt(r, &self->cfg);
    self->phase = RELAY_TUNE_DONE;
    /* Hand back at the flow that holds y0. */
    self->bias = r->bias_cm3s;
    self->u = self->bias;
}

static void end_failed(relay_tune_t *self, relay_tune_status_t cause)
{
    self->phase = RELAY_TUNE_FAILED;
    self->result.status = cause;
    self->result.duration_s = self->t_s;
    self->result.bias_cm3s = self->bias;
    self->u = self->bias;
}

/* A cycle ended at the current sample (a switch to +1). */
static void cycle_end(relay_tune_t *self)
{
    const double period = self->t_s - self->cycle_t0;
    relay_tune_cycle_t c = {
        .period_s = period,
        .amplitude_cm = fundamental(self, period),
        .peak_cm = 0.5 * (self->y_max - self->y_min),
        .excursion_cm = self->exc_max,
        .mean_u_cm3s = self->u_sum / (double)self->n_steps,
        .d_cm3s = self->d,
    };
    self->result.cycles_seen++;
    if (self->settling) {
        /* The first cycle after a change of d still carries the old amplitude: not measured. */
        self->settling = false;
        self->d = limited_d(self, self->d);
        return;
    }
    if (self->n_hist == RELAY_TUNE_MAX_CYCLES) {
        memmove(&self->hist[0], &self->hist[1], sizeof self->hist[0] * (RELAY_TUNE_MAX_CYCLES - 1));
        self->n_hist--;
    }
    self->hist[self->n_hist++] = c;
    if (c.excursion_cm > self->a_max) {
        /* Too large for the tank limits: smaller relay, and the count starts again. */
        self->d *= RELAY_TUNE_SHRINK * self->a_max / c.excursion_cm;
        self->n_hist = 0;
        self->settling = true;
    } else if (agreeing(self)) {
        finish(self);
        return;
    }
    if (self->cfg.adapt_bias) {
        const double lo = self->cfg.out_min_cm3s;
        const double hi = self->cfg.out_max_cm3s;
        /* Strictly inside the range, so that some relay amplitude is left. */
        const double margin = 1e-3 * (hi - lo);
        self->bias = fmin(fmax(c.mean_u_cm3s, lo + margin), hi - margin);
    }
    self->d = limited_d(self, self->d);
}

relay_tune_status_t relay_tune_update(relay_tune_t *self, double y_cm, double *u, tank_error_t *err)
{
    if (self == NULL || u == NULL) {
        tank_error_set(err, "relay_tune_update: NULL argument");
        return RELAY_TUNE_ERR_NULL;
    }
    if (!isfinite(y_cm)) {
        *u = self->u;
        tank_error_set(err, "relay_tune: level %g cm is not finite; output held at %g cm^3/s", y_cm, self->u);
        return RELAY_TUNE_ERR_INPUT;
    }
    if (self->phase != RELAY_TUNE_RUNNING) {
        *u = self->u;
        tank_error_clear(err);
        return RELAY_TUNE_OK;
    }
    const relay_tune_config_t *c = &self->cfg;
    if (y_cm < c->level_min_cm || y_cm > c->level_max_cm) {
        end_failed(self, RELAY_TUNE_ERR_LEVEL_LIMIT);
        *u = self->u;
        tank_error_set(err,
                       "relay test ended at t = %.2f s: level %.3f cm left the band %g .. %g cm; pump back to "
                       "the bias %.4g cm^3/s",
                       self->t_s, y_cm, c->level_min_cm, c->level_max_cm, self->bias);
        return RELAY_TUNE_ERR_LEVEL_LIMIT;
    }
    if (self->t_s >= c->timeout_s) {
        end_failed(self, RELAY_TUNE_ERR_TIMEOUT);
        *u = self->u;
        tank_error_set(err,
                       "relay test ended at t = %.2f s without a limit cycle: %d cycles seen, %d needed agreeing "
                       "within %g %%; pump back to the bias %.4g cm^3/s",
                       self->t_s, self->result.cycles_seen, c->cycles, 100.0 * c->tolerance, self->bias);
        return RELAY_TUNE_ERR_TIMEOUT;
    }
    const double e = c->y0_cm - y_cm;
    const int s_prev = self->s;
    if (self->s > 0 && e < -c->hysteresis_cm) {
        self->s = -1;
    } else if (self->s < 0 && e > c->hysteresis_cm) {
        self->s = 1;
    }
    if (self->s > 0 && s_prev < 0) {
        if (self->in_cycle) {
            cycle_end(self);
            if (self->phase != RELAY_TUNE_RUNNING) {
                *u = self->u;
                tank_error_clear(err);
                return RELAY_TUNE_OK;
            }
        }
        cycle_begin(self);
    }
    self->u = self->bias + (double)self->s * self->d;
    if (self->in_cycle) {
        keep_sample(self, e);
        self->y_max = fmax(self->y_max, y_cm);
        self->y_min = fmin(self->y_min, y_cm);
        self->exc_max = fmax(self->exc_max, fabs(e));
        self->u_sum += self->u;
        self->n_steps++;
    }
    self->steps++;
    self->t_s = (double)self->steps * c->dt_s;
    *u = self->u;
    tank_error_clear(err);
    return RELAY_TUNE_OK;
}

relay_tune_status_t relay_tune_stop(relay_tune_t *self)
{
    if (self == NULL) {
        return RELAY_TUNE_ERR_NULL;
    }
    if (self->phase == RELAY_TUNE_RUNNING) {
        end_failed(self, RELAY_TUNE_ERR_STOPPED);
    }
    return RELAY_TUNE_OK;
}

relay_tune_status_t relay_tune_rule_gains(relay_tune_rule_t rule, double ku, double tu_s, double k, double tau_s,
                                          double theta_s, double tau_c_s, relay_tune_gains_t *out)
{
    if (out == NULL) {
        return RELAY_TUNE_ERR_NULL;
    }
    double kp = 0.0;
    double ti = 0.0;
    double td = 0.0;
    switch (rule) {
    case RELAY_TUNE_RULE_ZN:
    case RELAY_TUNE_RULE_TL:
        if (!finite_positive(ku) || !finite_positive(tu_s)) {
            return RELAY_TUNE_ERR_RULE;
        }
        if (rule == RELAY_TUNE_RULE_ZN) {
            kp = 0.6 * ku;
            ti = tu_s / 2.0;
            td = tu_s / 8.0;
        } else {
            kp = ku / 2.2;
            ti = 2.2 * tu_s;
            td = tu_s / 6.3;
        }
        break;
    case RELAY_TUNE_RULE_SIMC:
        if (!finite_positive(k) || !finite_positive(tau_s) || !(isfinite(theta_s) && theta_s >= 0.0) ||
            !(isfinite(tau_c_s) && tau_c_s >= 0.0) || !(tau_c_s + theta_s > 0.0)) {
            return RELAY_TUNE_ERR_RULE;
        }
        kp = tau_s / (k * (tau_c_s + theta_s));
        ti = fmin(tau_s, 4.0 * (tau_c_s + theta_s));
        td = 0.0;
        break;
    default:
        return RELAY_TUNE_ERR_RULE;
    }
    *out = (relay_tune_gains_t){.kp = kp, .ki = kp / ti, .kd = kp * td};
    return RELAY_TUNE_OK;
}

relay_tune_status_t relay_tune_gains(const relay_tune_t *self, relay_tune_rule_t rule, relay_tune_gains_t *out)
{
    if (self == NULL || out == NULL) {
        return RELAY_TUNE_ERR_NULL;
    }
    if (self->phase != RELAY_TUNE_DONE) {
        return RELAY_TUNE_ERR_NO_RESULT;
    }
    const relay_tune_result_t *r = &self->result;
    if (rule == RELAY_TUNE_RULE_SIMC && !r->fopdt_valid) {
        return RELAY_TUNE_ERR_RULE;
    }
    return relay_tune_rule_gains(rule, r->ku, r->tu_s, r->gain_k, r->tau_s, r->theta_s,
                                 self->cfg.simc_tau_c_factor * r->theta_s, out);
}
