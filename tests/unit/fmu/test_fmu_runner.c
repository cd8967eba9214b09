/* plant_runner with model.kind = fmu, in-process with a fake bus and a fake clock
 * (tests/support/plant_fake.h, as tests/unit/plant/test_plant_runner.c): our exported FMU gives the frames
 * and truth of the builtin model bit for bit in lockstep; the three-tank test plant (FMI 3.0, fixed step) is
 * stepped in realtime and scaled time; a step the FMU fails sends EMCY_PUMP, stops the runner, and nothing
 * more goes out. */
#include "test_util.h"

#include <string.h>

#include "plant_fake.h"
#include "plant_runner.h"

static plant_fake_t fake_a;
static plant_fake_t fake_b;
static plant_runner_t runner_a;
static plant_runner_t runner_b;
static tank_error_t run_err;

static void base_config(plant_config_t *cfg, plant_time_mode_t mode)
{
    plant_fake_config(cfg, mode);
    cfg->model.qp_init_cm3s = 95.64;
}

static void three_tanks(plant_config_t *cfg, const char *starts)
{
    cfg->model.kind = PLANT_MODEL_FMU;
    (void)snprintf(cfg->model.fmu, sizeof cfg->model.fmu, "%s", TANK_TEST_THREE_TANKS_FMU);
    (void)snprintf(cfg->model.fmu_qc, sizeof cfg->model.fmu_qc, "pump.q_set");
    (void)snprintf(cfg->model.fmu_qd1, sizeof cfg->model.fmu_qd1, "drain.upper");
    (void)snprintf(cfg->model.fmu_qd2, sizeof cfg->model.fmu_qd2, "drain.middle");
    (void)snprintf(cfg->model.fmu_h1, sizeof cfg->model.fmu_h1, "level.upper");
    (void)snprintf(cfg->model.fmu_h2, sizeof cfg->model.fmu_h2, "level.middle");
    (void)snprintf(cfg->model.fmu_qp, sizeof cfg->model.fmu_qp, "pump.q");
    (void)snprintf(cfg->model.fmu_h1_init, sizeof cfg->model.fmu_h1_init, "upper.h0");
    (void)snprintf(cfg->model.fmu_h2_init, sizeof cfg->model.fmu_h2_init, "middle.h0");
    (void)snprintf(cfg->model.fmu_qp_init, sizeof cfg->model.fmu_qp_init, "pump.q0");
    (void)snprintf(cfg->model.fmu_start, sizeof cfg->model.fmu_start, "%s", starts);
    cfg->model.h1_init_cm = 13.5;
    cfg->model.qp_init_cm3s = 94.97;
}

/* Commands and SYNCs for `periods` lockstep periods: a pump step at 1 s. */
static plant_runner_status_t drive(plant_runner_t *r, unsigned periods)
{
    rig_tx_state_t ctrl;
    rig_tx_init(&ctrl);
    for (unsigned k = 0; k < periods; ++k) {
        const struct can_frame c = plant_fake_cmd(&ctrl, k < 100 ? 95.64 : 130.0, true);
        plant_runner_status_t st = plant_runner_on_frame(r, &c, &run_err);
        if (st == PLANT_RUNNER_OK) {
            const struct can_frame s = plant_fake_sync((uint8_t)k);
            st = plant_runner_on_frame(r, &s, &run_err);
        }
        if (st != PLANT_RUNNER_OK) {
            return st;
        }
    }
    return PLANT_RUNNER_OK;
}

static void test_our_fmu_equals_the_builtin_model(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    assert_int_equal(drive(&runner_a, 500), PLANT_RUNNER_OK);
    cfg.model.kind = PLANT_MODEL_FMU;
    (void)snprintf(cfg.model.fmu, sizeof cfg.model.fmu, "%s", TANK_TEST_OUR_FMU);
    plant_fake_start(&runner_b, &fake_b, &cfg, NULL, &run_err);
    assert_non_null(runner_b.fmu);
    assert_int_equal(drive(&runner_b, 500), PLANT_RUNNER_OK);
    assert_int_equal(fake_a.n_frames, fake_b.n_frames);
    assert_memory_equal(fake_a.frames, fake_b.frames, fake_a.n_frames * sizeof(struct can_frame));
    assert_double_near(fake_b.last_truth.h2_cm, fake_a.last_truth.h2_cm, 0.0);
    assert_double_near(fake_b.last_truth.q_pump_cm3s, fake_a.last_truth.q_pump_cm3s, 0.0);
    assert_true(fake_a.last_truth.h2_cm > 9.05); /* the step did something */
    plant_runner_destroy(&runner_a);
    plant_runner_destroy(&runner_b);
    assert_null(runner_b.fmu);
}

static void test_three_tanks_in_realtime_and_scaled_time(void **state)
{
    (void)state;
    const plant_time_mode_t modes[] = {PLANT_TIME_REALTIME, PLANT_TIME_SCALED};
    for (size_t i = 0; i < 2; ++i) {
        plant_config_t cfg;
        base_config(&cfg, modes[i]);
        three_tanks(&cfg, "");
        cfg.time.scale = 10.0;
        plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
        /* One second of wall clock: 100 periods in realtime, 1000 scaled ten times. */
        for (int ms = 1; ms <= 1000; ++ms) {
            fake_a.now_us = (uint64_t)ms * 1000u;
            assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_OK);
        }
        const uint64_t want_us = modes[i] == PLANT_TIME_REALTIME ? 1000000u : 10000000u;
        assert_true(plant_runner_time_us(&runner_a) + 10000u >= want_us &&
                    plant_runner_time_us(&runner_a) <= want_us);
        /* No command: the drive's watchdog holds the pump at 0, so the FMU's middle tank drains below 9 cm.
         */
        if (!(fake_a.last_truth.h2_cm < 9.0 && fake_a.last_truth.h2_cm > 0.5)) {
            fail_msg("mode %zu: h2 = %g cm at t = %g s", i, fake_a.last_truth.h2_cm,
                     (double)fake_a.last_truth.utime * 1e-6);
        }
        assert_int_equal(fake_a.last_truth.utime, (int64_t)plant_runner_time_us(&runner_a));
        plant_runner_destroy(&runner_a);
    }
}

static void test_failing_fmu_stops_with_emcy_and_silence(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    three_tanks(&cfg, "fail.at=0.5");
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    assert_int_equal(drive(&runner_a, 100), PLANT_RUNNER_ERR_MODEL);
    if (strstr(run_err.message, "injected failure at t = 0.5 s") == NULL ||
        strstr(run_err.message, "FMU step") == NULL) {
        fail_msg("message: %s", run_err.message);
    }
    /* The last frame is EMCY_PUMP (SOFTWARE, CRITICAL); no PUMP_FB answers the SYNC that failed. */
    const struct can_frame *last = &fake_a.frames[fake_a.n_frames - 1];
    assert_int_equal(last->can_id, 0x082);
    rig_msg_t m;
    assert_int_equal(rig_decode(last, &m), RIG_OK);
    assert_int_equal(m.emcy.severity, RIG_SEVERITY_CRITICAL);
    assert_int_equal(m.emcy.code, RIG_EMCY_SOFTWARE);
    const size_t n = fake_a.n_frames;
    const struct can_frame s = plant_fake_sync(200);
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_ERR_MODEL);
    assert_int_equal(fake_a.n_frames, n);
    assert_int_equal(fake_a.last_truth.model_status, (int8_t)TANK_MODEL_ERR_SOLVER);
    plant_runner_destroy(&runner_a);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_our_fmu_equals_the_builtin_model),
        cmocka_unit_test(test_three_tanks_in_realtime_and_scaled_time),
        cmocka_unit_test(test_failing_fmu_stops_with_emcy_and_silence),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
