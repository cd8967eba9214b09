/*
 * pump_curve: what the drive delivers for a command, and the command that delivers a wanted flow.
 *
 * The drive of a real rig is not the ideal one: below its dead band it does not start (0 flow), and above it
 * it delivers a piecewise-linear curve of the command (`hil commission` measures both; the emulator's
 * pump.dead_band / curve_cmd / curve_flow model them the same way). The algorithms think in delivered flow
 * (cm^3/s into tank 1); pump_curve_command turns their output into the command the drive needs, and
 * pump_curve_flow turns a command back into the flow to expect, which is what the feedback check and the
 * level monitor compare with.
 *
 *   flow(c)    = 0                                  c < dead_band
 *              = linear interpolation of the curve  otherwise (end values held beyond the ends)
 *   command(q) = 0                                  q <= 0
 *              = the smallest c >= dead_band with flow(c) >= q (the inverse on a rising segment)
 *              = the last curve command             q above the curve's last flow (the most it delivers)
 *   In the gap 0 < q < flow(dead_band), which the drive cannot deliver, command(q) is the nearer of 0 and
 *   the dead band (q below half of flow(dead_band): 0); the integrator then dithers between them.
 *
 * The ideal drive, (0, 0) .. (300, 300) and no dead band (the defaults), is exact: flow(c) == c and
 * command(q) == q bit for bit (slope exactly 1), so runs without a curve are unchanged.
 *
 * Pure functions of a caller-owned struct; no allocation, no global state.
 */
#ifndef TANK_CONTROLLER_PUMP_CURVE_H
#define TANK_CONTROLLER_PUMP_CURVE_H

#include <stddef.h>

#include "tank_error.h"

/* Most points of a curve (the length of a config list). */
#define PUMP_CURVE_MAX 8u

typedef struct {
    double dead_band_cm3s;            /* commands below it deliver nothing, 0 .. 300 cm^3/s */
    size_t n;                         /* 2 .. PUMP_CURVE_MAX points */
    double cmd_cm3s[PUMP_CURVE_MAX];  /* commands, strictly increasing, cm^3/s */
    double flow_cm3s[PUMP_CURVE_MAX]; /* delivered flows there, non-decreasing, the last above the first */
} pump_curve_t;

typedef enum {
    PUMP_CURVE_OK = 0,
    PUMP_CURVE_ERR_POINTS,   /* not 2 .. PUMP_CURVE_MAX points, or curve_cmd and curve_flow differ in count */
    PUMP_CURVE_ERR_ORDER,    /* commands not strictly increasing, flows decreasing or all equal, or NaN */
    PUMP_CURVE_ERR_DEAD_BAND /* the dead band is negative, NaN, or at or above the last command */
} pump_curve_status_t;

/* Checks and copies the curve (the keys pump.dead_band, pump.curve_cmd, pump.curve_flow). On an error self
 * is untouched and err (may be NULL) names the key, the point and what is allowed, e.g.
 *   "pump.curve_flow point 3 = 80: below point 2 = 88; allowed: non-decreasing flows (a monotonic curve)". */
pump_curve_status_t pump_curve_init(pump_curve_t *self, double dead_band_cm3s, const double *cmd_cm3s,
                                    size_t n_cmd, const double *flow_cm3s, size_t n_flow, tank_error_t *err);

/* The flow the drive delivers for command cmd_cm3s (cm^3/s). */
double pump_curve_flow(const pump_curve_t *self, double cmd_cm3s);

/* The command that delivers flow_cm3s (cm^3/s), >= 0. */
double pump_curve_command(const pump_curve_t *self, double flow_cm3s);

#endif
