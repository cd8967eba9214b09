/*
 * fmu_slave: one instance of the coupled-tank co-simulation FMU, independent of the FMI version. The FMI
 * 2.0 and 3.0 entry points (fmi2_functions.c, fmi3_functions.c) are thin wrappers that translate types
 * and statuses and call these functions; the model is plant_emulator/model's tank_model (the emulator's
 * own code, nonlinear plant, its default Adams integrator and the tolerances of the parameters rtol, atol).
 *
 * States (the FMI 2.0/3.0 co-simulation state machine, without event mode):
 *   INSTANTIATED --enter_init--> INIT --exit_init--> STEP --terminate--> TERMINATED
 *   any state --reset--> INSTANTIATED;  a failed step (CVODE) --> FAILED (only get, reset, free)
 * What may be set where (fmu_vars causality/variability): fixed parameters in INSTANTIATED and INIT,
 * tunable parameters (a1..a3) and inputs also in STEP; outputs and time never. Get works in every state;
 * before exit_init the outputs show the start values (Q12 from the starting heads, without the
 * regularisation of the model's square root near 0).
 *
 * Errors: every call returns FMU_SLAVE_OK or FMU_SLAVE_ERROR; an error always goes through the log
 * function first, one sentence naming the call, the variable, the value and what is allowed. A refused
 * call (wrong state, unknown value reference, wrong type, out-of-range or non-finite value, inconsistent
 * parameters) changes nothing and leaves the state as it was; a failed doStep enters FAILED.
 *
 * Memory: exit_init allocates the model (tank_model_init: SUNDIALS); reset and destroy free it. The
 * struct is caller-owned and must not move between exit_init and destroy (CVODE keeps a pointer). No
 * global state; one instance per thread.
 */
#ifndef FMU_SLAVE_H
#define FMU_SLAVE_H

#include <stdbool.h>
#include <stddef.h>

#include "fmu_vars.h"
#include "tank_model.h"

typedef enum {
    FMU_SLAVE_INSTANTIATED = 0,
    FMU_SLAVE_INIT = 1,
    FMU_SLAVE_STEP = 2,
    FMU_SLAVE_TERMINATED = 3,
    FMU_SLAVE_FAILED = 4,
} fmu_slave_state_t;

typedef enum { FMU_SLAVE_OK = 0, FMU_SLAVE_ERROR = 1 } fmu_slave_status_t;

/* Receives every error (status ERROR) and, while logging is on, the informational messages (status OK,
 * category "logCalls"). message is valid only during the call. */
typedef void (*fmu_slave_log_fn)(void *user, fmu_slave_status_t status, const char *category,
                                 const char *message);

typedef struct {
    fmu_slave_state_t state;
    double value[FMU_VARS_COUNT]; /* every variable; booleans 0/1 */
    double start_s;               /* start time of the experiment */
    bool logging_on;
    fmu_slave_log_fn log;
    void *log_user;
    bool model_up;
    tank_model_t model;
} fmu_slave_t;

/* Sets every start value, state INSTANTIATED. log may be NULL (nothing is reported). No allocation. */
void fmu_slave_init(fmu_slave_t *self, fmu_slave_log_fn log, void *log_user, bool logging_on);

/* Frees the model. Safe to call twice and on an instance whose init never allocated. */
void fmu_slave_destroy(fmu_slave_t *self);

/* call names the FMI function in messages (e.g. "fmi2SetReal"). */
fmu_slave_status_t fmu_slave_set_real(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                      const double *values);
fmu_slave_status_t fmu_slave_get_real(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                      double *values);
fmu_slave_status_t fmu_slave_set_boolean(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                         const bool *values);
fmu_slave_status_t fmu_slave_get_boolean(fmu_slave_t *self, const char *call, const unsigned *vr, size_t n,
                                         bool *values);

/* The start time of the experiment (s, finite); only in INSTANTIATED. */
fmu_slave_status_t fmu_slave_setup(fmu_slave_t *self, const char *call, double start_s);

fmu_slave_status_t fmu_slave_enter_init(fmu_slave_t *self, const char *call);

/* Checks the parameters together (H1_start <= rim1, H2_start <= rim2, Qp_start <= Qmax) and starts the
 * model; ERROR (nothing allocated, state INIT) when they are inconsistent or SUNDIALS cannot allocate. */
fmu_slave_status_t fmu_slave_exit_init(fmu_slave_t *self, const char *call);

/* Integrates from t_s (must be the instance's time to round-off) to t_s + h_s (h_s > 0) with the inputs
 * held. */
fmu_slave_status_t fmu_slave_do_step(fmu_slave_t *self, const char *call, double t_s, double h_s);

fmu_slave_status_t fmu_slave_terminate(fmu_slave_t *self, const char *call);

/* Back to INSTANTIATED with every start value (frees the model). Allowed in every state. */
fmu_slave_status_t fmu_slave_reset(fmu_slave_t *self, const char *call);

/* Reports an error for the wrappers' own checks (NULL arguments, unsupported functions). Returns ERROR. */
fmu_slave_status_t fmu_slave_refuse(fmu_slave_t *self, const char *call, const char *what);

/* Name of a state ("Instantiated", "InitializationMode", "StepMode", "Terminated", "Error"). */
const char *fmu_slave_state_name(fmu_slave_state_t state);

#endif
