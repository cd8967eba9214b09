#include "pid.h"

#include <math.h>
#include <stddef.h>

void pid_default_config(pid_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    *cfg = (pid_config_t){
        .form = PID_FORM_PARALLEL,
        .kp = PID_DEFAULT_KP,
        .ki = PID_DEFAULT_KI,
        .kd = PID_DEFAULT_KD,
        .ti_s = PID_DEFAULT_KP / PID_DEFAULT_KI,
        .td_s = PID_DEFAULT_KD / PID_DEFAULT_KP,
        .dt_s = PID_DEFAULT_DT_S,
        .filter_tf_s = 0.0,
        .filter_n = 10.0,
        .b = 1.0,
        .c = 1.0,
        .deriv = PID_DERIV_ON_ERROR,
        .antiwindup = PID_AW_BACK_CALCULATION,
        .tt_auto = true,
        .tt_s = 0.0,
        .out_min = PID_DEFAULT_OUT_MIN,
        .out_max = PID_DEFAULT_OUT_MAX,
        .rate_limit_per_s = 0.0,
        .integral_auto = true,
        .integral_min = 0.0,
        .integral_max = 0.0,
    };
}

const char *pid_strerror(pid_status_t status)
{
    switch (status) {
    case PID_OK:
        return "ok";
    case PID_ERR_NULL:
        return "NULL pointer argument";
    case PID_ERR_FORM:
        return "form: must be PID_FORM_PARALLEL (kp, ki, kd) or PID_FORM_IDEAL (kp, ti_s, td_s)";
    case PID_ERR_KP:
        return "kp: proportional gain must be finite and >= 0 (cm^3/s per cm)";
    case PID_ERR_KI:
        return "ki: integral gain must be finite and >= 0 (cm^3/s per cm s)";
    case PID_ERR_KD:
        return "kd: derivative gain must be finite and >= 0 (cm^3/s per cm/s)";
    case PID_ERR_TI:
        return "ti_s: integral time must be finite and > 0 s (ideal form)";
    case PID_ERR_TD:
        return "td_s: derivative time must be finite and >= 0 s (ideal form)";
    case PID_ERR_DT:
        return "dt_s: sample period must be in (0, 10] s";
    case PID_ERR_FILTER:
        return "filter_tf_s / filter_n: derivative filter time constant and N must be finite and >= 0";
    case PID_ERR_B:
        return "b: proportional setpoint weight must be in [0, 1]";
    case PID_ERR_C:
        return "c: derivative setpoint weight must be in [0, 1]";
    case PID_ERR_DERIV_MODE:
        return "deriv: must be PID_DERIV_ON_ERROR or PID_DERIV_ON_MEASUREMENT";
    case PID_ERR_AW_MODE:
        return "antiwindup: must be PID_AW_BACK_CALCULATION, PID_AW_CLAMPING or PID_AW_NONE";
    case PID_ERR_TT:
        return "tt_s: tracking time must be finite and >= dt_s (or 0 for the automatic choice)";
    case PID_ERR_OUT_LIMITS:
        return "out_min / out_max: output limits must be finite with out_min < out_max (cm^3/s)";
    case PID_ERR_RATE:
        return "rate_limit_per_s: rate limit must be finite and >= 0 (cm^3/s per s, 0 = off)";
    case PID_ERR_INT_LIMITS:
        return "integral_min / integral_max: must be finite with integral_min < integral_max (cm^3/s), "
               "or both 0 for the output limits";
    case PID_ERR_INPUT:
        return "setpoint or measurement is not finite; output held";
    case PID_ERR_VALUE:
        return "value is not finite";
    case PID_ERR_MODE:
        return "mode: must be PID_MODE_AUTO or PID_MODE_MANUAL";
    case PID_ERR_RETUNE:
        return "retune: must be PID_RETUNE_KEEP_INTEGRAL, PID_RETUNE_BUMPLESS or PID_RETUNE_ERROR_POSITIONAL";
    }
    return "unknown pid status";
}

pid_gains_t pid_gains_from_ideal(double kp, double ti_s, double td_s)
{
    return (pid_gains_t){.kp = kp, .ki = kp / ti_s, .kd = kp * td_s};
}

static bool nonneg(double x)
{
    return isfinite(x) && x >= 0.0;
}

static bool unit_interval(double x)
{
    return isfinite(x) && x >= 0.0 && x <= 1.0;
}

static pid_status_t check_gains(const pid_gains_t *g)
{
    if (!nonneg(g->kp)) {
        return PID_ERR_KP;
    }
    if (!nonneg(g->ki)) {
        return PID_ERR_KI;
    }
    if (!nonneg(g->kd)) {
        return PID_ERR_KD;
    }
    return PID_OK;
}

/* Automatic back-calculation tracking time: sqrt(Ti Td), Ti without D, 1 s without I, at least one
 * sample. */
static double auto_tt(const pid_gains_t *g, double dt_s)
{
    double tt;
    if (g->ki > 0.0 && g->kp > 0.0) {
        const double ti = g->kp / g->ki;
        const double td = g->kd / g->kp;
        tt = td > 0.0 ? sqrt(ti * td) : ti;
    } else {
        tt = 1.0;
    }
    return fmax(tt, dt_s);
}

static double filter_tf(const pid_config_t *cfg, const pid_gains_t *g)
{
    if (cfg->filter_tf_s > 0.0) {
        return cfg->filter_tf_s;
    }
    if (cfg->filter_n > 0.0 && g->kp > 0.0) {
        return g->kd / g->kp / cfg->filter_n;
    }
    return 0.0;
}

pid_status_t pid_init(pid_controller_t *self, const pid_config_t *cfg)
{
    if (self == NULL || cfg == NULL) {
        return PID_ERR_NULL;
    }
    pid_gains_t g;
    switch (cfg->form) {
    case PID_FORM_PARALLEL:
        g = (pid_gains_t){.kp = cfg->kp, .ki = cfg->ki, .kd = cfg->kd};
        break;
    case PID_FORM_IDEAL:
        if (!nonneg(cfg->kp)) {
            return PID_ERR_KP;
        }
        if (!isfinite(cfg->ti_s) || cfg->ti_s <= 0.0) {
            return PID_ERR_TI;
        }
        if (!nonneg(cfg->td_s)) {
            return PID_ERR_TD;
        }
        g = pid_gains_from_ideal(cfg->kp, cfg->ti_s, cfg->td_s);
        break;
    default:
        return PID_ERR_FORM;
    }
    pid_status_t st = check_gains(&g);
    if (st != PID_OK) {
        return st;
    }
    if (!isfinite(cfg->dt_s) || cfg->dt_s <= 0.0 || cfg->dt_s > 10.0) {
        return PID_ERR_DT;
    }
    if (!nonneg(cfg->filter_tf_s) || !nonneg(cfg->filter_n)) {
        return PID_ERR_FILTER;
    }
    if (!unit_interval(cfg->b)) {
        return PID_ERR_B;
    }
    if (!unit_interval(cfg->c)) {
        return PID_ERR_C;
    }
    if (cfg->deriv != PID_DERIV_ON_ERROR && cfg->deriv != PID_DERIV_ON_MEASUREMENT) {
        return PID_ERR_DERIV_MODE;
    }
    if (cfg->antiwindup != PID_AW_BACK_CALCULATION && cfg->antiwindup != PID_AW_CLAMPING &&
        cfg->antiwindup != PID_AW_NONE) {
        return PID_ERR_AW_MODE;
    }
    double tt = cfg->tt_s;
    if (cfg->tt_auto) {
        tt = auto_tt(&g, cfg->dt_s);
    } else if (!isfinite(tt) || tt < cfg->dt_s) {
        return PID_ERR_TT;
    }
    if (!isfinite(cfg->out_min) || !isfinite(cfg->out_max) || !(cfg->out_min < cfg->out_max)) {
        return PID_ERR_OUT_LIMITS;
    }
    if (!nonneg(cfg->rate_limit_per_s)) {
        return PID_ERR_RATE;
    }
    double imin = cfg->integral_min;
    double imax = cfg->integral_max;
    const bool derived = cfg->integral_auto;
    if (derived) {
        imin = cfg->out_min;
        imax = cfg->out_max;
    } else if (!isfinite(imin) || !isfinite(imax) || !(imin < imax)) {
        return PID_ERR_INT_LIMITS;
    }

    *self = (pid_controller_t){0};
    self->cfg = *cfg;
    self->cfg.form = PID_FORM_PARALLEL;
    self->cfg.kp = g.kp;
    self->cfg.ki = g.ki;
    self->cfg.kd = g.kd;
    self->gains = g;
    self->tf_s = filter_tf(cfg, &g);
    self->tt_s = tt;
    self->int_min = imin;
    self->int_max = imax;
    /* b = 1 keeps the fixed window (and the exact arithmetic) it always had. */
    self->int_carry = derived && cfg->b < 1.0;
    self->mode = PID_MODE_AUTO;
    self->integral = fmin(fmax(0.0, imin), imax);
    return PID_OK;
}

static double clampd(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* x limited to the integral window for setpoint r_cm and gains g: [int_min, int_max], shifted by the
 * weighted setpoint term Kp (1 - b) r when the limits derive from the output limits and b < 1 (at rest P is
 * -Kp (1 - b) r, so the integral holding the output u is u + Kp (1 - b) r). */
static double integral_clamp(const pid_controller_t *self, const pid_gains_t *g, double r_cm, double x)
{
    if (!self->int_carry) {
        return clampd(x, self->int_min, self->int_max);
    }
    const double carry = g->kp * (1.0 - self->cfg.b) * r_cm;
    return clampd(x, self->int_min + carry, self->int_max + carry);
}

/* Like integral_clamp for a change of the integral that started at from: when a setpoint step or a gain
 * change has moved the (shifted) window past the integral, it stays where it is and may only move back
 * towards the window, never further out. Clamping it into the new window at once would inject the
 * weighted-off part of the setpoint step into the output, which is what b < 1 is there to avoid. */
static double integral_clamp_from(const pid_controller_t *self, const pid_gains_t *g, double r_cm, double x,
                                  double from)
{
    if (!self->int_carry) {
        return clampd(x, self->int_min, self->int_max);
    }
    const double carry = g->kp * (1.0 - self->cfg.b) * r_cm;
    return clampd(x, fmin(self->int_min + carry, from), fmax(self->int_max + carry, from));
}

/* The output limits, then the rate limit. *limited tells whether either acted (u differs from v; a NaN v
 * counts as limited, as it can never be the output). */
static double limit_output(const pid_controller_t *self, double v, bool *limited)
{
    double u = clampd(v, self->cfg.out_min, self->cfg.out_max);
    bool cut = isnan(v) || v < self->cfg.out_min || v > self->cfg.out_max;
    if (self->cfg.rate_limit_per_s > 0.0 && self->have_u) {
        const double du = self->cfg.rate_limit_per_s * self->cfg.dt_s;
        const double lo = self->u_prev - du;
        const double hi = self->u_prev + du;
        cut = cut || u < lo || u > hi;
        u = clampd(u, lo, hi);
    }
    *limited = cut;
    return u;
}

static double deriv_signal(const pid_controller_t *self, double r, double y)
{
    return self->cfg.deriv == PID_DERIV_ON_ERROR ? self->cfg.c * r - y : -y;
}

pid_status_t pid_update(pid_controller_t *self, double r_cm, double y_cm, double *u)
{
    if (self == NULL || u == NULL) {
        return PID_ERR_NULL;
    }
    if (!isfinite(r_cm) || !isfinite(y_cm)) {
        *u = self->last.output;
        return PID_ERR_INPUT;
    }
    const double h = self->cfg.dt_s;
    const pid_gains_t *g = &self->gains;
    const double e = r_cm - y_cm;

    const double w = deriv_signal(self, r_cm, y_cm);
    const double w_prev = self->have_w ? self->w_prev : w;
    const double tf = self->tf_s;
    self->d_filt = tf / (tf + h) * self->d_filt + (w - w_prev) / (tf + h);
    self->w_prev = w;
    self->have_w = true;

    self->p_sig = self->cfg.b * r_cm - y_cm;
    self->r_last = r_cm;
    const double p = g->kp * self->p_sig;
    const double d = g->kd * self->d_filt;
    double integral;
    double v;
    double out;
    bool limited;

    if (self->mode == PID_MODE_MANUAL) {
        out = limit_output(self, self->manual_u, &limited);
        integral = integral_clamp(self, g, r_cm, out - p - d);
        v = p + integral + d;
    } else {
        const double inc = g->ki * h * e;
        const double from = self->integral;
        integral = integral_clamp_from(self, g, r_cm, from + inc, from);
        v = p + integral + d;
        out = limit_output(self, v, &limited);
        if (self->cfg.antiwindup == PID_AW_CLAMPING && limited && inc * (v - out) > 0.0) {
            /* Cut the increment at the limit u is held at, never undoing earlier integration: dropping
             * it whole would freeze a rate-limited output whose limit moves with u. */
            integral = inc > 0.0 ? fmax(from, out - p - d) : fmin(from, out - p - d);
            integral = integral_clamp_from(self, g, r_cm, integral, from);
            v = p + integral + d;
            out = limit_output(self, v, &limited);
        }
        if (self->cfg.antiwindup == PID_AW_BACK_CALCULATION) {
            integral += h / self->tt_s * (out - v);
        }
        integral = integral_clamp_from(self, g, r_cm, integral, from);
    }

    self->integral = integral;
    self->u_prev = out;
    self->have_u = true;
    self->last =
        (pid_terms_t){.p = p, .i = integral, .d = d, .unlimited = v, .output = out, .saturated = limited};
    *u = out;
    return PID_OK;
}

pid_status_t pid_set_gains(pid_controller_t *self, const pid_gains_t *gains, pid_retune_t retune)
{
    if (self == NULL || gains == NULL) {
        return PID_ERR_NULL;
    }
    if (retune != PID_RETUNE_KEEP_INTEGRAL && retune != PID_RETUNE_BUMPLESS &&
        retune != PID_RETUNE_ERROR_POSITIONAL) {
        return PID_ERR_RETUNE;
    }
    const pid_status_t st = check_gains(gains);
    if (st != PID_OK) {
        return st;
    }
    /* With a shifted window, the integral that keeps the offset Kp (b - 1) r of P unchanged is the
     * reference the window may be relaxed to (see integral_clamp_from): the retune moves the window with
     * Kp, and that move alone must not clamp anything. */
    const double offset = (self->cfg.b - 1.0) * self->r_last;
    if (retune == PID_RETUNE_BUMPLESS && self->have_w) {
        /* P and D of the last sample recomputed with the new gains; the integral absorbs the difference. */
        const double p_new = gains->kp * self->p_sig;
        const double d_new = gains->kd * self->d_filt;
        const double shift = (self->last.p + self->last.d) - (p_new + d_new);
        const double from =
            self->int_carry ? self->integral + (self->gains.kp - gains->kp) * offset : self->integral;
        self->integral = integral_clamp_from(self, gains, self->r_last, self->integral + shift, from);
        self->last.p = p_new;
        self->last.d = d_new;
        self->last.i = self->integral;
    } else if (retune == PID_RETUNE_ERROR_POSITIONAL && self->have_w) {
        const double kept = self->integral + (self->gains.kp - gains->kp) * offset;
        self->integral = integral_clamp_from(self, gains, self->r_last, kept, kept);
        self->last.p += (gains->kp - self->gains.kp) * offset;
        self->last.i = self->integral;
    }
    self->gains = *gains;
    self->cfg.kp = gains->kp;
    self->cfg.ki = gains->ki;
    self->cfg.kd = gains->kd;
    self->tf_s = filter_tf(&self->cfg, gains);
    if (self->cfg.tt_auto) {
        self->tt_s = auto_tt(gains, self->cfg.dt_s);
    }
    return PID_OK;
}

pid_status_t pid_set_mode(pid_controller_t *self, pid_mode_t mode)
{
    if (self == NULL) {
        return PID_ERR_NULL;
    }
    if (mode != PID_MODE_AUTO && mode != PID_MODE_MANUAL) {
        return PID_ERR_MODE;
    }
    if (mode == PID_MODE_MANUAL && self->mode == PID_MODE_AUTO) {
        self->manual_u = self->last.output;
    }
    self->mode = mode;
    return PID_OK;
}

pid_status_t pid_set_manual_output(pid_controller_t *self, double u)
{
    if (self == NULL) {
        return PID_ERR_NULL;
    }
    if (!isfinite(u)) {
        return PID_ERR_VALUE;
    }
    self->manual_u = u;
    return PID_OK;
}

pid_status_t pid_track(pid_controller_t *self, double u_applied)
{
    if (self == NULL) {
        return PID_ERR_NULL;
    }
    if (!isfinite(u_applied)) {
        return PID_ERR_VALUE;
    }
    self->integral =
        integral_clamp(self, &self->gains, self->r_last, u_applied - self->last.p - self->last.d);
    self->u_prev = u_applied;
    self->have_u = true;
    self->last.i = self->integral;
    self->last.output = u_applied;
    self->last.unlimited = self->last.p + self->integral + self->last.d;
    self->last.saturated = false;
    return PID_OK;
}

pid_status_t pid_reset(pid_controller_t *self, double r_cm, double y_cm, double u_cm3s)
{
    if (self == NULL) {
        return PID_ERR_NULL;
    }
    if (!isfinite(r_cm) || !isfinite(y_cm) || !isfinite(u_cm3s)) {
        return PID_ERR_VALUE;
    }
    self->p_sig = self->cfg.b * r_cm - y_cm;
    self->r_last = r_cm;
    const double p = self->gains.kp * self->p_sig;
    /* The next update adds Ki*h*e; subtract it so that update returns u_cm3s exactly. */
    const double inc = self->gains.ki * self->cfg.dt_s * (r_cm - y_cm);
    self->integral = integral_clamp(self, &self->gains, r_cm, u_cm3s - p - inc);
    self->d_filt = 0.0;
    self->w_prev = deriv_signal(self, r_cm, y_cm);
    self->have_w = true;
    self->u_prev = u_cm3s;
    self->have_u = true;
    self->last = (pid_terms_t){.p = p, .i = self->integral, .d = 0.0, .unlimited = u_cm3s, .output = u_cm3s};
    return PID_OK;
}

pid_status_t pid_set_output_limits(pid_controller_t *self, double out_min, double out_max)
{
    if (self == NULL) {
        return PID_ERR_NULL;
    }
    if (!isfinite(out_min) || !isfinite(out_max) || !(out_min < out_max)) {
        return PID_ERR_OUT_LIMITS;
    }
    self->cfg.out_min = out_min;
    self->cfg.out_max = out_max;
    if (self->cfg.integral_auto) {
        self->int_min = out_min;
        self->int_max = out_max;
    }
    return PID_OK;
}
