/*
 * relay_tune: relay autotuner (Astrom-Hagglund) for the coupled-tank level loop.
 *
 * Units: levels in cm (tank-2 level H2), pump flow in cm^3/s, time in s. Pure: no allocation, no I/O, no
 * global state; the caller owns every relay_tune_t (about 70 kB: one cycle of samples is kept, see below).
 *
 * The test. A relay with hysteresis eps acts on e = y0 - y around the operating point y0 (the setpoint the
 * loop rests at when the test starts) and a bias b (the pump flow holding y0):
 *
 *     s(k) = +1 when e(k) > eps, -1 when e(k) < -eps, else s(k-1)      (s = +1 first: the level is pushed up)
 *     u(k) = b + s(k) d
 *
 * The relay switches at the first sample after the crossing, so with sample period h the switching lags
 * the crossing by h/2 on average (the only effect of sampling on a relay: its output is constant between
 * switches anyway). A cycle runs from one switch to s = +1 to the next. Per cycle the tuner measures
 *   - the period T (s),
 *   - the amplitude a of the FUNDAMENTAL of e over the cycle, (2/T) |sum e(t) exp(-j 2 pi t/T) h|,
 *     which is the amplitude the describing function is defined for and averages the sensor noise away
 *     (the peak-to-peak/2 amplitude is reported too; noise of std sigma biases it up by about 2 sigma),
 *   - the mean pump flow of the cycle.
 * Bias: in a limit cycle the mean inflow equals the outflow at the mean level, so the mean flow of a cycle
 * is the flow holding y0; with adapt_bias the bias is set to it after every cycle (a wrong initial bias
 * makes the cycle asymmetric for a cycle or two, then it is symmetric).
 * Amplitude: d is limited so that b +- d stays inside [out_min, out_max]; a cycle whose peak excursion
 * from y0 exceeds amplitude_max_cm (itself limited to half the distance from y0 to the level limits
 * [level_min_cm, level_max_cm]) scales d down by 0.8 amplitude_max / excursion and restarts the count;
 * the cycle after such a change is a transient and is not measured.
 * A level outside [level_min_cm, level_max_cm] ends the test (RELAY_TUNE_ERR_LEVEL_LIMIT).
 * Done: when the last `cycles` cycles agree (max - min of T and of a, each within tolerance times their
 * mean), with the same d, the result is their mean:
 *
 *     Ku = 4 d / (pi a)   (|N(a)|),   Tu = T,   phi = asin(eps / a)
 *
 * The describing function of a relay with hysteresis is N(a) = 4d/(pi a) (sqrt(1 - (eps/a)^2) - j eps/a),
 * so the loop oscillates where G(j w) = -1/N(a): at the frequency where the phase of the plant is
 * -180 deg + phi, with |G| = 1/Ku. With eps > 0 that is not the ultimate point (phase -180 deg) of a
 * P-only loop; the ultimate point is estimated from the FOPDT model below (ku_180, tu_180).
 * No agreement within timeout_s: RELAY_TUNE_ERR_TIMEOUT. After the end (done or failed) u = b: the pump
 * goes back to the bias and the caller hands over.
 *
 * FOPDT estimate G(s) = K exp(-theta s) / (tau s + 1) from the relay point. K is the process gain: given
 * (gain_from_bias = false: process_gain) or from the measured bias b at y0 with square-root outflows:
 * the steady flow is Q = c sqrt(H2) for any outlet coefficients, so K = dH2/dQ = 2 y0 / b. Then with
 * w = 2 pi / Tu:  |G(jw)| = 1/Ku gives tau = sqrt((K Ku)^2 - 1) / w, and the phase -theta w - atan(w tau)
 * = -pi + phi gives theta = (pi - phi - atan(w tau)) / w. The ultimate point of the FOPDT (phase -pi) gives
 * ku_180, tu_180. K Ku <= 1 (no such FOPDT) leaves fopdt_valid false and SIMC unavailable.
 *
 * Tuning rules (relay_tune_gains; parallel gains Ki = Kp/Ti, Kd = Kp Td):
 *   ZN    Ziegler-Nichols ultimate cycle:  Kp = 0.6 Ku,   Ti = Tu/2,    Td = Tu/8
 *   TL    Tyreus-Luyben PID:               Kp = Ku/2.2,   Ti = 2.2 Tu,  Td = Tu/6.3
 *   SIMC  Skogestad PI for the FOPDT:      Kp = tau / (K (tau_c + theta)),  Ti = min(tau, 4 (tau_c + theta)),
 *         Td = 0, tau_c = simc_tau_c_factor * theta (1 = the "tight" tau_c = theta)
 * ZN and TL use the relay point (Ku, Tu) as measured, as Astrom and Hagglund do; pass ku_180/tu_180 to
 * relay_tune_rule_gains for the hysteresis-corrected point.
 */
#ifndef TANK_RELAY_TUNE_H
#define TANK_RELAY_TUNE_H

#include <stdbool.h>
#include <stddef.h>

#include "tank_error.h"

/* Samples kept per cycle for the fundamental: when a cycle is longer, every second sample is dropped and
 * the stride doubles (a cycle of 60 s at 10 ms keeps 750..1500 samples). */
#define RELAY_TUNE_MAX_SAMPLES 4096u
#define RELAY_TUNE_MAX_CYCLES 20

typedef enum {
    RELAY_TUNE_OK = 0,
    RELAY_TUNE_ERR_NULL,            /* a NULL pointer was passed */
    RELAY_TUNE_ERR_DT,              /* dt_s not in (0, 10] s */
    RELAY_TUNE_ERR_AMPLITUDE,       /* d_cm3s not finite or <= 0 */
    RELAY_TUNE_ERR_HYSTERESIS,      /* hysteresis_cm not finite, < 0 or >= amplitude_max_cm */
    RELAY_TUNE_ERR_OUT_LIMITS,      /* out_min >= out_max or not finite (cm^3/s) */
    RELAY_TUNE_ERR_BIAS,            /* bias not strictly inside (out_min, out_max): no room for a relay */
    RELAY_TUNE_ERR_LEVELS,          /* y0 not strictly inside (level_min_cm, level_max_cm), or not finite */
    RELAY_TUNE_ERR_AMPLITUDE_MAX,   /* amplitude_max_cm not finite or <= 0 */
    RELAY_TUNE_ERR_CYCLES,          /* cycles not in 2 .. RELAY_TUNE_MAX_CYCLES */
    RELAY_TUNE_ERR_TOLERANCE,       /* tolerance not in (0, 0.5] */
    RELAY_TUNE_ERR_TIMEOUT_CONFIG,  /* timeout_s not finite or <= 0 */
    RELAY_TUNE_ERR_GAIN,            /* gain_from_bias false and process_gain not finite or <= 0 */
    RELAY_TUNE_ERR_TAU_C,           /* simc_tau_c_factor not finite or <= 0 */
    RELAY_TUNE_ERR_INPUT,           /* relay_tune_update: y not finite (output held, test goes on) */
    RELAY_TUNE_ERR_TIMEOUT,         /* the test ended: no `cycles` agreeing cycles within timeout_s */
    RELAY_TUNE_ERR_LEVEL_LIMIT,     /* the test ended: the level left [level_min_cm, level_max_cm] */
    RELAY_TUNE_ERR_STOPPED,         /* the test ended: relay_tune_stop before a result */
    RELAY_TUNE_ERR_RULE,            /* relay_tune_gains: not a relay_tune_rule_t, or SIMC without FOPDT */
    RELAY_TUNE_ERR_NO_RESULT,       /* relay_tune_gains: the test has no result (not done) */
} relay_tune_status_t;

typedef enum {
    RELAY_TUNE_RUNNING = 0, /* relay active */
    RELAY_TUNE_DONE = 1,    /* result valid; output = bias */
    RELAY_TUNE_FAILED = 2,  /* ended without result (timeout, level limit, stopped); output = bias */
} relay_tune_phase_t;

typedef enum {
    RELAY_TUNE_RULE_ZN = 0,   /* Ziegler-Nichols PID */
    RELAY_TUNE_RULE_TL = 1,   /* Tyreus-Luyben PID */
    RELAY_TUNE_RULE_SIMC = 2, /* SIMC PI from the FOPDT estimate */
} relay_tune_rule_t;

typedef struct {
    double dt_s;             /* sample period, (0, 10] s */
    double y0_cm;            /* relay centre (operating point), inside (level_min_cm, level_max_cm) */
    double bias_cm3s;        /* initial bias: the flow believed to hold y0, inside (out_min, out_max) */
    double d_cm3s;           /* requested relay amplitude, > 0 (limited by the pump range, see above) */
    double hysteresis_cm;    /* eps, >= 0, below amplitude_max_cm */
    double out_min_cm3s;     /* pump range */
    double out_max_cm3s;     /* > out_min */
    double level_min_cm;     /* the test ends when the level leaves [level_min, level_max] */
    double level_max_cm;     /* > level_min */
    double amplitude_max_cm; /* largest peak excursion |y - y0| wanted, > 0 */
    int cycles;              /* N consecutive agreeing cycles, 2 .. RELAY_TUNE_MAX_CYCLES */
    double tolerance;        /* relative agreement of T and a, (0, 0.5] */
    double timeout_s;        /* > 0 */
    bool adapt_bias;         /* bias := mean flow of the last cycle */
    bool gain_from_bias;     /* K = 2 y0 / b (square-root outflows); false: process_gain */
    double process_gain;     /* cm per cm^3/s, > 0, when gain_from_bias is false */
    double simc_tau_c_factor; /* SIMC tau_c = factor * theta, > 0 */
} relay_tune_config_t;

typedef struct {
    double period_s;     /* T */
    double amplitude_cm; /* fundamental amplitude of e */
    double peak_cm;      /* (max - min) / 2 of y over the cycle */
    double excursion_cm; /* max |y - y0| over the cycle */
    double mean_u_cm3s;  /* mean pump flow */
    double d_cm3s;       /* relay amplitude used */
} relay_tune_cycle_t;

typedef struct {
    relay_tune_status_t status; /* RELAY_TUNE_OK when done; the cause when failed */
    double ku;                  /* 4 d / (pi a), cm^3/s per cm */
    double tu_s;                /* oscillation period */
    double amplitude_cm;        /* a (fundamental) */
    double peak_cm;             /* peak amplitude (for comparison) */
    double d_cm3s;              /* relay amplitude of the agreeing cycles */
    double hysteresis_cm;       /* eps */
    double phi_rad;             /* asin(eps / a): the relay point's phase is -pi + phi */
    double bias_cm3s;           /* flow holding y0 (mean flow of the agreeing cycles) */
    double y0_cm;
    int cycles_seen;            /* complete cycles measured */
    double duration_s;          /* test time until the end */
    bool fopdt_valid;           /* K Ku > 1 */
    double gain_k;              /* process gain K, cm per cm^3/s */
    double tau_s;               /* FOPDT time constant */
    double theta_s;             /* FOPDT dead time */
    double ku_180;              /* ultimate gain of the FOPDT (phase -180 deg), cm^3/s per cm */
    double tu_180_s;            /* its period */
} relay_tune_result_t;

typedef struct {
    double kp; /* cm^3/s per cm */
    double ki; /* cm^3/s per (cm s) */
    double kd; /* cm^3/s per (cm/s) */
} relay_tune_gains_t;

typedef struct {
    relay_tune_config_t cfg; /* validated copy */
    relay_tune_phase_t phase;
    double bias;      /* cm^3/s in use */
    double d;         /* cm^3/s in use (limited) */
    double a_max;     /* cm, amplitude_max limited by the level limits */
    int s;            /* relay state, +1 / -1 */
    double u;         /* last output */
    double t_s;       /* test time of the next sample, steps * dt */
    unsigned long long steps; /* samples since the start */
    bool in_cycle;    /* a switch to +1 has been seen: samples belong to a cycle */
    double cycle_t0;  /* test time of the cycle's start */
    double y_max, y_min, exc_max, u_sum;
    unsigned n_samples; /* samples of the cycle in the buffer */
    unsigned stride;    /* keep every stride-th sample */
    unsigned n_steps;   /* samples of the cycle (all, for the mean flow) */
    double e_buf[RELAY_TUNE_MAX_SAMPLES]; /* e at kept samples, cm */
    double t_buf[RELAY_TUNE_MAX_SAMPLES]; /* their time from the cycle start, s */
    relay_tune_cycle_t hist[RELAY_TUNE_MAX_CYCLES]; /* recent cycles with the current d, newest last */
    int n_hist;
    bool settling; /* d just changed: the next cycle is not measured */
    relay_tune_result_t result;
} relay_tune_t;

/* Fills cfg with defaults for the rig at H2 = 9 cm: dt 10 ms, y0 9 cm, bias 95.64 cm^3/s, d 40 cm^3/s,
 * eps 0.1 cm, pump 0..300, levels 1..28 cm, amplitude_max 2 cm, 3 cycles within 5 %, timeout 600 s,
 * adapt_bias, gain from the bias, SIMC tau_c = theta. */
void relay_tune_default_config(relay_tune_config_t *cfg);

/* A static message naming the field or the cause and what is allowed. Never NULL. */
const char *relay_tune_strerror(relay_tune_status_t status);

/* Validates cfg (first bad field is reported; err names it with its value, may be NULL) and starts the
 * test: s = +1, output b + d on the first update. self is untouched on error. */
relay_tune_status_t relay_tune_init(relay_tune_t *self, const relay_tune_config_t *cfg, tank_error_t *err);

/* One sample: level y_cm -> *u (cm^3/s). RELAY_TUNE_OK while running, at the sample that completes the
 * result and after the end (then *u = bias). At the sample that ends the test without a result it returns
 * the cause (RELAY_TUNE_ERR_TIMEOUT, RELAY_TUNE_ERR_LEVEL_LIMIT) and err says what was seen. On
 * RELAY_TUNE_ERR_INPUT the state is unchanged and *u is the last output. */
relay_tune_status_t relay_tune_update(relay_tune_t *self, double y_cm, double *u, tank_error_t *err);

/* Ends a running test without a result (RELAY_TUNE_ERR_STOPPED in the result); the output becomes the
 * bias. Does nothing after the end. */
relay_tune_status_t relay_tune_stop(relay_tune_t *self);

/* Gains of a rule from the result (RELAY_TUNE_ERR_NO_RESULT unless done). */
relay_tune_status_t relay_tune_gains(const relay_tune_t *self, relay_tune_rule_t rule, relay_tune_gains_t *out);

/* The same rules from explicit numbers (ku cm^3/s per cm, tu_s s; k, tau_s, theta_s the FOPDT, used by
 * SIMC only, tau_c_s its tau_c). RELAY_TUNE_ERR_RULE for a bad rule or values that are not finite and > 0
 * (theta_s and tau_c_s may be >= 0 for SIMC as long as tau_c + theta > 0). */
relay_tune_status_t relay_tune_rule_gains(relay_tune_rule_t rule, double ku, double tu_s, double k, double tau_s,
                                          double theta_s, double tau_c_s, relay_tune_gains_t *out);

/* Short rule name: "zn", "tl", "simc" ("?" otherwise). */
const char *relay_tune_rule_name(relay_tune_rule_t rule);

static inline relay_tune_phase_t relay_tune_phase(const relay_tune_t *self)
{
    return self->phase;
}

static inline const relay_tune_result_t *relay_tune_result(const relay_tune_t *self)
{
    return &self->result;
}

#endif
