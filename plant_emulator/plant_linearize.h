/*
 * plant_linearize: `tank-plant linearize`, the linearisation of the configured nonlinear rig at the steady
 * state of a tank-2 level (tank_linearize.h) reported as text or as one JSON object for the design tools
 * (scripts/hiltools/loop.py, tuning.py). The model keys (model.area1/2, a1..a3, tc, qmax, rim1/2, h_eps)
 * define the plant whatever model.type says; disturbance.qd1/qd2 are not part of the operating point (it
 * has no disturbance flow). The tank-2 sensor's delay (level2.delay) and the plant period are reported
 * beside the model for the loop analysis, not folded into it.
 *
 * JSON schema (one object, numbers in the units of the names; matrices as lists of rows; polynomials
 * in s from the highest power down):
 *   {"h2_cm", "h1_cm", "qp_cm3s", "states": ["h1","h2","qp"], "inputs": ["q_cmd","qd1","qd2"],
 *    "outputs": ["h1","h2"], "A", "B", "C", "D",
 *    "tf": {"q_cmd->h2": {"num", "den", "dc_gain"}, "q_cmd->h1", "qd2->h2", "qp->h2"},
 *    "poles", "time_constants_s", "dc_gain_h2_cm_per_cm3s", "pump_lag_s", "qmax_cm3s",
 *    "sensor_delay_s", "sample_period_s",
 *    "paper": {"tau1_s", "tau2_s", "k1", "k2", "k12", "k21"}}
 */
#ifndef TANK_PLANT_LINEARIZE_H
#define TANK_PLANT_LINEARIZE_H

#include <stdbool.h>
#include <stdio.h>

#include "plant_config.h"
#include "tank_error.h"

typedef enum {
    PLANT_LINEARIZE_OK = 0,
    PLANT_LINEARIZE_ERR_POINT, /* no steady state (or a bad model) at that H2: err names the limit */
    PLANT_LINEARIZE_ERR_IO,    /* writing to out failed */
} plant_linearize_status_t;

/* Linearises cfg's rig at h2_cm and writes the report to out: text, or JSON when json is true. err (may
 * be NULL) says what failed. */
plant_linearize_status_t plant_linearize_report(const plant_config_t *cfg, double h2_cm, bool json, FILE *out,
                                                tank_error_t *err);

#endif
