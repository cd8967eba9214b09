/*
 * pid: discrete PID controller for the coupled-tank level loop.
 *
 * Units: setpoint and measurement in cm (tank-2 level H2), output in cm^3/s (pump flow command), time in s.
 * Pure: no allocation, no I/O, no global state; the caller owns every pid_controller_t.
 *
 * Control law (parallel form; the ideal form Kp, Ti, Td is converted once by Ki = Kp/Ti, Kd = Kp*Td):
 *
 *     v(k) = P(k) + I(k) + D(k)           u(k) = rate_limit(sat(v(k)))
 *     P(k) = Kp * (b*r(k) - y(k))
 *     D(k) = Kd * d(k),  d = filtered derivative of w = c*r - y (derivative on error, c weights r)
 *                                                      or w = -y    (derivative on measurement)
 *
 * Discretisation, with h the sample period:
 *   - integral: backward Euler, I(k) = I(k-1) + Ki*h*e(k), e = r - y, so the current error counts at once;
 *   - derivative filter Tf*dd/dt + d = dw/dt by backward difference:
 *         d(k) = Tf/(Tf + h) * d(k-1) + (w(k) - w(k-1)) / (Tf + h);
 *     it is stable for every Tf >= 0 and Tf = 0 gives the plain difference quotient. On the first update
 *     after init/reset w(k-1) := w(k), so there is no derivative kick at start.
 *   - anti-windup by back-calculation: after u(k) is known, I(k) += (h/Tt) * (u(k) - v(k)) (takes effect
 *     from the next sample); or by clamping (conditional integration): when the Ki*h*e(k) increment
 *     would push v(k) beyond the limit u(k) is held at (output or rate limit), it is cut so that v(k)
 *     ends on that limit (I never moves back because of this; earlier integration is kept);
 *   - the integral state I is kept in its window at every change, before v(k) is formed: with explicit
 *     integral limits (or b = 1) the window is [integral_min, integral_max] (cm^3/s); with the limits
 *     derived from the output limits and b < 1 it is
 *         [out_min + Kp (1 - b) r, out_max + Kp (1 - b) r],
 *     because at rest P = -Kp (1 - b) r and the integral holding the output u is u + Kp (1 - b) r. When a
 *     setpoint step or a gain change moves that window past I, I is not pulled into it (that would put
 *     the weighted-off part of the step into the output): it stays and may only move back towards the
 *     window, never further out. pid_track, pid_reset and manual mode clamp into the window.
 *
 * The integral state is stored as the integrator's OUTPUT contribution in cm^3/s, not as a sum of errors:
 * changing Ki at run time therefore never jumps the output. pid_set_gains() can also shift I so that
 * P + I + D is unchanged at the moment of a Kp/Kd change (PID_RETUNE_BUMPLESS), which makes a controller
 * whose gains are scheduled every period behave like the incremental (velocity) form, or shift only the
 * setpoint-weight offset Kp (b - 1) r (PID_RETUNE_ERROR_POSITIONAL).
 */
#ifndef TANK_PID_H
#define TANK_PID_H

#include <stdbool.h>

/* Table II of the paper (Z-N tuning): Kp = 83.5 cm^3/s per cm, Ki = 14.5 cm^3/s per cm s, Kd = 120 cm^3/s per
 * cm/s. */
#define PID_DEFAULT_KP 83.5
#define PID_DEFAULT_KI 14.5
#define PID_DEFAULT_KD 120.0
/* Pump limits of the paper's Table I (cm^3/s). */
#define PID_DEFAULT_OUT_MIN 0.0
#define PID_DEFAULT_OUT_MAX 300.0
#define PID_DEFAULT_DT_S 0.01

typedef enum {
    PID_FORM_PARALLEL = 0, /* kp, ki, kd */
    PID_FORM_IDEAL = 1,    /* kp, ti_s, td_s */
} pid_form_t;

typedef enum {
    PID_DERIV_ON_ERROR = 0,       /* derivative of c*r - y */
    PID_DERIV_ON_MEASUREMENT = 1, /* derivative of -y; c is ignored; no kick on setpoint steps */
} pid_deriv_t;

typedef enum {
    PID_AW_BACK_CALCULATION = 0, /* tracking with time constant tt_s */
    PID_AW_CLAMPING = 1,         /* conditional integration */
    PID_AW_NONE = 2,             /* only the integral limits act (for comparisons and tests) */
} pid_antiwindup_t;

typedef enum {
    PID_MODE_AUTO = 0,
    PID_MODE_MANUAL = 1, /* output = manual value (limited); the integral tracks it for a bumpless return */
} pid_mode_t;

typedef enum {
    PID_RETUNE_KEEP_INTEGRAL = 0, /* I kept; P and D follow the new Kp/Kd at once (positional) */
    PID_RETUNE_BUMPLESS = 1,      /* I shifted so that P + I + D is unchanged at the change (incremental) */
    /* I absorbs only the setpoint-weight offset of P: P = Kp e + Kp (b - 1) r, and the change of
     * Kp (b - 1) r is moved into I, so P acts positionally on the error (as with b = 1) while the
     * offset, which does not vanish at e = 0 when b < 1, never jumps. Equals KEEP_INTEGRAL for b = 1. */
    PID_RETUNE_ERROR_POSITIONAL = 2,
} pid_retune_t;

typedef enum {
    PID_OK = 0,
    PID_ERR_NULL,       /* a NULL pointer was passed */
    PID_ERR_FORM,       /* form is not a pid_form_t */
    PID_ERR_KP,         /* kp not finite or < 0 */
    PID_ERR_KI,         /* ki not finite or < 0 */
    PID_ERR_KD,         /* kd not finite or < 0 */
    PID_ERR_TI,         /* ideal form: ti_s not finite or <= 0 */
    PID_ERR_TD,         /* ideal form: td_s not finite or < 0 */
    PID_ERR_DT,         /* dt_s not in (0, 10] s */
    PID_ERR_FILTER,     /* filter_tf_s < 0 or filter_n < 0 or not finite */
    PID_ERR_B,          /* setpoint weight b not in [0, 1] */
    PID_ERR_C,          /* setpoint weight c not in [0, 1] */
    PID_ERR_DERIV_MODE, /* deriv is not a pid_deriv_t */
    PID_ERR_AW_MODE,    /* antiwindup is not a pid_antiwindup_t */
    PID_ERR_TT,         /* tt_auto false and tt_s not finite or < dt_s */
    PID_ERR_OUT_LIMITS, /* out_min >= out_max or not finite */
    PID_ERR_RATE,       /* rate_limit_per_s < 0 or not finite */
    PID_ERR_INT_LIMITS, /* integral_auto false and integral_min >= integral_max or not finite */
    PID_ERR_INPUT,      /* pid_update: setpoint or measurement not finite (output held) */
    PID_ERR_VALUE,      /* pid_set_manual_output / pid_track / pid_reset: value not finite */
    PID_ERR_MODE,       /* mode is not a pid_mode_t */
    PID_ERR_RETUNE,     /* retune is not a pid_retune_t */
} pid_status_t;

typedef struct {
    pid_form_t form;
    double kp;   /* cm^3/s per cm, >= 0 (both forms) */
    double ki;   /* parallel form: cm^3/s per (cm s), >= 0 */
    double kd;   /* parallel form: cm^3/s per (cm/s) = cm^3/cm, >= 0 */
    double ti_s; /* ideal form: integral time, > 0 */
    double td_s; /* ideal form: derivative time, >= 0 */
    double dt_s; /* sample period, (0, 10] s */
    /* Derivative filter time constant: filter_tf_s if > 0, else Td/filter_n (Td = Kd/Kp) if filter_n > 0
     * (recomputed when the gains change), else no filter. */
    double filter_tf_s;
    double filter_n;
    double b; /* setpoint weight in P, [0, 1] */
    double c; /* setpoint weight in D (PID_DERIV_ON_ERROR only), [0, 1] */
    pid_deriv_t deriv;
    pid_antiwindup_t antiwindup;
    /* Back-calculation tracking time. tt_auto: max(dt, sqrt(Ti*Td)) (Ti if Td = 0, 1 s if Ki = 0 or
     * Kp = 0), computed at pid_init and again from the new gains at every pid_set_gains (tt_s unused).
     * Otherwise tt_s (s, >= dt_s) is kept whatever the gains. */
    bool tt_auto;
    double tt_s;
    double out_min;          /* cm^3/s */
    double out_max;          /* cm^3/s, > out_min */
    double rate_limit_per_s; /* cm^3/s per s; 0 = no rate limit */
    /* integral_auto: the window derives from the output limits (shifted by Kp (1 - b) r when b < 1, see
     * the file comment) and integral_min/max are unused. Otherwise [integral_min, integral_max] (cm^3/s,
     * finite, min < max) is used as given. */
    bool integral_auto;
    double integral_min;
    double integral_max;
} pid_config_t;

typedef struct {
    double kp; /* cm^3/s per cm */
    double ki; /* cm^3/s per (cm s) */
    double kd; /* cm^3/s per (cm/s) */
} pid_gains_t;

/* The terms of the last update, for telemetry and tests (cm^3/s). */
typedef struct {
    double p;
    double i; /* integral state after the update (including anti-windup correction) */
    double d;
    double unlimited; /* v = P + I + D before limits */
    double output;    /* u after output and rate limits */
    bool saturated;   /* u != v (output limit or rate limit active) */
} pid_terms_t;

typedef struct {
    pid_config_t cfg; /* validated copy, parallel form */
    pid_gains_t gains;
    double tf_s;
    double tt_s; /* in use: cfg.tt_s, or the automatic one for the current gains */
    double int_min;
    double int_max;
    bool int_carry; /* window shifted by Kp (1 - b) r (derived limits, b < 1) */
    pid_mode_t mode;
    double manual_u;
    double integral; /* cm^3/s */
    double d_filt;   /* filtered derivative of w, cm/s */
    double p_sig;    /* b*r - y of the last update, cm */
    double r_last;   /* setpoint of the last update, cm */
    double w_prev;   /* cm */
    double u_prev;   /* cm^3/s, last applied output (rate limit reference) */
    bool have_w;     /* w_prev valid */
    bool have_u;     /* u_prev valid */
    pid_terms_t last;
} pid_controller_t;

/* Fills cfg with the defaults: parallel form with Table II gains, dt 10 ms, filter N = 10, b = c = 1,
 * derivative on error, back-calculation with Tt = sqrt(Ti*Td), output 0..300 cm^3/s, no rate limit,
 * integral window derived from the output limits. */
void pid_default_config(pid_config_t *cfg);

/* Validates cfg (first bad field is reported) and initialises self: auto mode, integral 0, output 0.
 * self is untouched on error. */
pid_status_t pid_init(pid_controller_t *self, const pid_config_t *cfg);

/* A static message naming the bad field and its allowed range. Never NULL. */
const char *pid_strerror(pid_status_t status);

/* Converts ideal-form parameters to parallel gains (Ki = Kp/Ti, Kd = Kp*Td). ti_s must be > 0. */
pid_gains_t pid_gains_from_ideal(double kp, double ti_s, double td_s);

/* One sample: setpoint r_cm, measurement y_cm -> *u (cm^3/s). On PID_ERR_INPUT the state is unchanged and
 * *u is the last output. Cost: a few dozen flops. */
pid_status_t pid_update(pid_controller_t *self, double r_cm, double y_cm, double *u);

/* Changes the gains (validated like pid_init; on error nothing changes). See pid_retune_t. The automatic
 * tracking time (tt_auto) and the derivative filter Tf = Td/N follow the new gains. */
pid_status_t pid_set_gains(pid_controller_t *self, const pid_gains_t *gains, pid_retune_t retune);

/* Auto <-> manual. Going to manual holds the last output as manual value; going back to auto is bumpless
 * because the integral tracked the manual output during manual updates. */
pid_status_t pid_set_mode(pid_controller_t *self, pid_mode_t mode);

/* Manual output in cm^3/s (limited to the output limits when applied). */
pid_status_t pid_set_manual_output(pid_controller_t *self, double u);

/* Tells the controller which output was really applied (e.g. a supervisor overrode it or the pump is in
 * a safe state): the integral is set so that the last P + I + D equals u_applied (clamped to the
 * integral limits) and the rate limit continues from u_applied, so the next update starts from there. */
pid_status_t pid_track(pid_controller_t *self, double u_applied);

/* Bumpless start at an operating point: clears the derivative filter (w(k-1) := w for r_cm, y_cm) and
 * sets the integral so that the next update with the same r_cm, y_cm outputs u_cm3s (e.g. 95.64 cm^3/s at
 * H2 = 9 cm). The integral is clamped to its limits. */
pid_status_t pid_reset(pid_controller_t *self, double r_cm, double y_cm, double u_cm3s);

/* Moves the output limits at run time (cm^3/s, finite, out_min < out_max; else PID_ERR_OUT_LIMITS and
 * nothing changes). Made for a feedforward ff added outside: the feedback part of u = ff + u_fb is limited
 * to [q_min - ff, q_max - ff], so anti-windup acts on the limits of the sum. A window derived from the
 * output limits (integral_auto) moves with them; the integral itself is limited by the next update, as
 * after a setpoint step. */
pid_status_t pid_set_output_limits(pid_controller_t *self, double out_min, double out_max);

static inline pid_terms_t pid_last_terms(const pid_controller_t *self)
{
    return self->last;
}

static inline pid_gains_t pid_get_gains(const pid_controller_t *self)
{
    return self->gains;
}

#endif
