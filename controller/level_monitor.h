/*
 * level_monitor: plausibility of the two level readings against each other, the pump and the tank physics
 * (issue 11, defect 1: a sensor that fails low must not be trusted). docs/controller.md, "Plausibility",
 * gives each check with its threshold, time to detect, reaction and what it cannot see.
 *
 * Fed once per control period with what the controller received (levels with their status and freshness,
 * the pump flow feedback) and the pump command it sent in the previous period; returns CTRL_FAULT_* bits:
 *
 *   CTRL_FAULT_LEVEL1_IMPLAUSIBLE / CTRL_FAULT_LEVEL2_IMPLAUSIBLE, each from
 *     rate         the reading moved over one of up to three windows (rate_window, rate_window2,
 *                  rate_window3) by more than the tank can over it plus rate_noise (cm) for sensor noise:
 *                  by more than the sum over the window's periods of the period times the larger of the
 *                  rate bounds at its two ends. At each reading a rise is bounded by (inflow max +
 *                  disturbance) / A (tank 1's inflow max: q_max); a fall by (outflows + disturbance - the
 *                  inflow that must still come) / A (at least 0; tank 1: the pump feedback, tank 2: the
 *                  flow from tank 1), outflows and rise inflows inflated, fall inflows shrunk, the area
 *                  shrunk by the uncertainty. This model-based fall bound lets a long window see a slow
 *                  fall: at rest tank 2 can fall only about (disturbance2 + 2 u a2 sqrt(H2)) / A2, not its
 *                  whole outflow;
 *     frozen       the reading has not changed (by half a frame step, 0.0005 cm) while the flow into that
 *                  tank changed by frozen_flow and then frozen_time passed (no real sensor holds still
 *                  then: the level must move by about frozen_flow frozen_time / A);
 *     consistency  the inflow exceeds the most the tank can drain at the reading for consistency_time while
 *                  the reading does not rise: LEVEL1 when the pump feedback (times 1 - uncertainty, minus
 *                  disturbance1) exceeds (a1 + a3) sqrt(H1) (times 1 + uncertainty); LEVEL2 when the flow
 *                  from tank 1, a3 sqrt(H1 - H2) (times 1 - uncertainty, minus disturbance2), exceeds
 *                  a2 sqrt(H2) (times 1 + uncertainty): "H2 reads 0 while H1 is high".
 *   CTRL_FAULT_MODEL_RESIDUAL from
 *     residual     an observer per tank running the nonlinear model of docs/plant_model.md on the commanded
 *                  flow through the pump lag, with output injection from its own sensor and the coupling
 *                  flow taken from the other sensor, and an integrating unknown-input state: d_i (cm^3/s)
 *                  is the inflow the model misses to explain reading i (a drain, a leak, a wrong
 *                  coefficient, or a reading that is not the level). It trips when |d_i| exceeds
 *                  disturbance_i + uncertainty * F_i for residual_time, F_i the low-passed sum of the
 *                  magnitudes of every term of tank i's balance (inflow, outflows, A dH/dt, and for tank 1
 *                  Tc |dQ/dt| for the lag): a plant whose a1..a3, A1, A2, pump gain or lag are off by
 *                  up to `uncertainty` explains its readings within that bound, so an off-nominal plant
 *                  does not trip, while a reading that leaves the physics does.
 * Observer (per tank i, sampled with explicit Euler in sub-steps of at most 10 ms, w = 1 / residual_tau):
 *     A_i dh_i/dt = f_i(h_i, other reading, q) + d_i + A_i 2w (H_i - h_i)
 *         dd_i/dt = A_i w^2 (H_i - h_i)                       (critically damped, both poles at -w)
 *     f_1 = q - a1 r(h_1) - a3 r(h_1 - H_2),  f_2 = a3 r(H_1 - h_2) - a2 r(h_2),  Tc dq/dt = u - q
 * Coupling residual: c = min(d_1, -d_2) > coupling_disturbance + uncertainty * a3 |r(H1 - H2)| (low-passed)
 * for residual_time is MODEL_RESIDUAL too. Both tanks then agree that the model's connection flow, computed
 * from the readings, is too large (tank 1 seems to gain and tank 2 to lose what it should carry): the
 * reading of H1 - H2 is too large, e.g. H2 failing low. A disturbance, a leak or a wrong a1, a2, A, pump
 * gain or lag moves only one tank's d_i, so only a3's error bounds c, and its bound is much tighter than
 * the per-tank ones.
 * In steady state d_i is exactly A_i dH_i/dt - f_i(H_i): the parity residual, filtered by the observer's
 * second-order low pass (a ramp is followed 2 residual_tau late).
 *
 * What needs the pump running: nothing but `frozen` and `consistency` LEVEL1; every check holds off until
 * it has its history (rate: rate_window, residual: 2 residual_tau after a restart).
 *
 * Pure: no allocation, no I/O, no global state; the caller owns the level_monitor_t.
 */
#ifndef TANK_LEVEL_MONITOR_H
#define TANK_LEVEL_MONITOR_H

#include <stdbool.h>
#include <stdint.h>

#include "tank_error.h"

/* Readings kept for the rate check: a rate window / period must be below it. */
#define LEVEL_MONITOR_HISTORY 512u
/* Rate windows: rate_window, rate_window2, rate_window3. */
#define LEVEL_MONITOR_RATE_WINDOWS 3

typedef struct {
    /* the rig and the controller, as the controller is configured */
    double period_s;             /* > 0, the control period */
    double area1_cm2, area2_cm2; /* > 0 */
    double a1, a2, a3;           /* >= 0, cm^(5/2)/s */
    double q_max_cm3s;           /* > 0 */
    double pump_lag_s;           /* >= 0 */
    /* shared allowances */
    double uncertainty;       /* [0, 0.9): relative error of a1..a3, A1, A2, pump gain and lag */
    double disturbance1_cm3s; /* >= 0: unmeasured inflow/outflow allowed into tank 1 */
    double disturbance2_cm3s; /* >= 0: same for tank 2 */
    /* the checks; each off when its bool is false */
    bool rate;
    double rate_window_s;  /* >= period, < LEVEL_MONITOR_HISTORY periods */
    double rate_window2_s; /* 0 (unused) or as rate_window */
    double rate_window3_s; /* 0 (unused) or as rate_window */
    double rate_noise_cm;  /* >= 0 */
    bool frozen;
    double frozen_time_s;    /* > 0 */
    double frozen_flow_cm3s; /* > 0 */
    bool consistency;
    double consistency_time_s; /* > 0 */
    bool residual;
    double residual_tau_s;            /* > 0 */
    double residual_time_s;           /* >= 0 */
    double coupling_disturbance_cm3s; /* >= 0: allowance of the coupling residual */
} level_monitor_config_t;

typedef enum {
    LEVEL_MONITOR_OK = 0,
    LEVEL_MONITOR_ERR_CONFIG, /* a field outside its range (err names it and the range) */
} level_monitor_status_t;

/* What the controller received and sent, once per period. */
typedef struct {
    double level_cm[2]; /* the last E2E-valid reading of tank 1 and 2 as received (cm; NaN if none) */
    bool usable[2];     /* that reading may be used (no SensorFault, NotReady, UnderRange) */
    double q_cmd_cm3s;  /* pump command sent in the previous period (0 when the pump was off) */
    double q_fb_cm3s;   /* last valid pump flow feedback (cm^3/s; NaN if none) */
} level_monitor_input_t;

/* Which check set a bit (for the log and the tests). */
typedef enum {
    LEVEL_MONITOR_CHECK_NONE = 0,
    LEVEL_MONITOR_CHECK_RATE,
    LEVEL_MONITOR_CHECK_FROZEN,
    LEVEL_MONITOR_CHECK_CONSISTENCY,
    LEVEL_MONITOR_CHECK_RESIDUAL,
} level_monitor_check_t;

typedef struct {
    double h_cm, d_cm3s; /* observer level and unknown-input estimate */
    double bound_f;      /* low-passed F_i, cm^3/s */
    double dh_cm_s;      /* observer's dh/dt of the last sub-step */
    uint64_t over;       /* periods |d| > bound in a row */
} level_monitor_observer_t;

typedef struct {
    level_monitor_config_t cfg;
    bool started;
    uint64_t periods;
    unsigned rate_n[LEVEL_MONITOR_RATE_WINDOWS]; /* periods of each rate window (0: unused) */
    unsigned hist_len;                           /* readings kept so far (<= the longest window + 1) */
    unsigned hist_head;                          /* index of the newest */
    double hist[2][LEVEL_MONITOR_HISTORY];       /* H1, H2 readings (cm) */
    double rise[2][LEVEL_MONITOR_HISTORY];       /* largest rise rate of tank 1, 2 at each reading, cm/s */
    double fall[2][LEVEL_MONITOR_HISTORY];       /* largest fall rate (>= 0), cm/s */
    /* Running sums, in fixed point rounded down, of each period's larger bound at its two ends (rise and
     * fall of tank 1, 2): the sum over a window is a difference of two entries, a lower bound of the
     * window's exact sum that lets the rate check skip that sum when the reading is far from it. */
    uint64_t bound_sum[2][2][LEVEL_MONITOR_HISTORY];
    /* frozen */
    double frozen_ref_cm[2];
    double frozen_ref_q[2];
    bool frozen_excited[2];
    uint64_t frozen_excited_period[2];
    /* consistency */
    bool cons_on[2];
    uint64_t cons_since[2];
    double cons_ref_cm[2];
    /* residual */
    double q_hat;
    double q_hat_rate; /* dq/dt of the last period */
    level_monitor_observer_t obs[2];
    double coupling_f;        /* low-passed a3 |r(H1 - H2)|, cm^3/s */
    uint64_t coupling_over;   /* periods the coupling residual is beyond its bound in a row */
    double coupling_max_cm3s; /* largest coupling residual so far */
    /* the check behind each sensor's bit, first seen */
    level_monitor_check_t why[2];
    double d_max_cm3s[2]; /* largest |d_i| so far, for the log */
} level_monitor_t;

/* Validates cfg; self untouched on error (err names the field and its range; may be NULL). */
level_monitor_status_t level_monitor_init(level_monitor_t *self, const level_monitor_config_t *cfg,
                                          tank_error_t *err);

/* Forget everything: the next step starts again from its readings (call when the controller is not in RUN:
 * the checks hold off until they have their history again). */
void level_monitor_restart(level_monitor_t *self);

/* One period: returns the CTRL_FAULT_LEVEL1_IMPLAUSIBLE, CTRL_FAULT_LEVEL2_IMPLAUSIBLE and
 * CTRL_FAULT_MODEL_RESIDUAL conditions found now (0: plausible). A reading that is NaN or not usable skips
 * that sensor's checks this period (the supervisor's own checks own that case). */
uint32_t level_monitor_step(level_monitor_t *self, const level_monitor_input_t *in);

/* Which check set sensor tank's (1 or 2) bit first since the last restart; NONE if none. */
level_monitor_check_t level_monitor_why(const level_monitor_t *self, int tank);

/* "rate", "frozen", "consistency", "residual", "none". */
const char *level_monitor_check_name(level_monitor_check_t check);

#endif
