/*
 * Closed loop: PID (paper's Table II gains) and fuzzy PID (shipped fuzzy_pid.fis) on the reference
 * experiments, with the plant emulator's model (plant_emulator/model: CVODE, the configuration tank-plant
 * runs with, controller period 10 ms = one tank_model_advance). Both kinds: the nonlinear rig, and the
 * paper's linear plant (eq. (26) + (19) + (25)) linearised at the start level (operating point = the
 * rig's steady state there, as the old hand-written plant had it). Start: the steady state, e.g.
 * H2 = 9 cm (H1 = 13.60 cm, Qp = 95.64 cm^3/s), both controllers started bumplessly at that pump flow.
 * Requirements checked:
 *   fuzzy PID: overshoot <= 1 % on rising and falling 1 cm and 5 cm steps (nonlinear and linear plant,
 *   the latter with the paper's numerator 0.045 and with K1 K21 = 0.1251), also with the plant emulator's
 *   default level sensor (Gaussian noise 0.02 cm, quantisation 0.01 cm, frame LSB 0.001 cm) and with a
 *   sensor transport delay (0.1 s noisy, 0.3 s exact);
 *   both: |e| < 0.01 cm at the end of each step run (200 s), return within 0.05 cm after each load
 *   disturbance in less than RECOVERY_LIMIT_S and |e| < 0.01 cm at the end, no overflow (H < 30 cm).
 * The measured figures are printed for the report.
 */
#include "test_util.h"

#include <string.h>

#include "fis.h"
#include "fuzzy_pid.h"
#include "pid.h"
#include "loop_metrics.h"
#include "tank_analysis.h"
#include "tank_model.h"

#define DT_S 0.01
#define RUN_S 200.0
#define N_SAMPLES 20000 /* RUN_S / DT_S */
#define DIST_AT_S 10.0
#define RECOVERY_LIMIT_S 60.0
#define SS_TOL_CM 0.01
#define BAND_CM 0.05

typedef enum { CTRL_PID, CTRL_FUZZY } ctrl_kind_t;

/* The plant emulator's level sensor (plant_emulator/level_sensor.h) at the controller's sample rate:
 * y = q round((h(t - delay) + n)/q), n ~ N(0, noise_std^2), then the LEVEL frame's 0.001 cm LSB. Its
 * defaults (plant_config.c) are noise_std = 0.02 cm, q = 0.01 cm, delay 0, rate 100 Hz. */
#define SENSOR_MAX_DELAY 64
typedef struct {
    bool on; /* false: the controller sees the exact level */
    double noise_std_cm;
    double quant_cm;
    size_t delay_samples; /* < SENSOR_MAX_DELAY */
    double past[SENSOR_MAX_DELAY];
    uint64_t rng; /* xorshift64 state, != 0 */
} sensor_t;

static double sensor_uniform(sensor_t *s)
{
    s->rng ^= s->rng << 13;
    s->rng ^= s->rng >> 7;
    s->rng ^= s->rng << 17;
    return (double)(s->rng >> 11) * 0x1.0p-53;
}

static double sensor_read(sensor_t *s, size_t k, double h_cm)
{
    if (!s->on) {
        return h_cm;
    }
    s->past[k % SENSOR_MAX_DELAY] = h_cm;
    const double x = s->past[(k >= s->delay_samples ? k - s->delay_samples : 0) % SENSOR_MAX_DELAY];
    const double u1 = 1.0 - sensor_uniform(s);
    const double u2 = sensor_uniform(s);
    double y = x + s->noise_std_cm * sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
    if (s->quant_cm > 0.0) {
        y = s->quant_cm * round(y / s->quant_cm);
    }
    return round(y * 1000.0) / 1000.0;
}

/* The plant emulator's default sensor, with a transport delay of delay_s. */
static sensor_t sensor_default(double delay_s)
{
    return (sensor_t){.on = true,
                      .noise_std_cm = 0.02,
                      .quant_cm = 0.01,
                      .delay_samples = (size_t)lround(delay_s / 0.01),
                      .rng = 0x9E3779B97F4A7C15u};
}

typedef struct {
    ctrl_kind_t kind;
    pid_config_t pid_cfg;
    fuzzy_pid_config_t fz_cfg;
    pid_controller_t pid;
    fuzzy_pid_t fz;
    double y[N_SAMPLES];
    double h1_max; /* cm; NAN on the linear plant */
    double h2_max;
    double lin_num; /* numerator of the linear plant, cm per cm^3/s; 0: the model's default (the paper's
                       0.045) */
    sensor_t sensor;
} loop_t;

static fuzzy_config_t g_fis; /* loaded once by the group setup; read-only afterwards */

static void ctrl_start(loop_t *l, double r, double y, double u)
{
    if (l->kind == CTRL_PID) {
        assert_int_equal(pid_init(&l->pid, &l->pid_cfg), PID_OK);
        assert_int_equal(pid_reset(&l->pid, r, y, u), PID_OK);
    } else {
        assert_int_equal(fuzzy_pid_init(&l->fz, &l->fz_cfg, NULL), FUZZY_PID_OK);
        assert_int_equal(fuzzy_pid_reset(&l->fz, r, y, u), FUZZY_PID_OK);
    }
}

static double ctrl_step(loop_t *l, double r, double y)
{
    double u = 0.0;
    if (l->kind == CTRL_PID) {
        assert_int_equal(pid_update(&l->pid, r, y, &u), PID_OK);
    } else {
        assert_int_equal(fuzzy_pid_update(&l->fz, r, y, &u, NULL), FUZZY_PID_OK);
    }
    return u;
}

typedef enum { PLANT_NONLINEAR, PLANT_LINEAR } plant_kind_t;

/* The plant: a tank_model of either kind and the steady pump flow it starts at. */
typedef struct {
    plant_kind_t kind;
    tank_model_t model;
    double q0;       /* cm^3/s */
    double qd1, qd2; /* disturbance flows in force, cm^3/s */
} plant_t;

/* Into cfg: the model's defaults with the pump time constant tc_s, starting at the rig's steady state
 * H2 = h2_cm; the linear plant around that point with numerator num (0: the default 0.045). A caller may
 * edit cfg before plant_init. */
static void plant_config(plant_kind_t kind, double h2_cm, double tc_s, double num, tank_model_config_t *cfg)
{
    tank_model_default_config(cfg);
    cfg->tc_s = tc_s;
    double h1 = 0.0;
    double q0 = 0.0;
    assert_int_equal(tank_analysis_steady_state(cfg, h2_cm, &h1, &q0), TANK_MODEL_OK);
    if (kind == PLANT_LINEAR) {
        cfg->kind = TANK_MODEL_LINEAR_PAPER;
        cfg->linear.h1op_cm = h1;
        cfg->linear.h2op_cm = h2_cm;
        cfg->linear.qop_cm3s = q0;
        if (num > 0.0) {
            cfg->linear.num_cm_s_cm3 = num;
        }
    }
    cfg->h1_init_cm = h1;
    cfg->h2_init_cm = h2_cm;
    cfg->qp_init_cm3s = q0;
}

static void plant_init(plant_t *p, plant_kind_t kind, const tank_model_config_t *cfg)
{
    p->kind = kind;
    p->q0 = cfg->qp_init_cm3s;
    p->qd1 = 0.0;
    p->qd2 = 0.0;
    tank_error_t err;
    if (tank_model_init(&p->model, cfg, &err) != TANK_MODEL_OK) {
        fail_msg("tank_model_init: %s", err.message);
    }
}

static void plant_start(plant_t *p, plant_kind_t kind, double h2_cm, double tc_s, double num)
{
    tank_model_config_t cfg;
    plant_config(kind, h2_cm, tc_s, num, &cfg);
    plant_init(p, kind, &cfg);
}

/* One controller period with the pump command qc held. */
static void plant_step(plant_t *p, double qc, double dt_s)
{
    assert_int_equal(tank_model_set_inputs(&p->model, qc, p->qd1, p->qd2, NULL), TANK_MODEL_OK);
    tank_error_t err;
    if (tank_model_advance(&p->model, dt_s, &err) != TANK_MODEL_OK) {
        fail_msg("tank_model_advance: %s", err.message);
    }
}

static tank_model_state_t plant_state(const plant_t *p)
{
    tank_model_state_t st;
    assert_int_equal(tank_model_state(&p->model, &st), TANK_MODEL_OK);
    return st;
}

typedef enum { DIST_NONE, DIST_QD2, DIST_A2, DIST_LINEAR_INPUT } dist_t;

/* Runs RUN_S seconds from the plant's equilibrium h0; setpoint r from t = 0 (steps) or h0 with a
 * disturbance at DIST_AT_S. */
static void simulate(loop_t *l, plant_t *plant, double h0, double r, dist_t dist)
{
    ctrl_start(l, h0, h0, plant->q0);
    l->h1_max = plant->kind == PLANT_NONLINEAR ? 0.0 : (double)NAN;
    l->h2_max = 0.0;
    for (size_t k = 0; k < N_SAMPLES; k++) {
        if (k == (size_t)(DIST_AT_S / DT_S)) {
            switch (dist) {
            case DIST_NONE:
                break;
            case DIST_QD2:
                plant->qd2 = -20.0; /* a drain opened on tank 2, cm^3/s */
                break;
            case DIST_A2: /* outlet of tank 2 widened, cm^(5/2)/s */
                assert_int_equal(tank_model_set_coefficients(&plant->model, 14.3, 18.0, 20.0, NULL),
                                 TANK_MODEL_OK);
                break;
            case DIST_LINEAR_INPUT: /* -20 cm^3/s at the pump: eq. (26)'s input, qd1 of the linear plant */
                plant->qd1 = -20.0;
                break;
            }
        }
        const tank_model_state_t st = plant_state(plant);
        const double y = st.h2_cm;
        l->y[k] = y;
        const double y_meas = sensor_read(&l->sensor, k, y);
        l->h2_max = fmax(l->h2_max, y);
        if (plant->kind == PLANT_NONLINEAR) {
            l->h1_max = fmax(l->h1_max, st.h1_cm);
        }
        plant_step(plant, ctrl_step(l, r, y_meas), DT_S);
    }
    tank_model_destroy(&plant->model);
}

static const char *name(const loop_t *l)
{
    return l->kind == CTRL_PID ? "PID (Table II)" : "fuzzy PID";
}

static loop_metrics_step_t run_step_from(loop_t *l, plant_kind_t kind, double h0, double r, double tc_s)
{
    plant_t plant;
    plant_start(&plant, kind, h0, tc_s, l->lin_num);
    const double num = plant.model.cfg.linear.num_cm_s_cm3;
    simulate(l, &plant, h0, r, DIST_NONE);
    const loop_metrics_step_t m = loop_metrics_step(l->y, N_SAMPLES, DT_S, h0, r);
    char sens[48] = "";
    if (l->sensor.on) {
        (void)snprintf(sens, sizeof sens, " sensor %.2f/%.2f cm d %.2f s", l->sensor.noise_std_cm,
                       l->sensor.quant_cm, (double)l->sensor.delay_samples * DT_S);
    }
    print_message("%-15s %-9s num %.4f step %2.0f -> %2.0f cm Tc %.1f s%s: overshoot %6.2f %%  rise(10-90) "
                  "%6.2f s  settling(2 %%) %6.2f s  final error %+.5f cm  max H1 %.2f cm\n",
                  name(l), kind == PLANT_NONLINEAR ? "nonlinear" : "linear", kind == PLANT_LINEAR ? num : 0.0,
                  h0, r, tc_s, sens, m.overshoot_pct, m.rise_s, m.settling_s, m.final_error_cm, l->h1_max);
    assert_true(fabs(m.final_error_cm) < SS_TOL_CM);
    assert_true(l->h2_max < 30.0);
    return m;
}

static loop_metrics_step_t run_step(loop_t *l, plant_kind_t kind, double r)
{
    return run_step_from(l, kind, 9.0, r, 1.0);
}

static void run_disturbance(loop_t *l, plant_kind_t kind, dist_t dist)
{
    plant_t plant;
    plant_start(&plant, kind, 9.0, 1.0, 0.0);
    simulate(l, &plant, 9.0, 9.0, dist);
    const size_t kd = (size_t)(DIST_AT_S / DT_S);
    const loop_metrics_dist_t m = loop_metrics_dist(l->y, N_SAMPLES, kd, DT_S, 9.0, BAND_CM);
    const char *what = dist == DIST_QD2  ? "Qd2 = -20 cm^3/s"
                       : dist == DIST_A2 ? "a2 14.3 -> 18"
                                         : "q_d = -20 (lin)";
    print_message("%-15s %-9s %-16s: max deviation %.3f cm  back within %.2f cm after %6.2f s  final error "
                  "%+.5f cm\n",
                  name(l), kind == PLANT_NONLINEAR ? "nonlinear" : "linear", what, m.max_dev_cm, BAND_CM,
                  m.recovery_s, m.final_error_cm);
    assert_true(m.recovery_s >= 0.0 && m.recovery_s < RECOVERY_LIMIT_S);
    assert_true(fabs(m.final_error_cm) < SS_TOL_CM);
}

static int setup(void **state)
{
    tank_error_t err;
    if (fis_load_file(TANK_FIS_DIR "/fuzzy_pid.fis", &g_fis, &err) != FIS_OK) {
        char text[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
        fprintf(stderr, "%s\n", tank_error_format(&err, text, sizeof text));
        return -1;
    }
    static loop_t loop;
    *state = &loop;
    return 0;
}

static loop_t *pid_loop(void **state)
{
    loop_t *l = *state;
    memset(l, 0, sizeof *l);
    l->kind = CTRL_PID;
    pid_default_config(&l->pid_cfg);
    return l;
}

static loop_t *fuzzy_loop(void **state)
{
    loop_t *l = *state;
    memset(l, 0, sizeof *l);
    l->kind = CTRL_FUZZY;
    fuzzy_pid_default_config(&l->fz_cfg);
    l->fz_cfg.fis = &g_fis;
    return l;
}

static void test_pid_steps(void **state)
{
    loop_t *l = pid_loop(state);
    (void)run_step(l, PLANT_NONLINEAR, 10.0);
    (void)run_step(l, PLANT_NONLINEAR, 14.0);
    (void)run_step(l, PLANT_LINEAR, 10.0);
    (void)run_step(l, PLANT_LINEAR, 14.0);
}

static void test_pid_disturbances(void **state)
{
    loop_t *l = pid_loop(state);
    run_disturbance(l, PLANT_NONLINEAR, DIST_QD2);
    run_disturbance(l, PLANT_NONLINEAR, DIST_A2);
    run_disturbance(l, PLANT_LINEAR, DIST_LINEAR_INPUT);
}

/* docs/paper.md's cross-check: eq. (26) + actuator lag, unit step, no saturation
 * anywhere, unfiltered derivative on the error: the continuous-time loop overshoots 51.5 %. The model's pump
 * cannot deliver a negative flow, so the linear plant's operating point moves to qop = 1e6 cm^3/s with
 * Qmax = 1e7 (its dynamics do not depend on qop) and the tolerance to 1e-12 for the large absolute flow. */
static void test_pid_unsaturated_linear_matches_notes(void **state)
{
    loop_t *l = pid_loop(state);
    l->pid_cfg.filter_n = 0.0;
    l->pid_cfg.out_min = -1e9;
    l->pid_cfg.out_max = 1e9;
    l->pid_cfg.integral_auto = false;
    l->pid_cfg.integral_min = -1e9;
    l->pid_cfg.integral_max = 1e9;
    tank_model_config_t cfg;
    plant_config(PLANT_LINEAR, 9.0, 1.0, 0.0, &cfg);
    cfg.qmax_cm3s = 1e7;
    cfg.linear.qop_cm3s = 1e6;
    cfg.qp_init_cm3s = 1e6;
    cfg.rtol = 1e-12;
    plant_t plant;
    plant_init(&plant, PLANT_LINEAR, &cfg);
    simulate(l, &plant, 9.0, 10.0, DIST_NONE);
    const loop_metrics_step_t m = loop_metrics_step(l->y, N_SAMPLES, DT_S, 9.0, 10.0);
    print_message("PID (Table II)  linear, unsaturated, unfiltered D: overshoot %.2f %% rise %.2f s settling "
                  "%.2f s (paper notes: 51.5 %%, 4.6 s, 69 s)\n",
                  m.overshoot_pct, m.rise_s, m.settling_s);
    assert_double_near(m.overshoot_pct, 51.5, 1.0);
    assert_double_near(m.rise_s, 4.6, 0.2);
}

/* Rising and falling 1 cm and 5 cm steps between 9 and 14 cm (the reference operating point and the
 * paper's 9 -> 10 and 9 -> 14 cm steps, and the way back). */
static const double fuzzy_steps[][2] = {{9.0, 10.0}, {9.0, 14.0}, {10.0, 9.0}, {14.0, 9.0}};

static void test_fuzzy_steps_no_overshoot(void **state)
{
    loop_t *l = fuzzy_loop(state);
    const plant_kind_t kinds[] = {PLANT_NONLINEAR, PLANT_LINEAR, PLANT_LINEAR};
    const double nums[] = {0.0, 0.0, 0.1251};
    for (size_t i = 0; i < 3; i++) {
        l->lin_num = nums[i];
        for (size_t j = 0; j < sizeof fuzzy_steps / sizeof fuzzy_steps[0]; j++) {
            const loop_metrics_step_t m =
                run_step_from(l, kinds[i], fuzzy_steps[j][0], fuzzy_steps[j][1], 1.0);
            assert_true(m.overshoot_pct <= 1.0);
            assert_true(m.rise_s > 0.0);
            /* Tank 1 never reaches its 30 cm rim (the PID with Table II gains does on the 5 cm step). */
            assert_true(kinds[i] == PLANT_LINEAR || l->h1_max < 30.0);
        }
    }
    /* Integral action stays alive: the FIS's Ki range starts above zero and the floor was never needed. */
    assert_int_equal(l->fz.stats.ki_floor_hits, 0);
    assert_true(pid_get_gains(&l->fz.pid).ki >= l->fz_cfg.ki_min);
}

/* The end-to-end conditions: the plant emulator's default level sensor (noise, quantisation), also with a
 * 0.1 s transport delay, on both plants and both linear numerators; overshoot on the true level. */
static void test_fuzzy_sensor_model(void **state)
{
    loop_t *l = fuzzy_loop(state);
    const plant_kind_t kinds[] = {PLANT_NONLINEAR, PLANT_LINEAR, PLANT_LINEAR};
    const double nums[] = {0.0, 0.0, 0.1251};
    const double delays[] = {0.0, 0.1};
    for (size_t d = 0; d < 2; d++) {
        for (size_t i = 0; i < 3; i++) {
            l->lin_num = nums[i];
            for (size_t j = 0; j < sizeof fuzzy_steps / sizeof fuzzy_steps[0]; j++) {
                l->sensor = sensor_default(delays[d]);
                const loop_metrics_step_t m =
                    run_step_from(l, kinds[i], fuzzy_steps[j][0], fuzzy_steps[j][1], 1.0);
                assert_true(m.overshoot_pct <= 1.0);
            }
        }
    }
}

/* Beyond the reference conditions: other operating points and a faster / slower pump (Tc 0.5 s and 2 s). */
static void test_fuzzy_robustness(void **state)
{
    loop_t *l = fuzzy_loop(state);
    const struct {
        plant_kind_t kind;
        double h0, r, tc;
    } cases[] = {
        {PLANT_NONLINEAR, 9.0, 10.0, 0.5},  {PLANT_NONLINEAR, 9.0, 10.0, 2.0},
        {PLANT_NONLINEAR, 9.0, 14.0, 2.0},  {PLANT_LINEAR, 9.0, 10.0, 2.0},
        {PLANT_NONLINEAR, 5.0, 6.0, 1.0},   {PLANT_NONLINEAR, 5.0, 9.0, 1.0},
        {PLANT_NONLINEAR, 15.0, 16.0, 2.0}, {PLANT_NONLINEAR, 15.0, 18.0, 1.0},
        {PLANT_NONLINEAR, 9.0, 8.0, 1.0},   {PLANT_NONLINEAR, 15.0, 14.0, 1.0},
        {PLANT_NONLINEAR, 10.0, 9.0, 0.5},  {PLANT_NONLINEAR, 10.0, 9.0, 2.0},
        {PLANT_LINEAR, 10.0, 9.0, 2.0},     {PLANT_NONLINEAR, 9.0, 5.0, 1.0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const loop_metrics_step_t m = run_step_from(l, cases[i].kind, cases[i].h0, cases[i].r, cases[i].tc);
        assert_true(m.overshoot_pct <= 1.0);
    }
    /* Delay margin: a 0.3 s transport delay of an exact sensor. The nonlinear rig's loop has about 2.8 times
     * the gain of eq. (26) and is the one a delay destabilises (with Kp, Ki, Kd ranges 1/0.7 times the
     * shipped ones it cycles from 0.3 s on: docs/fuzzy_pid.md). */
    l->sensor = (sensor_t){.on = true, .delay_samples = 30, .rng = 1};
    assert_true(run_step_from(l, PLANT_NONLINEAR, 9.0, 10.0, 1.0).overshoot_pct <= 1.0);
    assert_true(run_step_from(l, PLANT_NONLINEAR, 10.0, 9.0, 1.0).overshoot_pct <= 1.0);
}

static void test_fuzzy_disturbances_return_to_setpoint(void **state)
{
    loop_t *l = fuzzy_loop(state);
    run_disturbance(l, PLANT_NONLINEAR, DIST_QD2);
    run_disturbance(l, PLANT_NONLINEAR, DIST_A2);
    run_disturbance(l, PLANT_LINEAR, DIST_LINEAR_INPUT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pid_steps),
        cmocka_unit_test(test_pid_disturbances),
        cmocka_unit_test(test_pid_unsaturated_linear_matches_notes),
        cmocka_unit_test(test_fuzzy_steps_no_overshoot),
        cmocka_unit_test(test_fuzzy_sensor_model),
        cmocka_unit_test(test_fuzzy_robustness),
        cmocka_unit_test(test_fuzzy_disturbances_return_to_setpoint),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
