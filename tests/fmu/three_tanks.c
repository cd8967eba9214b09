/*
 * A second plant for the FMU import tests (docs/fmi.md): three tanks in series as an FMI 3.0 co-simulation
 * FMU, written independently of plant_emulator/model (other states, other names, its own integrator), so
 * that the emulator's import is tested against a plant it does not know.
 *
 *   A dHu/dt = q - au*r(Hu) - k1*r(Hu - Hm) + qd_u      upper tank: pump inflow, an outlet
 *   A dHm/dt = k1*r(Hu - Hm) - k2*r(Hm - Hl) + qd_m     middle tank: no outlet of its own
 *   A dHl/dt = k2*r(Hm - Hl) - al*r(Hl)                 lower tank: an outlet
 *   Tc dq/dt = clamp(q_set, 0, 300) - q                 pump lag
 * r(x) = x / (x^2 + 1e-6)^(1/4) (a smooth signed square root); levels are not allowed below 0. Classic RK4
 * with a fixed internal step of 1 ms, so canHandleVariableCommunicationStepSize = false and
 * fixedInternalStepSize = 0.001 (the importer must keep to them). With the defaults the middle tank rests at
 * 9 cm for q = 94.97 cm^3/s (Hu = 13.5, Hl = 4.5 cm).
 *
 * Test hook: the parameter fail.at > 0 makes the step that crosses that time fail with fmi3Error and a log
 * message (the importer's clean stop at run time). Only the functions the importer calls are exported, plus
 * fmi3GetVersion; this is a test fixture, not a general-purpose FMU.
 */
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define THREE_TANKS_TOKEN "{3a7b2c1d-0000-4000-8000-74616e6b7333}"

/* Value references (modelDescription.xml in this folder). */
enum {
    VR_TIME = 0,
    VR_Q_SET = 1,
    VR_QD_UPPER = 2,
    VR_QD_MIDDLE = 3,
    VR_H_UPPER = 4,
    VR_H_MIDDLE = 5,
    VR_H_LOWER = 6,
    VR_Q = 7,
    VR_H_UPPER0 = 8,
    VR_H_MIDDLE0 = 9,
    VR_H_LOWER0 = 10,
    VR_Q0 = 11,
    VR_FAIL_AT = 12,
    VR_COUNT = 13
};

enum { S_HU = 0, S_HM, S_HL, S_Q, N_STATES };

typedef struct {
    double v[VR_COUNT];
    double x[N_STATES];
    bool initialised;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} three_tanks_t;

static const double AREA_CM2 = 32.0, AU = 14.3, K1 = 20.0, K2 = 20.0, AL = 20.0, TC_S = 1.0, QMAX = 300.0;
static const double H_STEP_S = 0.001;

static double r(double x)
{
    return x / pow(x * x + 1e-6, 0.25);
}

static void rhs(const three_tanks_t *m, const double *x, double *dx)
{
    const double q12 = K1 * r(x[S_HU] - x[S_HM]);
    const double q23 = K2 * r(x[S_HM] - x[S_HL]);
    const double q_set = fmin(fmax(m->v[VR_Q_SET], 0.0), QMAX);
    dx[S_HU] = (x[S_Q] - AU * r(x[S_HU]) - q12 + m->v[VR_QD_UPPER]) / AREA_CM2;
    dx[S_HM] = (q12 - q23 + m->v[VR_QD_MIDDLE]) / AREA_CM2;
    dx[S_HL] = (q23 - AL * r(x[S_HL])) / AREA_CM2;
    dx[S_Q] = (q_set - x[S_Q]) / TC_S;
}

static void rk4(three_tanks_t *m)
{
    double k[4][N_STATES], y[N_STATES];
    rhs(m, m->x, k[0]);
    for (int i = 0; i < N_STATES; ++i) {
        y[i] = m->x[i] + 0.5 * H_STEP_S * k[0][i];
    }
    rhs(m, y, k[1]);
    for (int i = 0; i < N_STATES; ++i) {
        y[i] = m->x[i] + 0.5 * H_STEP_S * k[1][i];
    }
    rhs(m, y, k[2]);
    for (int i = 0; i < N_STATES; ++i) {
        y[i] = m->x[i] + H_STEP_S * k[2][i];
    }
    rhs(m, y, k[3]);
    for (int i = 0; i < N_STATES; ++i) {
        m->x[i] += H_STEP_S / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
    for (int i = S_HU; i <= S_HL; ++i) {
        m->x[i] = fmax(m->x[i], 0.0);
    }
}

static void outputs(three_tanks_t *m)
{
    m->v[VR_H_UPPER] = m->x[S_HU];
    m->v[VR_H_MIDDLE] = m->x[S_HM];
    m->v[VR_H_LOWER] = m->x[S_HL];
    m->v[VR_Q] = m->x[S_Q];
}

static fmi3Status fail(three_tanks_t *m, const char *msg)
{
    if (m->log != NULL) {
        m->log(m->env, fmi3Error, "logStatusError", msg);
    }
    return fmi3Error;
}

const char *fmi3GetVersion(void)
{
    return fmi3Version;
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
    (void)loggingOn;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed || instantiationToken == NULL || strcmp(instantiationToken, THREE_TANKS_TOKEN) != 0) {
        if (logMessage != NULL) {
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "wrong token or event mode requested");
        }
        return NULL;
    }
    three_tanks_t *m = calloc(1, sizeof(*m));
    if (m == NULL) {
        return NULL;
    }
    m->env = instanceEnvironment;
    m->log = logMessage;
    m->v[VR_H_UPPER0] = 13.5;
    m->v[VR_H_MIDDLE0] = 9.0;
    m->v[VR_H_LOWER0] = 4.5;
    m->v[VR_Q0] = 94.97;
    return m;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    three_tanks_t *m = instance;
    m->v[VR_TIME] = startTime;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    three_tanks_t *m = instance;
    m->x[S_HU] = m->v[VR_H_UPPER0];
    m->x[S_HM] = m->v[VR_H_MIDDLE0];
    m->x[S_HL] = m->v[VR_H_LOWER0];
    m->x[S_Q] = m->v[VR_Q0];
    m->initialised = true;
    outputs(m);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    (void)instance;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    three_tanks_t *m = instance;
    if (nValues != nValueReferences) {
        return fail(m, "fmi3SetFloat64: nValues != nValueReferences");
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        const fmi3ValueReference vr = valueReferences[i];
        const bool input = vr == VR_Q_SET || vr == VR_QD_UPPER || vr == VR_QD_MIDDLE;
        const bool parameter = vr >= VR_H_UPPER0 && vr <= VR_FAIL_AT;
        if (!input && !(parameter && !m->initialised)) {
            return fail(m, "fmi3SetFloat64: not an input (or a parameter after initialisation)");
        }
        m->v[vr] = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    three_tanks_t *m = instance;
    if (nValues != nValueReferences) {
        return fail(m, "fmi3GetFloat64: nValues != nValueReferences");
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        if (valueReferences[i] >= VR_COUNT) {
            return fail(m, "fmi3GetFloat64: unknown value reference");
        }
        values[i] = m->v[valueReferences[i]];
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    three_tanks_t *m = instance;
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = m->v[VR_TIME];
    const double n = communicationStepSize / H_STEP_S;
    if (!m->initialised || fabs(currentCommunicationPoint - m->v[VR_TIME]) > 1e-9 ||
        fabs(n - round(n)) > 1e-6) {
        return fail(m,
                    "fmi3DoStep: not initialised, a gap in time, or a step that is not a multiple of 1 ms");
    }
    const double end = currentCommunicationPoint + communicationStepSize;
    if (m->v[VR_FAIL_AT] > 0.0 && end >= m->v[VR_FAIL_AT]) {
        char text[128];
        (void)snprintf(text, sizeof text, "fmi3DoStep: injected failure at t = %g s (fail.at)",
                       m->v[VR_FAIL_AT]);
        return fail(m, text);
    }
    for (long k = 0; k < lround(n); ++k) {
        rk4(m);
    }
    m->v[VR_TIME] = end;
    *lastSuccessfulTime = end;
    outputs(m);
    return fmi3OK;
}
