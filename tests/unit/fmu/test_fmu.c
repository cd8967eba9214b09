/*
 * CMocka tests of the coupled-tank FMU's API (fmu/: fmi2_functions.c, fmi3_functions.c on fmu_slave):
 * the life cycle a thousand times over (leaks show under ASan, build-asan), refused parameter values and
 * calls in the wrong state (an FMI error status and a message through the logger, never a crash), and a
 * step that matches the emulator's own model.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "fmu_vars.h"
#include "tank_model.h"
#include "test_util.h"

typedef struct {
    int errors;
    int messages;
    char last[1024];
} log_capture_t;

static void fmi2_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    (void)instance;
    (void)category;
    log_capture_t *cap = env;
    cap->messages++;
    if (status == fmi2Error) {
        cap->errors++;
    }
    (void)snprintf(cap->last, sizeof cap->last, "%s", message);
}

static void fmi3_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message)
{
    (void)category;
    log_capture_t *cap = env;
    cap->messages++;
    if (status == fmi3Error) {
        cap->errors++;
    }
    (void)snprintf(cap->last, sizeof cap->last, "%s", message);
}

static fmi2Component fmi2_new(log_capture_t *cap)
{
    static fmi2CallbackFunctions cb;
    cb.logger = fmi2_logger;
    cb.componentEnvironment = cap;
    char token[39];
    fmu_vars_token(token);
    return fmi2Instantiate("test", fmi2CoSimulation, token, "", &cb, fmi2False, fmi2False);
}

static fmi3Instance fmi3_new(log_capture_t *cap)
{
    char token[39];
    fmu_vars_token(token);
    return fmi3InstantiateCoSimulation("test", token, "", false, false, false, false, NULL, 0, cap,
                                       fmi3_logger, NULL);
}

/* The message of the last error names what was wrong. */
static void assert_refused(const log_capture_t *cap, int errors_before, const char *needle)
{
    assert_int_equal(cap->errors, errors_before + 1);
    if (strstr(cap->last, needle) == NULL) {
        fail_msg("log message '%s' does not name '%s'", cap->last, needle);
    }
}

static void test_fmi2_lifecycle_thousand_times(void **state)
{
    (void)state;
    log_capture_t cap = {0};
    fmi2Component c = fmi2_new(&cap);
    assert_non_null(c);
    const fmi2ValueReference h1_start = FMU_VAR_H1_START;
    const fmi2ValueReference q_cmd = FMU_VAR_Q_CMD;
    for (int i = 0; i < 1000; ++i) {
        /* Every third round also on a new instance: instantiate/free as often as reset. */
        if (i % 3 == 2) {
            fmi2FreeInstance(c);
            c = fmi2_new(&cap);
            assert_non_null(c);
        }
        const fmi2Real h = 5.0 + (double)(i % 7);
        const fmi2Real q = 50.0;
        assert_int_equal(fmi2SetReal(c, &h1_start, 1, &h), fmi2OK);
        assert_int_equal(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
        assert_int_equal(fmi2EnterInitializationMode(c), fmi2OK);
        assert_int_equal(fmi2ExitInitializationMode(c), fmi2OK);
        assert_int_equal(fmi2SetReal(c, &q_cmd, 1, &q), fmi2OK);
        assert_int_equal(fmi2DoStep(c, 0.0, 0.01, fmi2True), fmi2OK);
        if (i % 2 == 0) {
            assert_int_equal(fmi2Terminate(c), fmi2OK);
        }
        assert_int_equal(fmi2Reset(c), fmi2OK);
    }
    fmi2FreeInstance(c);
    assert_int_equal(cap.errors, 0);
}

static void test_fmi3_lifecycle_thousand_times(void **state)
{
    (void)state;
    log_capture_t cap = {0};
    fmi3Instance inst = fmi3_new(&cap);
    assert_non_null(inst);
    const fmi3ValueReference q_cmd = FMU_VAR_Q_CMD;
    for (int i = 0; i < 1000; ++i) {
        if (i % 3 == 2) {
            fmi3FreeInstance(inst);
            inst = fmi3_new(&cap);
            assert_non_null(inst);
        }
        const fmi3Float64 q = 80.0;
        assert_int_equal(fmi3EnterInitializationMode(inst, false, 0.0, 0.0, false, 0.0), fmi3OK);
        assert_int_equal(fmi3ExitInitializationMode(inst), fmi3OK);
        assert_int_equal(fmi3SetFloat64(inst, &q_cmd, 1, &q, 1), fmi3OK);
        bool event = true, terminate = true, early = true;
        double last = -1.0;
        assert_int_equal(fmi3DoStep(inst, 0.0, 0.01, true, &event, &terminate, &early, &last), fmi3OK);
        assert_false(terminate);
        assert_double_near(last, 0.01, 1e-15);
        assert_int_equal(fmi3Reset(inst), fmi3OK);
    }
    fmi3FreeInstance(inst);
    assert_int_equal(cap.errors, 0);
}

static void test_fmi2_refuses_bad_values(void **state)
{
    (void)state;
    log_capture_t cap = {0};
    fmi2Component c = fmi2_new(&cap);
    assert_non_null(c);
    const fmi2ValueReference area = FMU_VAR_AREA1;
    const fmi2ValueReference rtol = FMU_VAR_RTOL;
    const fmi2ValueReference h1 = FMU_VAR_H1;
    const fmi2ValueReference nowhere = 999;
    const fmi2Real negative = -1.0;
    const fmi2Real nan = NAN;
    const fmi2Real tol = 0.5;
    int before = cap.errors;
    assert_int_equal(fmi2SetReal(c, &area, 1, &negative), fmi2Error);
    assert_refused(&cap, before, "A1 = -1: allowed [0.001, 1e+06] cm2");
    before = cap.errors;
    assert_int_equal(fmi2SetReal(c, &area, 1, &nan), fmi2Error);
    assert_refused(&cap, before, "must be finite");
    before = cap.errors;
    assert_int_equal(fmi2SetReal(c, &rtol, 1, &tol), fmi2Error);
    assert_refused(&cap, before, "rtol = 0.5");
    before = cap.errors;
    assert_int_equal(fmi2SetReal(c, &h1, 1, &tol), fmi2Error);
    assert_refused(&cap, before, "H1 is an output");
    before = cap.errors;
    assert_int_equal(fmi2SetReal(c, &nowhere, 1, &tol), fmi2Error);
    assert_refused(&cap, before, "value reference 999 does not exist");
    /* A refused value changed nothing: the start value is still there. */
    fmi2Real got = 0.0;
    assert_int_equal(fmi2GetReal(c, &area, 1, &got), fmi2OK);
    assert_double_near(got, 32.0, 0.0);
    /* Inconsistent parameters are found when initialisation ends. */
    const fmi2ValueReference h1_start = FMU_VAR_H1_START;
    const fmi2Real high = 35.0;
    assert_int_equal(fmi2SetReal(c, &h1_start, 1, &high), fmi2OK);
    assert_int_equal(fmi2EnterInitializationMode(c), fmi2OK);
    before = cap.errors;
    assert_int_equal(fmi2ExitInitializationMode(c), fmi2Error);
    assert_refused(&cap, before, "H1_start = 35: above rim1 = 30");
    fmi2FreeInstance(c);
}

static void test_fmi2_refuses_wrong_state(void **state)
{
    (void)state;
    log_capture_t cap = {0};
    fmi2Component c = fmi2_new(&cap);
    assert_non_null(c);
    int before = cap.errors;
    assert_int_equal(fmi2DoStep(c, 0.0, 0.01, fmi2True), fmi2Error);
    assert_refused(&cap, before, "fmi2DoStep: not allowed in state Instantiated");
    before = cap.errors;
    assert_int_equal(fmi2ExitInitializationMode(c), fmi2Error);
    assert_refused(&cap, before, "not allowed in state Instantiated");
    assert_int_equal(fmi2EnterInitializationMode(c), fmi2OK);
    before = cap.errors;
    assert_int_equal(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2Error);
    assert_refused(&cap, before, "fmi2SetupExperiment: not allowed in state InitializationMode");
    assert_int_equal(fmi2ExitInitializationMode(c), fmi2OK);
    /* A fixed parameter cannot change in step mode; a tunable one can. */
    const fmi2ValueReference area = FMU_VAR_AREA1;
    const fmi2ValueReference a1 = FMU_VAR_A1;
    const fmi2Real v = 20.0;
    before = cap.errors;
    assert_int_equal(fmi2SetReal(c, &area, 1, &v), fmi2Error);
    assert_refused(&cap, before, "A1 is a fixed parameter");
    assert_int_equal(fmi2SetReal(c, &a1, 1, &v), fmi2OK);
    before = cap.errors;
    assert_int_equal(fmi2DoStep(c, 1.0, 0.01, fmi2True), fmi2Error);
    assert_refused(&cap, before, "but the FMU is at t = 0");
    before = cap.errors;
    assert_int_equal(fmi2DoStep(c, 0.0, -0.01, fmi2True), fmi2Error);
    assert_refused(&cap, before, "communicationStepSize = -0.01");
    before = cap.errors;
    assert_int_equal(fmi2GetFMUstate(c, NULL), fmi2Error);
    assert_refused(&cap, before, "not supported");
    assert_int_equal(fmi2DoStep(c, 0.0, 0.01, fmi2True), fmi2OK);
    assert_int_equal(fmi2Terminate(c), fmi2OK);
    before = cap.errors;
    assert_int_equal(fmi2DoStep(c, 0.01, 0.01, fmi2True), fmi2Error);
    assert_refused(&cap, before, "not allowed in state Terminated");
    before = cap.errors;
    assert_int_equal(fmi2Terminate(c), fmi2Error);
    assert_refused(&cap, before, "fmi2Terminate");
    /* NULL instances and arguments are refused, not dereferenced. */
    assert_int_equal(fmi2DoStep(NULL, 0.0, 0.01, fmi2True), fmi2Error);
    assert_int_equal(fmi2GetReal(c, NULL, 1, NULL), fmi2Error);
    fmi2FreeInstance(NULL);
    fmi2FreeInstance(c);
}

static void test_fmi2_refuses_wrong_guid_and_type(void **state)
{
    (void)state;
    log_capture_t cap = {0};
    fmi2CallbackFunctions cb = {.logger = fmi2_logger, .componentEnvironment = &cap};
    assert_null(fmi2Instantiate("x", fmi2CoSimulation, "{00000000-0000-0000-0000-000000000000}", "", &cb,
                                fmi2False, fmi2False));
    assert_refused(&cap, 0, "is not this binary's");
    char token[39];
    fmu_vars_token(token);
    assert_null(fmi2Instantiate("x", fmi2ModelExchange, token, "", &cb, fmi2False, fmi2False));
    assert_refused(&cap, 1, "co-simulation only");
}

static void test_fmi3_refuses_bad_calls(void **state)
{
    (void)state;
    log_capture_t cap = {0};
    fmi3Instance inst = fmi3_new(&cap);
    assert_non_null(inst);
    const fmi3ValueReference a3 = FMU_VAR_A3;
    const fmi3ValueReference over = FMU_VAR_OVERFLOW1;
    const fmi3Float64 big = 2e4;
    int before = cap.errors;
    assert_int_equal(fmi3SetFloat64(inst, &a3, 1, &big, 1), fmi3Error);
    assert_refused(&cap, before, "a3 = 20000: allowed [0, 10000]");
    before = cap.errors;
    assert_int_equal(fmi3SetFloat64(inst, &a3, 1, &big, 2), fmi3Error);
    assert_refused(&cap, before, "nValues = 2");
    const bool b = true;
    before = cap.errors;
    assert_int_equal(fmi3SetBoolean(inst, &over, 1, &b, 1), fmi3Error);
    assert_refused(&cap, before, "overflow1 is an output");
    before = cap.errors;
    assert_int_equal(fmi3SetFloat64(inst, &over, 1, &big, 1), fmi3Error);
    assert_refused(&cap, before, "is a Boolean variable");
    bool event, terminate, early;
    double last;
    before = cap.errors;
    assert_int_equal(fmi3DoStep(inst, 0.0, 0.01, true, &event, &terminate, &early, &last), fmi3Error);
    assert_refused(&cap, before, "fmi3DoStep: not allowed in state Instantiated");
    before = cap.errors;
    assert_int_equal(fmi3EnterEventMode(inst), fmi3Error);
    assert_refused(&cap, before, "not supported");
    const fmi3ValueReference i32 = 1;
    fmi3Int32 iv = 0;
    before = cap.errors;
    assert_int_equal(fmi3GetInt32(inst, &i32, 1, &iv, 1), fmi3Error);
    assert_refused(&cap, before, "no variables of that type");
    assert_int_equal(fmi3GetInt32(inst, NULL, 0, NULL, 0), fmi3OK);
    fmi3FreeInstance(inst);
    char token[39];
    fmu_vars_token(token);
    before = cap.errors;
    assert_null(fmi3InstantiateCoSimulation("x", token, "", false, false, true, false, NULL, 0, &cap,
                                            fmi3_logger, NULL));
    assert_refused(&cap, before, "no event mode");
    before = cap.errors;
    assert_null(fmi3InstantiateCoSimulation("x", "{bad}", "", false, false, false, false, NULL, 0, &cap,
                                            fmi3_logger, NULL));
    assert_refused(&cap, before, "is not this binary's");
}

/* Ten seconds of 10 ms steps through the FMU equal the model driven directly, bit for bit: the FMU adds no
 * arithmetic of its own. */
static void test_fmi2_steps_equal_the_model(void **state)
{
    (void)state;
    log_capture_t cap = {0};
    fmi2Component c = fmi2_new(&cap);
    assert_non_null(c);
    const fmi2ValueReference starts[] = {FMU_VAR_H1_START, FMU_VAR_H2_START, FMU_VAR_QP_START};
    const fmi2Real start_values[] = {13.6, 9.0, 95.64};
    assert_int_equal(fmi2SetReal(c, starts, 3, start_values), fmi2OK);
    assert_int_equal(fmi2EnterInitializationMode(c), fmi2OK);
    assert_int_equal(fmi2ExitInitializationMode(c), fmi2OK);
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    cfg.h1_init_cm = 13.6;
    cfg.h2_init_cm = 9.0;
    cfg.qp_init_cm3s = 95.64;
    tank_model_t m;
    assert_int_equal(tank_model_init(&m, &cfg, NULL), TANK_MODEL_OK);
    const fmi2ValueReference inputs[] = {FMU_VAR_Q_CMD, FMU_VAR_QD1, FMU_VAR_QD2};
    const fmi2ValueReference outputs[] = {FMU_VAR_H1, FMU_VAR_H2, FMU_VAR_QP};
    for (int k = 0; k < 1000; ++k) {
        const double q = k < 300 ? 120.0 : 70.0;
        const double qd2 = k >= 500 ? -20.0 : 0.0;
        const fmi2Real in[] = {q, 0.0, qd2};
        assert_int_equal(fmi2SetReal(c, inputs, 3, in), fmi2OK);
        assert_int_equal(fmi2DoStep(c, (double)k * 0.01, 0.01, fmi2True), fmi2OK);
        assert_int_equal(tank_model_set_inputs(&m, q, 0.0, qd2, NULL), TANK_MODEL_OK);
        assert_int_equal(tank_model_advance(&m, 0.01, NULL), TANK_MODEL_OK);
    }
    fmi2Real out[3];
    assert_int_equal(fmi2GetReal(c, outputs, 3, out), fmi2OK);
    tank_model_state_t s;
    assert_int_equal(tank_model_state(&m, &s), TANK_MODEL_OK);
    assert_double_near(out[0], s.h1_cm, 0.0);
    assert_double_near(out[1], s.h2_cm, 0.0);
    assert_double_near(out[2], s.qp_cm3s, 0.0);
    tank_model_destroy(&m);
    fmi2FreeInstance(c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fmi2_lifecycle_thousand_times),
        cmocka_unit_test(test_fmi3_lifecycle_thousand_times),
        cmocka_unit_test(test_fmi2_refuses_bad_values),
        cmocka_unit_test(test_fmi2_refuses_wrong_state),
        cmocka_unit_test(test_fmi2_refuses_wrong_guid_and_type),
        cmocka_unit_test(test_fmi3_refuses_bad_calls),
        cmocka_unit_test(test_fmi2_steps_equal_the_model),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
