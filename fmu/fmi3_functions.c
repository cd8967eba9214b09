/*
 * The FMI 3.0 co-simulation entry points of the coupled-tank FMU: type and status translation around
 * fmu_slave. Only fmi3* symbols leave the shared object (fmu_exports.map). FMI 3.0 asks every FMU to export
 * the whole API; what the modelDescription.xml declares absent (model exchange, scheduled execution, event
 * mode, clocks, FMU state, derivatives, the integer/string/binary types) returns fmi3Error with a log
 * message, or fmi3OK for an empty request of a type the FMU does not have.
 */
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_slave.h"
#include "fmu_vars.h"

typedef struct {
    fmu_slave_t slave; /* first: the instance must not move (CVODE keeps a pointer into it) */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} fmi3_instance_t;

static void fmi3_log(void *user, fmu_slave_status_t status, const char *category, const char *message)
{
    const fmi3_instance_t *inst = user;
    if (inst->log != NULL) {
        inst->log(inst->env, status == FMU_SLAVE_OK ? fmi3OK : fmi3Error, category, message);
    }
}

static fmi3Status fmi3_status(fmu_slave_status_t st)
{
    return st == FMU_SLAVE_OK ? fmi3OK : fmi3Error;
}

static fmu_slave_t *fmi3_slave(fmi3Instance instance)
{
    return instance == NULL ? NULL : &((fmi3_instance_t *)instance)->slave;
}

#define FMI3_SLAVE_OR_ERROR(instance, s)                                                                     \
    fmu_slave_t *s = fmi3_slave(instance);                                                                   \
    if (s == NULL) {                                                                                         \
        return fmi3Error;                                                                                    \
    }

/* Scalar variables only: one value per reference. */
static bool fmi3_scalar(fmu_slave_t *s, const char *call, size_t nvr, size_t nvalues)
{
    if (nvr == nvalues) {
        return true;
    }
    char text[128];
    (void)snprintf(text, sizeof text,
                   "nValues = %zu differs from nValueReferences = %zu (every variable is scalar)", nvalues,
                   nvr);
    (void)fmu_slave_refuse(s, call, text);
    return false;
}

static fmi3Status fmi3_unsupported(fmi3Instance instance, const char *call)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    return fmi3_status(fmu_slave_refuse(s, call, "not supported by this FMU (see its modelDescription.xml)"));
}

/* A type the FMU has no variable of: an empty request succeeds, any reference is unknown. */
static fmi3Status fmi3_no_such_type(fmi3Instance instance, const char *call, size_t nvr)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    if (nvr == 0) {
        return fmi3OK;
    }
    return fmi3_status(fmu_slave_refuse(s, call, "this FMU has no variables of that type"));
}

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    (void)nCategories;
    (void)categories;
    s->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU offers co-simulation only");
    }
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)instanceName;
    (void)resourcePath;
    (void)visible;
    /* The FMU never returns early and offers no intermediate update, so these change nothing. */
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    fmi3_instance_t *inst = calloc(1, sizeof(*inst));
    if (inst == NULL) {
        return NULL;
    }
    inst->env = instanceEnvironment;
    inst->log = logMessage;
    fmu_slave_init(&inst->slave, fmi3_log, inst, loggingOn);
    char token[39];
    fmu_vars_token(token);
    char text[192];
    const char *why = NULL;
    if (eventModeUsed) {
        why = "eventModeUsed = true, but this FMU has no event mode (hasEventMode = false)";
    } else if (instantiationToken == NULL || strcmp(instantiationToken, token) != 0) {
        (void)snprintf(text, sizeof text,
                       "instantiationToken '%s' is not this binary's %s (stale modelDescription.xml?)",
                       instantiationToken != NULL ? instantiationToken : "(null)", token);
        why = text;
    }
    if (why != NULL) {
        (void)fmu_slave_refuse(&inst->slave, "fmi3InstantiateCoSimulation", why);
        free(inst);
        return NULL;
    }
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU offers co-simulation only");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    fmu_slave_t *s = fmi3_slave(instance);
    if (s == NULL) {
        return;
    }
    fmu_slave_destroy(s);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    /* The model integrates to its parameters rtol/atol; the stop time only ends the importer's loop. */
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (fmu_slave_setup(s, "fmi3EnterInitializationMode", startTime) != FMU_SLAVE_OK) {
        return fmi3Error;
    }
    return fmi3_status(fmu_slave_enter_init(s, "fmi3EnterInitializationMode"));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    return fmi3_status(fmu_slave_exit_init(s, "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return fmi3_unsupported(instance, "fmi3EnterEventMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    return fmi3_status(fmu_slave_terminate(s, "fmi3Terminate"));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    return fmi3_status(fmu_slave_reset(s, "fmi3Reset"));
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    if (!fmi3_scalar(s, "fmi3GetFloat64", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return fmi3_status(fmu_slave_get_real(s, "fmi3GetFloat64", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    if (!fmi3_scalar(s, "fmi3SetFloat64", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return fmi3_status(fmu_slave_set_real(s, "fmi3SetFloat64", valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    if (!fmi3_scalar(s, "fmi3GetBoolean", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return fmi3_status(fmu_slave_get_boolean(s, "fmi3GetBoolean", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    if (!fmi3_scalar(s, "fmi3SetBoolean", nValueReferences, nValues)) {
        return fmi3Error;
    }
    return fmi3_status(fmu_slave_set_boolean(s, "fmi3SetBoolean", valueReferences, nValueReferences, values));
}

/* The types without variables: get and set of each. */
#define FMI3_NO_TYPE_GET(fn, T)                                                                              \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[],                         \
                  size_t nValueReferences, T values[], size_t nValues)                                       \
    {                                                                                                        \
        (void)valueReferences;                                                                               \
        (void)values;                                                                                        \
        (void)nValues;                                                                                       \
        return fmi3_no_such_type(instance, #fn, nValueReferences);                                           \
    }
#define FMI3_NO_TYPE_SET(fn, T)                                                                              \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[],                         \
                  size_t nValueReferences, const T values[], size_t nValues)                                 \
    {                                                                                                        \
        (void)valueReferences;                                                                               \
        (void)values;                                                                                        \
        (void)nValues;                                                                                       \
        return fmi3_no_such_type(instance, #fn, nValueReferences);                                           \
    }

FMI3_NO_TYPE_GET(fmi3GetFloat32, fmi3Float32)
FMI3_NO_TYPE_GET(fmi3GetInt8, fmi3Int8)
FMI3_NO_TYPE_GET(fmi3GetUInt8, fmi3UInt8)
FMI3_NO_TYPE_GET(fmi3GetInt16, fmi3Int16)
FMI3_NO_TYPE_GET(fmi3GetUInt16, fmi3UInt16)
FMI3_NO_TYPE_GET(fmi3GetInt32, fmi3Int32)
FMI3_NO_TYPE_GET(fmi3GetUInt32, fmi3UInt32)
FMI3_NO_TYPE_GET(fmi3GetInt64, fmi3Int64)
FMI3_NO_TYPE_GET(fmi3GetUInt64, fmi3UInt64)
FMI3_NO_TYPE_GET(fmi3GetString, fmi3String)
FMI3_NO_TYPE_SET(fmi3SetFloat32, fmi3Float32)
FMI3_NO_TYPE_SET(fmi3SetInt8, fmi3Int8)
FMI3_NO_TYPE_SET(fmi3SetUInt8, fmi3UInt8)
FMI3_NO_TYPE_SET(fmi3SetInt16, fmi3Int16)
FMI3_NO_TYPE_SET(fmi3SetUInt16, fmi3UInt16)
FMI3_NO_TYPE_SET(fmi3SetInt32, fmi3Int32)
FMI3_NO_TYPE_SET(fmi3SetUInt32, fmi3UInt32)
FMI3_NO_TYPE_SET(fmi3SetInt64, fmi3Int64)
FMI3_NO_TYPE_SET(fmi3SetUInt64, fmi3UInt64)
FMI3_NO_TYPE_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return fmi3_no_such_type(instance, "fmi3GetBinary", nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return fmi3_no_such_type(instance, "fmi3SetBinary", nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return fmi3_no_such_type(instance, "fmi3GetClock", nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return fmi3_no_such_type(instance, "fmi3SetClock", nValueReferences);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return fmi3_unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return fmi3_unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return fmi3_unsupported(instance, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    (void)FMUState;
    return fmi3_unsupported(instance, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return fmi3_unsupported(instance, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    (void)size;
    return fmi3_unsupported(instance, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return fmi3_unsupported(instance, "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return fmi3_unsupported(instance, "fmi3DeserializeFMUState");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fmi3_unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fmi3_unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return fmi3_unsupported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return fmi3_unsupported(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)intervals;
    (void)qualifiers;
    return fmi3_no_such_type(instance, "fmi3GetIntervalDecimal", nValueReferences);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return fmi3_no_such_type(instance, "fmi3GetIntervalFraction", nValueReferences);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)shifts;
    return fmi3_no_such_type(instance, "fmi3GetShiftDecimal", nValueReferences);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    return fmi3_no_such_type(instance, "fmi3GetShiftFraction", nValueReferences);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences;
    (void)intervals;
    return fmi3_no_such_type(instance, "fmi3SetIntervalDecimal", nValueReferences);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    return fmi3_no_such_type(instance, "fmi3SetIntervalFraction", nValueReferences);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)shifts;
    return fmi3_no_such_type(instance, "fmi3SetShiftDecimal", nValueReferences);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    return fmi3_no_such_type(instance, "fmi3SetShiftFraction", nValueReferences);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return fmi3_unsupported(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return fmi3_unsupported(instance, "fmi3UpdateDiscreteStates");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return fmi3_unsupported(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return fmi3_unsupported(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return fmi3_unsupported(instance, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return fmi3_unsupported(instance, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives;
    (void)nContinuousStates;
    return fmi3_unsupported(instance, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators;
    (void)nEventIndicators;
    return fmi3_unsupported(instance, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return fmi3_unsupported(instance, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals;
    (void)nContinuousStates;
    return fmi3_unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return fmi3_unsupported(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return fmi3_unsupported(instance, "fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    /* Step mode follows initialisation directly (no event mode), so there is nothing to enter it from. */
    return fmi3_unsupported(instance, "fmi3EnterStepMode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return fmi3_unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    FMI3_SLAVE_OR_ERROR(instance, s);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        return fmi3_status(fmu_slave_refuse(s, "fmi3DoStep", "NULL output argument"));
    }
    const fmu_slave_status_t st =
        fmu_slave_do_step(s, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = s->value[FMU_VAR_TIME];
    return fmi3_status(st);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return fmi3_unsupported(instance, "fmi3ActivateModelPartition");
}
