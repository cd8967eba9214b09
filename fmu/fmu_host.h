/*
 * fmu_host: a plant from an FMI 2.0 or 3.0 co-simulation FMU behind the emulator's nodes (model.kind = fmu,
 * docs/fmi.md). Unpacks the FMU into a private temporary directory (fmu_zip), reads its
 * modelDescription.xml (fmu_md), loads binaries/<platform>/<modelIdentifier>.so with dlopen, maps the
 * configured variable names onto the plant's signals (pump flow command and the two disturbance flows in,
 * the two levels out, optionally the delivered pump flow out and three parameters for the initial state)
 * and steps it.
 *
 * Capability flags are respected: an FMU with canHandleVariableCommunicationStepSize = false is stepped only
 * by the step it was opened with (another step size is refused with ERR_STEP_SIZE before the FMU is
 * called); FMI 3.0's fixedInternalStepSize must divide the step; needsExecutionTool and model-exchange-only
 * FMUs are refused at start-up. No event mode, no early return, no FMU state (the importer needs none).
 *
 * Errors (every call returns a status and fills the caller's err, may be NULL): start-up problems name the
 * FMU file and, for a variable, the config key, the name and the names that would do; a failing step names
 * the time, the FMI status and the FMU's last log message. After a failed step the instance only answers
 * fmu_host_outputs (the values of the last good step) and fmu_host_close.
 *
 * Memory and threads: fmu_host_open allocates (the instance, the unpacked files, the loaded library);
 * fmu_host_close frees everything and removes the directory. set_inputs, step and outputs do not allocate
 * (the FMU itself may). One instance per thread; no global state here (the loaded FMU may have its own).
 */
#ifndef FMU_HOST_H
#define FMU_HOST_H

#include <stdbool.h>

#include "tank_error.h"

typedef enum {
    FMU_HOST_OK = 0,
    FMU_HOST_ERR_ARCHIVE,     /* the file is missing, not a ZIP archive, or damaged */
    FMU_HOST_ERR_DESCRIPTION, /* modelDescription.xml missing, malformed, or an FMI version other than 2/3 */
    FMU_HOST_ERR_KIND,        /* no co-simulation interface, or it needs an external tool */
    FMU_HOST_ERR_PLATFORM,    /* no binary for this platform, dlopen failed, or an FMI function is missing */
    FMU_HOST_ERR_VARIABLE,    /* a mapped name is not in the FMU or has the wrong type or causality */
    FMU_HOST_ERR_START,       /* instantiation, a start value or initialisation failed */
    FMU_HOST_ERR_STEP_SIZE,   /* a step size the FMU's capabilities forbid */
    FMU_HOST_ERR_STEP,        /* doStep failed, discarded, or the FMU asked to terminate */
    FMU_HOST_ERR_INPUT,       /* a non-finite input, or a non-zero flow on an input that is not connected */
    FMU_HOST_ERR_SYSTEM,      /* out of memory, or the temporary directory cannot be made */
} fmu_host_status_t;

/* Names of the FMU's variables. "" means not connected (allowed for qd1, qd2, qp and the three init
 * parameters; the others are required). The strings are copied by fmu_host_open. */
typedef struct {
    const char *path;                        /* the .fmu file */
    const char *qc, *qd1, *qd2;              /* inputs (Real/Float64, causality input), cm^3/s */
    const char *h1, *h2;                     /* outputs (Real/Float64, causality output), cm */
    const char *qp;                          /* optional output: pump flow delivered, cm^3/s */
    const char *h1_init, *h2_init, *qp_init; /* optional Real variables set before initialisation */
    double h1_init_cm, h2_init_cm, qp_init_cm3s;
    /* More start values, "NAME=VALUE,NAME=VALUE" ("" or NULL: none): parameters of the FMU set before
     * initialisation, after the three init values. */
    const char *starts;
    double step_s; /* communication step the caller will use, > 0 */
    /* Names the keys in messages, e.g. "model.fmu_" gives "model.fmu_h1 = 'x'". */
    const char *key_prefix;
} fmu_host_config_t;

typedef struct {
    double t_s;
    double h1_cm, h2_cm;
    bool has_qp;
    double qp_cm3s; /* 0 when has_qp is false */
} fmu_host_outputs_t;

typedef struct fmu_host fmu_host_t;

/* Opens, instantiates and initialises the FMU at t = 0; *out is the instance (NULL on failure, everything
 * already cleaned up). */
fmu_host_status_t fmu_host_open(fmu_host_t **out, const fmu_host_config_t *cfg, tank_error_t *err);

/* Inputs for the next step (cm^3/s, finite); a non-zero value on an unconnected input is ERR_INPUT. */
fmu_host_status_t fmu_host_set_inputs(fmu_host_t *self, double qc_cm3s, double qd1_cm3s, double qd2_cm3s,
                                      tank_error_t *err);

/* One communication step of dt_s (> 0) with the inputs set. */
fmu_host_status_t fmu_host_step(fmu_host_t *self, double dt_s, tank_error_t *err);

/* The outputs after the last good step (or initialisation). */
void fmu_host_outputs(const fmu_host_t *self, fmu_host_outputs_t *out);

/* canHandleVariableCommunicationStepSize of the FMU. */
bool fmu_host_variable_step(const fmu_host_t *self);

/* "FMI 2.0 co-simulation FMU 'name' (file)", for messages. */
const char *fmu_host_describe(const fmu_host_t *self);

/* Terminates (when initialised and not failed fatally), frees the instance, unloads the library and removes
 * the temporary directory. NULL is ignored. */
void fmu_host_close(fmu_host_t *self);

/* Static name of a status. */
const char *fmu_host_strerror(fmu_host_status_t st);

#endif
