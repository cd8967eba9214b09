/*
 * fuzzy_pid: the paper's fuzzy self-tuning PID. A Mamdani system with inputs E (cm) and CE (cm/s) and
 * outputs Kp, Ki, Kd (parallel-form gains, units as in pid.h) schedules the gains of a pid_controller_t every
 * sample.
 *
 *   E  = r - y                                    (cm)
 *   CE = d(r - y)/dt excluding setpoint jumps = -dy/dt through a second-order low-pass, Tf = ce_filter_tf_s:
 *        yf(k) = (Tf yf(k-1) + h y(k))/(Tf + h)                      (level, cm)
 *        ce(k) = Tf/(Tf + h) ce(k-1) - (yf(k) - yf(k-1))/(Tf + h)    (backward difference, cm/s)
 *   i.e. CE = -s/(Tf s + 1)^2 y: sensor noise of sigma cm at period h reaches CE as about
 *   sigma sqrt(h/(4 Tf^3)) cm/s (a first-order filter would leave sigma/Tf; docs/fuzzy_pid.md).
 *   [Kp Ki Kd] = FIS(ge*E, gce*CE);  Ki := max(Ki, ki_min)  (integral action never switched off)
 *   pid_set_gains(..., retune) then pid_update(r, y)
 *
 * Two ways to read the FIS (fuzzy_pid_config_t.gains_mode):
 *   FUZZY_PID_GAINS_ABSOLUTE (the paper's, the default): inputs in cm and cm/s as above, outputs are the
 *     gains themselves;
 *   FUZZY_PID_GAINS_RELATIVE (the improved fuzzy PID, docs/fuzzy_pid.md section "Improved"): normalised
 *     inputs En = ge E / Es, CEn = gce CE Tce / Es with Es = max(|E| at the last setpoint change,
 *     e_scale_min_cm), so a 1 cm and a 10 cm step see the same schedule; outputs are factors on base gains
 *     that the caller sets every sample (fuzzy_pid_set_base, e.g. a gain_schedule_t's gains at the measured
 *     H2): Kp = fKp Kp0, Ki = fKi Ki0, Kd = fKd Kd0.
 *
 * Gain bounds: a gain that swings the whole pump range (pid.out_min .. pid.out_max, span S cm^3/s) on an
 * error of FUZZY_PID_GAIN_ERROR_CM (about the level sensors' noise and resolution) makes the loop a relay
 * (bang-bang): no .fis may schedule one. ABSOLUTE: the Kp range max <= S / 0.1 cm, Ki max <= S / (0.1 cm
 * 1 s), Kd max <= S 1 s / 0.1 cm (3000 each for the rig's 300 cm^3/s; the shipped file uses 140, 10.5,
 * 420). RELATIVE: each factor's max <= FUZZY_PID_FACTOR_MAX (the shipped improved file uses 1.75).
 *
 * CE uses the measurement only, so a setpoint step does not throw CE to a rim of its universe for one
 * sample. The default shipped system is controller/fis/fuzzy_pid.fis (docs/fuzzy_pid.md explains the
 * universes, the output ranges and the PID structure around it).
 * Pure: no allocation, no I/O; about 140 kB per instance (the fuzzy engine's tables), owned by the caller.
 */
#ifndef TANK_FUZZY_PID_H
#define TANK_FUZZY_PID_H

#include <stdbool.h>
#include <stdint.h>

#include "fuzzy.h"
#include "pid.h"
#include "tank_error.h"

typedef enum {
    FUZZY_PID_OK = 0,
    FUZZY_PID_ERR_NULL,      /* NULL argument */
    FUZZY_PID_ERR_PID,       /* the PID config or retune mode is invalid (err: pid_strerror's text) */
    FUZZY_PID_ERR_FIS,       /* the fuzzy system is invalid (err: fuzzy_validate's message) */
    FUZZY_PID_ERR_SHAPE,     /* the FIS does not have 2 inputs (E, CE) and 3 outputs (Kp, Ki, Kd) */
    FUZZY_PID_ERR_GAINS,     /* an output range admits negative gains (min < 0) or gains above the bounds
                              * (see "Gain bounds"; err names the output, its range and the bound) */
    FUZZY_PID_ERR_SCALING,   /* ge or gce not finite or <= 0 */
    FUZZY_PID_ERR_CE_FILTER, /* ce_filter_tf_s not finite or < 0 */
    FUZZY_PID_ERR_KI_MIN,    /* ki_min not finite or <= 0 */
    FUZZY_PID_ERR_INPUT,     /* fuzzy_pid_update: setpoint or measurement not finite (output held) */
    FUZZY_PID_ERR_RELATIVE,  /* gains_mode unknown, or RELATIVE with e_scale_min_cm or ce_time_s not > 0 */
    FUZZY_PID_ERR_BASE,      /* fuzzy_pid_set_base: a base gain not finite or negative */
} fuzzy_pid_status_t;

typedef enum {
    FUZZY_PID_GAINS_ABSOLUTE = 0, /* FIS outputs are Kp, Ki, Kd; inputs E cm, CE cm/s */
    FUZZY_PID_GAINS_RELATIVE = 1, /* FIS outputs are factors on the base gains; inputs normalised */
} fuzzy_pid_gains_mode_t;

typedef struct {
    pid_config_t pid;          /* structure, limits, anti-windup; its gains are only the start values */
    const fuzzy_config_t *fis; /* copied by init; inputs E, CE; outputs Kp, Ki, Kd in that order */
    double ge;                 /* fuzzy input E = ge * (r - y); > 0, dimensionless (1 = FIS in cm) */
    double gce;                /* fuzzy input CE = gce * ce; > 0 (1 = FIS in cm/s) */
    double ce_filter_tf_s;     /* time constant of each of the two CE low-pass stages, >= 0 s */
    double ki_min;             /* floor of the scheduled Ki, > 0 cm^3/s per (cm s) */
    pid_retune_t retune;       /* how the scheduled gains enter the PID every sample */
    fuzzy_pid_gains_mode_t gains_mode;
    double e_scale_min_cm; /* RELATIVE: least error scale Es, > 0 cm (the scale between setpoint changes) */
    double ce_time_s;      /* RELATIVE: CE is normalised by Es / ce_time_s, > 0 s */
} fuzzy_pid_config_t;

typedef struct {
    double e_cm;
    double ce_cm_s;
    pid_gains_t gains; /* scheduled this sample (after the Ki floor) */
    fuzzy_result_t fuzzy;
    pid_terms_t terms;
} fuzzy_pid_info_t;

typedef struct {
    uint64_t updates;
    uint64_t ki_floor_hits;  /* samples in which the FIS asked for Ki < ki_min */
    uint64_t inputs_clamped; /* samples with E or CE outside the FIS universes */
    uint64_t no_rule_active; /* samples in which no rule fired (gains held at mid-range) */
} fuzzy_pid_stats_t;

typedef struct {
    pid_controller_t pid;
    fuzzy_t fis;
    double ge;
    double gce;
    double ce_tf_s;
    double ki_min;
    pid_retune_t retune;
    bool relative;      /* FUZZY_PID_GAINS_RELATIVE */
    double e_scale_min; /* cm */
    double ce_time;     /* s */
    double e_scale;     /* Es in use, cm */
    double r_prev;      /* setpoint of the last update, cm (a change sets Es) */
    pid_gains_t base;   /* RELATIVE: gains the factors multiply */
    double ce;          /* filtered CE, cm/s */
    double y_f;         /* level after the first CE filter stage, cm */
    bool have_y;
    fuzzy_pid_info_t last;
    fuzzy_pid_stats_t stats;
} fuzzy_pid_t;

/* Gain bounds (see above): the error, cm, and the time, s, over which the largest gain swings the whole
 * pump range; the largest RELATIVE factor. */
#define FUZZY_PID_GAIN_ERROR_CM 0.1
#define FUZZY_PID_GAIN_TIME_S 1.0
#define FUZZY_PID_FACTOR_MAX 10.0

/* Derivative filter time constant of the default config, s: fixed rather than Kd/(Kp N), which the
 * scheduled gains would move between 0.30 and 0.35 s. */
#define FUZZY_PID_DERIV_FILTER_S 0.2

/* |integral| limit of the default config, cm^3/s (see fuzzy_pid_default_config). */
#define FUZZY_PID_INTEGRAL_LIMIT 10000.0

/* Defaults around the shipped .fis (docs/fuzzy_pid.md explains each): pid_default_config() structure with
 * derivative on measurement with a fixed filter Tf = FUZZY_PID_DERIV_FILTER_S, b = 0.85, c = 0, clamping
 * anti-windup, integral limits
 * +-FUZZY_PID_INTEGRAL_LIMIT (the integral holds Kp (1 - b) r besides the pump flow), ge = gce = 1,
 * CE filter 0.5 s, ki_min = 1, PID_RETUNE_ERROR_POSITIONAL (scheduled Kp, Kd act on the error at once,
 * a new Ki only on future increments, the setpoint-weight offset never jumps).
 * cfg->fis is set to NULL: the caller loads the .fis and points at it. */
void fuzzy_pid_default_config(fuzzy_pid_config_t *cfg);

/* Validates and initialises. On error err (may be NULL; file and line stay empty) gets the message of the
 * layer that refused: fuzzy_validate's for FUZZY_PID_ERR_FIS ("rule 4: ..."), pid_strerror's for a PID
 * configuration pid_init refuses, fuzzy_pid_strerror's otherwise; on success it is cleared. self is
 * ~60 kB: allocate it statically or on the heap at start-up. */
fuzzy_pid_status_t fuzzy_pid_init(fuzzy_pid_t *self, const fuzzy_pid_config_t *cfg, tank_error_t *err);

/* One sample (r_cm, y_cm in cm) -> *u in cm^3/s. info may be NULL. On FUZZY_PID_ERR_INPUT nothing changes
 * and *u is the last output. */
fuzzy_pid_status_t fuzzy_pid_update(fuzzy_pid_t *self, double r_cm, double y_cm, double *u,
                                    fuzzy_pid_info_t *info);

/* Bumpless start / switch-over at an operating point: see pid_reset(); the CE filter restarts at 0. */
fuzzy_pid_status_t fuzzy_pid_reset(fuzzy_pid_t *self, double r_cm, double y_cm, double u_cm3s);

/* RELATIVE mode: the base gains the FIS factors multiply from the next update on (e.g. a gain schedule's
 * gains at the measured H2; fuzzy_pid_reset uses them too). FUZZY_PID_ERR_BASE for a gain that is not
 * finite and >= 0 (nothing changes). In ABSOLUTE mode they are stored and unused. */
fuzzy_pid_status_t fuzzy_pid_set_base(fuzzy_pid_t *self, const pid_gains_t *base);

/* Output limits of the PID underneath (pid_set_output_limits), e.g. [0 - ff, q_max - ff] under a
 * feedforward ff added by the caller. */
fuzzy_pid_status_t fuzzy_pid_set_output_limits(fuzzy_pid_t *self, double out_min, double out_max);

/* Output applied by someone else (supervisor, other algorithm): see pid_track(). */
fuzzy_pid_status_t fuzzy_pid_track(fuzzy_pid_t *self, double u_applied);

const char *fuzzy_pid_strerror(fuzzy_pid_status_t status);

#endif
