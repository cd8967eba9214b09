/*
 * loop_metrics: step and load-disturbance figures of a sampled closed-loop response, for the closed-loop
 * tests (the definitions of docs/metrics.md, on samples y[k] at t_k = k dt).
 */
#ifndef LOOP_METRICS_H
#define LOOP_METRICS_H

#include <stdbool.h>
#include <stddef.h>

/* Step metrics of y(t) sampled at t_k = k dt from a step y0 -> r at t = 0. */
typedef struct {
    double overshoot_pct;
    double rise_s;     /* 10 % -> 90 % of the step */
    double settling_s; /* last exit from the 2 % band */
    double final_error_cm;
} loop_metrics_step_t;

loop_metrics_step_t loop_metrics_step(const double *y, size_t n, double dt_s, double y0, double r);

/* Disturbance metrics of y from sample k_dist on: largest |y - r| and the time after the disturbance when
 * |y - r| < band_cm for good (negative if never). */
typedef struct {
    double max_dev_cm;
    double recovery_s;
    double final_error_cm;
} loop_metrics_dist_t;

loop_metrics_dist_t loop_metrics_dist(const double *y, size_t n, size_t k_dist, double dt_s, double r,
                                      double band_cm);

#endif
