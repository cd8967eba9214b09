/*
 * The FMI 2.0 co-simulation entry points of the coupled-tank FMU: type and status translation around
 * fmu_slave (the state machine, the checks and the model). Only fmi2* symbols leave the shared object
 * (fmu_exports.map). Model exchange is not offered; the functions FMI 2.0 lists for capabilities the
 * modelDescription.xml declares absent (FMU state, directional derivatives, input derivatives, asynchronous
 * steps, Integer/String variables) return fmi2Error with a log message.
 */
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_slave.h"
#include "fmu_vars.h"

typedef struct {
    fmu_slave_t slave; /* first: the instance must not move (CVODE keeps a pointer into it) */
    fmi2CallbackFunctions cb;
    char name[128];
} fmi2_instance_t;

/* FMI 2 loggers take a printf format: a '%' of the text is doubled so that it prints as itself. */
static void fmi2_log(void *user, fmu_slave_status_t status, const char *category, const char *message)
{
    const fmi2_instance_t *inst = user;
    if (inst->cb.logger == NULL) {
        return;
    }
    char text[1600];
    size_t k = 0;
    for (const char *p = message; *p != '\0' && k + 2 < sizeof text; ++p) {
        text[k++] = *p;
        if (*p == '%') {
            text[k++] = '%';
        }
    }
    text[k] = '\0';
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status == FMU_SLAVE_OK ? fmi2OK : fmi2Error,
                    category, text);
}

static fmi2Status fmi2_status(fmu_slave_status_t st)
{
    return st == FMU_SLAVE_OK ? fmi2OK : fmi2Error;
}

static fmu_slave_t *fmi2_slave(fmi2Component c)
{
    return c == NULL ? NULL : &((fmi2_instance_t *)c)->slave;
}

/* Every call on a NULL instance: there is nobody to log to. */
#define FMI2_SLAVE_OR_ERROR(c, s)                                                                            \
    fmu_slave_t *s = fmi2_slave(c);                                                                          \
    if (s == NULL) {                                                                                         \
        return fmi2Error;                                                                                    \
    }

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    FMI2_SLAVE_OR_ERROR(c, s);
    (void)nCategories;
    (void)categories;
    s->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    fmi2_instance_t *inst = calloc(1, sizeof(*inst));
    if (inst == NULL) {
        return NULL;
    }
    if (functions != NULL) {
        inst->cb = *functions;
    }
    (void)snprintf(inst->name, sizeof inst->name, "%s",
                   instanceName != NULL ? instanceName : "coupled_tanks");
    fmu_slave_init(&inst->slave, fmi2_log, inst, loggingOn != fmi2False);
    char token[39];
    fmu_vars_token(token);
    const char *why = NULL;
    char text[160];
    if (fmuType != fmi2CoSimulation) {
        why = "fmuType is not fmi2CoSimulation: this FMU offers co-simulation only";
    } else if (fmuGUID == NULL || strcmp(fmuGUID, token) != 0) {
        (void)snprintf(text, sizeof text,
                       "fmuGUID '%s' is not this binary's %s (stale modelDescription.xml?)",
                       fmuGUID != NULL ? fmuGUID : "(null)", token);
        why = text;
    }
    if (why != NULL) {
        (void)fmu_slave_refuse(&inst->slave, "fmi2Instantiate", why);
        free(inst);
        return NULL;
    }
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    fmu_slave_t *s = fmi2_slave(c);
    if (s == NULL) {
        return;
    }
    fmu_slave_destroy(s);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    /* The model integrates to its parameters rtol/atol (its validated accuracy); the stop time only ends
     * the master's loop. */
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    return fmi2_status(fmu_slave_setup(s, "fmi2SetupExperiment", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    return fmi2_status(fmu_slave_enter_init(s, "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    return fmi2_status(fmu_slave_exit_init(s, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    return fmi2_status(fmu_slave_terminate(s, "fmi2Terminate"));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    return fmi2_status(fmu_slave_reset(s, "fmi2Reset"));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    FMI2_SLAVE_OR_ERROR(c, s);
    return fmi2_status(fmu_slave_get_real(s, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    FMI2_SLAVE_OR_ERROR(c, s);
    return fmi2_status(fmu_slave_set_real(s, "fmi2SetReal", vr, nvr, value));
}

/* Booleans go through a bool array in slices (fmi2Boolean is an int). */
enum { FMI2_BOOL_SLICE = 32 };

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    FMI2_SLAVE_OR_ERROR(c, s);
    if (nvr > 0 && value == NULL) {
        return fmi2_status(fmu_slave_refuse(s, "fmi2GetBoolean", "NULL value array"));
    }
    for (size_t i = 0; i < nvr; i += FMI2_BOOL_SLICE) {
        const size_t n = nvr - i < FMI2_BOOL_SLICE ? nvr - i : FMI2_BOOL_SLICE;
        bool b[FMI2_BOOL_SLICE];
        if (fmu_slave_get_boolean(s, "fmi2GetBoolean", vr == NULL ? NULL : vr + i, n, b) != FMU_SLAVE_OK) {
            return fmi2Error;
        }
        for (size_t k = 0; k < n; ++k) {
            value[i + k] = b[k] ? fmi2True : fmi2False;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    FMI2_SLAVE_OR_ERROR(c, s);
    if (nvr > 0 && value == NULL) {
        return fmi2_status(fmu_slave_refuse(s, "fmi2SetBoolean", "NULL value array"));
    }
    for (size_t i = 0; i < nvr; i += FMI2_BOOL_SLICE) {
        const size_t n = nvr - i < FMI2_BOOL_SLICE ? nvr - i : FMI2_BOOL_SLICE;
        bool b[FMI2_BOOL_SLICE];
        for (size_t k = 0; k < n; ++k) {
            b[k] = value[i + k] != fmi2False;
        }
        if (fmu_slave_set_boolean(s, "fmi2SetBoolean", vr == NULL ? NULL : vr + i, n, b) != FMU_SLAVE_OK) {
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* The FMU has no Integer or String variables: any reference is unknown, an empty list is fine. */
static fmi2Status fmi2_no_such_type(fmi2Component c, const char *call, size_t nvr)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    if (nvr == 0) {
        return fmi2OK;
    }
    return fmi2_status(fmu_slave_refuse(s, call, "this FMU has no variables of that type"));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return fmi2_no_such_type(c, "fmi2GetInteger", nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return fmi2_no_such_type(c, "fmi2SetInteger", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr;
    (void)value;
    return fmi2_no_such_type(c, "fmi2GetString", nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr;
    (void)value;
    return fmi2_no_such_type(c, "fmi2SetString", nvr);
}

/* Capabilities declared false in modelDescription.xml. */
static fmi2Status fmi2_unsupported(fmi2Component c, const char *call)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    return fmi2_status(fmu_slave_refuse(s, call, "not supported by this FMU (see its modelDescription.xml)"));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return fmi2_unsupported(c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return fmi2_unsupported(c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return fmi2_unsupported(c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return fmi2_unsupported(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return fmi2_unsupported(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return fmi2_unsupported(c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fmi2_unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fmi2_unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fmi2_unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    FMI2_SLAVE_OR_ERROR(c, s);
    (void)noSetFMUStatePriorToCurrentPoint;
    return fmi2_status(fmu_slave_do_step(s, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return fmi2_unsupported(c, "fmi2CancelStep");
}

/* doStep never runs asynchronously, so there is no pending status to ask about. */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return fmi2_unsupported(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    FMI2_SLAVE_OR_ERROR(c, slave);
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = slave->value[FMU_VAR_TIME];
        return fmi2OK;
    }
    return fmi2_unsupported(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return fmi2_unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    FMI2_SLAVE_OR_ERROR(c, slave);
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2_unsupported(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return fmi2_unsupported(c, "fmi2GetStringStatus");
}
