/*
 * gain_schedule: PID gains as a function of the operating point, interpolated in a table.
 *
 * The table holds n operating points H2_1 < H2_2 < ... < H2_n (cm) with parallel-form gains Kp, Ki, Kd
 * (units as in pid.h) at each, e.g. SIMC gains from the rig's linearisation at each H2 (docs/pid.md,
 * "Gain scheduling"). gain_schedule_lookup interpolates each gain linearly in H2 between neighbouring
 * points and holds the end points' gains outside the table, so the gains are a continuous function of H2
 * (no jumps for the bumpless retune to absorb). One point is a fixed-gain PID.
 * Pure: no allocation, no I/O; the caller owns the gain_schedule_t.
 */
#ifndef TANK_GAIN_SCHEDULE_H
#define TANK_GAIN_SCHEDULE_H

#include <stddef.h>

#include "pid.h"
#include "tank_error.h"

#define GAIN_SCHEDULE_MAX_POINTS 8

typedef enum {
    GAIN_SCHEDULE_OK = 0,
    GAIN_SCHEDULE_ERR_NULL,  /* NULL argument */
    GAIN_SCHEDULE_ERR_COUNT, /* n is 0 or above GAIN_SCHEDULE_MAX_POINTS, or the columns differ in length */
    GAIN_SCHEDULE_ERR_ORDER, /* the operating points are not finite and strictly increasing */
    GAIN_SCHEDULE_ERR_GAIN,  /* a gain is not finite or negative */
} gain_schedule_status_t;

typedef struct {
    size_t n;
    double h2_cm[GAIN_SCHEDULE_MAX_POINTS];
    pid_gains_t gains[GAIN_SCHEDULE_MAX_POINTS];
} gain_schedule_t;

/* The table's columns: h2_cm[0..n_h2), kp[0..n_kp), ... ; all four lengths must be equal. On error self is
 * untouched and err (may be NULL) names the problem, the point and what is allowed, e.g.
 * "schedule.h2 must increase strictly: point 2 (9 cm) is not above point 1 (9 cm)". */
gain_schedule_status_t gain_schedule_init(gain_schedule_t *self, const double *h2_cm, size_t n_h2,
                                          const double *kp, size_t n_kp, const double *ki, size_t n_ki,
                                          const double *kd, size_t n_kd, tank_error_t *err);

/* Gains at operating point h2_cm: linear interpolation between the neighbouring points, the end point's
 * gains outside the table (and for a non-finite h2_cm, the first point's). */
pid_gains_t gain_schedule_lookup(const gain_schedule_t *self, double h2_cm);

#endif
