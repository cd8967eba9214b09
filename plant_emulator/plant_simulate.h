/*
 * plant_simulate: `tank-plant simulate`, the model without CAN. Reads a command file (plant_csv), runs the
 * configured model (nonlinear or linear, disturbances and outlet coefficients from the configuration)
 * and writes one STATES.csv row per sample period.
 *
 * Each command holds from its row's time until the next row's (the model is integrated exactly to a
 * command change even between sample instants); the last row's time ends the run. Rows are written at
 * t = k * time.period for k = 0 .. floor(t_end / time.period). q_cmd is the command in force from that
 * instant on, after the model's clamp to [0, model.qmax].
 *
 * Events (optional, as for `tank-plant run`): an event at T takes effect at the first sample instant >= T.
 * Only the model's keys act here (disturbance.qd1/qd2, model.a1/a2/a3); sensor and pump faults have no
 * node to act on and are ignored.
 *
 * Allocates the command rows (not a control loop); frees everything before returning.
 */
#ifndef TANK_PLANT_SIMULATE_H
#define TANK_PLANT_SIMULATE_H

#include <signal.h>
#include <stddef.h>
#include <stdio.h>

#include "plant_config.h"
#include "tank_config.h"
#include "tank_config_events.h"
#include "tank_error.h"
#include "tank_model.h"

typedef enum {
    PLANT_SIMULATE_OK = 0,
    PLANT_SIMULATE_ERR_INPUT,  /* malformed command file (err has the file and line) */
    PLANT_SIMULATE_ERR_CONFIG, /* the model refused the configuration */
    PLANT_SIMULATE_ERR_MODEL,  /* CVODE failed (message has the time and the CVODE flag) */
    PLANT_SIMULATE_ERR_IO,     /* writing the output failed, or out of memory */
    PLANT_SIMULATE_STOPPED,    /* *stop became non-zero: the rows up to the last sample are written */
} plant_simulate_status_t;

/* Runs the simulation; on error err (may be NULL) says what went wrong. in_name names the input in
 * messages. events may be NULL; it is advanced. stats (may be NULL) receives the model's CVODE counters
 * at the end of the run (also after a model failure; all zero if the model never started). stop (may be
 * NULL; a signal handler's flag) is read once per sample period: non-zero ends the run with
 * PLANT_SIMULATE_STOPPED after the last complete row, the output flushed (err then says at which time). */
plant_simulate_status_t plant_simulate_run(const plant_config_t *cfg, tank_config_events_t *events, FILE *in,
                                           const char *in_name, FILE *out, tank_model_stats_t *stats,
                                           const volatile sig_atomic_t *stop, tank_error_t *err);

#endif
