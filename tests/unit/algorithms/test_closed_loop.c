/*
 * Closed loop: PID (paper's Table II gains) and fuzzy PID (shipped fuzzy_pid.fis) on the reference
 * experiments, with the test fake plants of tank_sim.c (RK4, 1 ms steps, controller period 10 ms).
 * Start: equilibrium H2 = 9 cm (H1 = 13.60 cm, Qp = 95.64 cm^3/s), both controllers started bumplessly
 * at that pump flow. Requirements checked:
 *   fuzzy PID: overshoot <= 1 % on the 9 -> 10 and 9 -> 14 cm steps (nonlinear and linear plant);
 *   both: |e| < 0.01 cm at the end of each step run (200 s), return within 0.05 cm after each load
 *   disturbance in less than RECOVERY_LIMIT_S and |e| < 0.01 cm at the end, no overflow (H < 30 cm).
 * The measured figures are printed for the report.
 */
#include "test_util.h"

#include <string.h>

#include "fis.h"
#include "fuzzy_pid.h"
#include "pid.h"
#include "tank_sim.h"

#define DT_S 0.01
#define RUN_S 200.0
#define N_SAMPLES 20000 /* RUN_S / DT_S */
#define DIST_AT_S 10.0
#define RECOVERY_LIMIT_S 60.0
#define SS_TOL_CM 0.01
#define BAND_CM 0.05

typedef enum { CTRL_PID, CTRL_FUZZY } ctrl_kind_t;

typedef struct {
    ctrl_kind_t kind;
    pid_config_t pid_cfg;
    fuzzy_pid_config_t fz_cfg;
    pid_controller_t pid;
    fuzzy_pid_t fz;
    double y[N_SAMPLES];
    double h1_max; /* cm; NAN on the linear plant */
    double h2_max;
    double noise_cm; /* measurement noise amplitude (uniform +-), then 0.001 cm quantisation; 0 = exact */
    uint64_t rng;    /* LCG state of the noise */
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

typedef enum { DIST_NONE, DIST_QD2, DIST_A2, DIST_LINEAR_INPUT } dist_t;

/* Runs RUN_S seconds from the plant's equilibrium h0; setpoint r from t = 0 (steps) or h0 with a
 * disturbance at DIST_AT_S. */
static void simulate(loop_t *l, tank_sim_t *plant, double h0, double r, dist_t dist)
{
    ctrl_start(l, h0, h0, plant->q0);
    l->h1_max = plant->kind == TANK_SIM_NONLINEAR ? 0.0 : (double)NAN;
    l->h2_max = 0.0;
    for (size_t k = 0; k < N_SAMPLES; k++) {
        if (k == (size_t)(DIST_AT_S / DT_S)) {
            switch (dist) {
            case DIST_NONE:
                break;
            case DIST_QD2:
                plant->qd2 = -20.0; /* a drain opened on tank 2, cm^3/s */
                break;
            case DIST_A2:
                plant->k2 = 18.0; /* outlet of tank 2 widened, cm^(3/2)/s */
                break;
            case DIST_LINEAR_INPUT:
                plant->qd_lin = -20.0;
                break;
            }
        }
        const double y = tank_sim_h2(plant);
        l->y[k] = y;
        double y_meas = y;
        if (l->noise_cm > 0.0) {
            l->rng = l->rng * 6364136223846793005u + 1442695040888963407u;
            const double unit = (double)(l->rng >> 11) / 9007199254740992.0 - 0.5;
            y_meas = round((y + 2.0 * l->noise_cm * unit) * 1000.0) / 1000.0; /* sensor LSB 0.001 cm */
        }
        l->h2_max = fmax(l->h2_max, y);
        if (plant->kind == TANK_SIM_NONLINEAR) {
            l->h1_max = fmax(l->h1_max, tank_sim_h1(plant));
        }
        tank_sim_step(plant, ctrl_step(l, r, y_meas), DT_S);
    }
}

static const char *name(const loop_t *l)
{
    return l->kind == CTRL_PID ? "PID (Table II)" : "fuzzy PID";
}

static tank_sim_step_metrics_t run_step_from(loop_t *l, tank_sim_kind_t kind, double h0, double r,
                                             double tc_s)
{
    tank_sim_t plant;
    tank_sim_init(&plant, kind, h0);
    plant.tc_s = tc_s;
    simulate(l, &plant, h0, r, DIST_NONE);
    const tank_sim_step_metrics_t m = tank_sim_step_metrics(l->y, N_SAMPLES, DT_S, h0, r);
    print_message("%-15s %-9s step %2.0f -> %2.0f cm Tc %.1f s%s: overshoot %6.2f %%  rise(10-90) %6.2f s  "
                  "settling(2 %%) %6.2f s  final error %+.5f cm  max H1 %.2f cm\n",
                  name(l), kind == TANK_SIM_NONLINEAR ? "nonlinear" : "linear", h0, r, tc_s,
                  l->noise_cm > 0.0 ? " noisy y" : "", m.overshoot_pct, m.rise_s, m.settling_s,
                  m.final_error_cm, l->h1_max);
    assert_true(fabs(m.final_error_cm) < SS_TOL_CM);
    assert_true(l->h2_max < 30.0);
    return m;
}

static tank_sim_step_metrics_t run_step(loop_t *l, tank_sim_kind_t kind, double r)
{
    return run_step_from(l, kind, 9.0, r, 1.0);
}

static void run_disturbance(loop_t *l, tank_sim_kind_t kind, dist_t dist)
{
    tank_sim_t plant;
    tank_sim_init(&plant, kind, 9.0);
    simulate(l, &plant, 9.0, 9.0, dist);
    const size_t kd = (size_t)(DIST_AT_S / DT_S);
    const tank_sim_dist_metrics_t m = tank_sim_dist_metrics(l->y, N_SAMPLES, kd, DT_S, 9.0, BAND_CM);
    const char *what = dist == DIST_QD2  ? "Qd2 = -20 cm^3/s"
                       : dist == DIST_A2 ? "a2 14.3 -> 18"
                                         : "q_d = -20 (lin)";
    print_message("%-15s %-9s %-16s: max deviation %.3f cm  back within %.2f cm after %6.2f s  final error "
                  "%+.5f cm\n",
                  name(l), kind == TANK_SIM_NONLINEAR ? "nonlinear" : "linear", what, m.max_dev_cm, BAND_CM,
                  m.recovery_s, m.final_error_cm);
    assert_true(m.recovery_s >= 0.0 && m.recovery_s < RECOVERY_LIMIT_S);
    assert_true(fabs(m.final_error_cm) < SS_TOL_CM);
}

static int setup(void **state)
{
    fis_error_t err;
    if (fis_load_file(TANK_FIS_DIR "/fuzzy_pid.fis", &g_fis, &err) != FIS_OK) {
        fprintf(stderr, "fuzzy_pid.fis:%d: %s\n", err.line, err.message);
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
    (void)run_step(l, TANK_SIM_NONLINEAR, 10.0);
    (void)run_step(l, TANK_SIM_NONLINEAR, 14.0);
    (void)run_step(l, TANK_SIM_LINEAR, 10.0);
    (void)run_step(l, TANK_SIM_LINEAR, 14.0);
}

static void test_pid_disturbances(void **state)
{
    loop_t *l = pid_loop(state);
    run_disturbance(l, TANK_SIM_NONLINEAR, DIST_QD2);
    run_disturbance(l, TANK_SIM_NONLINEAR, DIST_A2);
    run_disturbance(l, TANK_SIM_LINEAR, DIST_LINEAR_INPUT);
}

/* NOTES.md cross-check: eq. (26) + actuator lag, unit step, no saturation anywhere, unfiltered derivative on
 * the error: the continuous-time loop overshoots 51.5 %. */
static void test_pid_unsaturated_linear_matches_notes(void **state)
{
    loop_t *l = pid_loop(state);
    l->pid_cfg.filter_n = 0.0;
    l->pid_cfg.out_min = -1e9;
    l->pid_cfg.out_max = 1e9;
    l->pid_cfg.integral_min = -1e9;
    l->pid_cfg.integral_max = 1e9;
    tank_sim_t plant;
    tank_sim_init(&plant, TANK_SIM_LINEAR, 9.0);
    plant.qmin = -1e9;
    plant.qmax = 1e9;
    simulate(l, &plant, 9.0, 10.0, DIST_NONE);
    const tank_sim_step_metrics_t m = tank_sim_step_metrics(l->y, N_SAMPLES, DT_S, 9.0, 10.0);
    print_message("PID (Table II)  linear, unsaturated, unfiltered D: overshoot %.2f %% rise %.2f s settling "
                  "%.2f s (NOTES.md: 51.5 %%, 4.6 s, 69 s)\n",
                  m.overshoot_pct, m.rise_s, m.settling_s);
    assert_double_near(m.overshoot_pct, 51.5, 1.0);
    assert_double_near(m.rise_s, 4.6, 0.2);
}

static void test_fuzzy_steps_no_overshoot(void **state)
{
    loop_t *l = fuzzy_loop(state);
    const tank_sim_kind_t kinds[] = {TANK_SIM_NONLINEAR, TANK_SIM_LINEAR};
    const double r[] = {10.0, 14.0};
    for (size_t i = 0; i < 2; i++) {
        for (size_t j = 0; j < 2; j++) {
            const tank_sim_step_metrics_t m = run_step(l, kinds[i], r[j]);
            assert_true(m.overshoot_pct <= 1.0);
            assert_true(m.rise_s > 0.0);
            /* Tank 1 never reaches its 30 cm rim (the PID with Table II gains does on the 5 cm step). */
            assert_true(kinds[i] == TANK_SIM_LINEAR || l->h1_max < 30.0);
        }
    }
    /* Integral action stays alive: the FIS's Ki range starts above zero and the floor was never needed. */
    assert_int_equal(l->fz.stats.ki_floor_hits, 0);
    assert_true(pid_get_gains(&l->fz.pid).ki >= l->fz_cfg.ki_min);
}

/* Beyond the reference conditions: other operating points and a faster / slower pump (Tc 0.5 s and 2 s).
 * Rising steps stay within 1 %; falling 1 cm steps undershoot by a few hundredths of a cm (the paper's
 * table lowers the gains above the setpoint: docs/fuzzy_pid.md) and are only printed. */
static void test_fuzzy_robustness(void **state)
{
    loop_t *l = fuzzy_loop(state);
    const struct {
        tank_sim_kind_t kind;
        double h0, r, tc;
    } up[] = {
        {TANK_SIM_NONLINEAR, 9.0, 10.0, 0.5},  {TANK_SIM_NONLINEAR, 9.0, 10.0, 2.0},
        {TANK_SIM_NONLINEAR, 9.0, 14.0, 2.0},  {TANK_SIM_LINEAR, 9.0, 10.0, 2.0},
        {TANK_SIM_NONLINEAR, 5.0, 6.0, 1.0},   {TANK_SIM_NONLINEAR, 5.0, 9.0, 1.0},
        {TANK_SIM_NONLINEAR, 15.0, 16.0, 2.0}, {TANK_SIM_NONLINEAR, 15.0, 18.0, 1.0},
    };
    for (size_t i = 0; i < sizeof up / sizeof up[0]; i++) {
        const tank_sim_step_metrics_t m = run_step_from(l, up[i].kind, up[i].h0, up[i].r, up[i].tc);
        assert_true(m.overshoot_pct <= 1.0);
    }
    /* Sensor noise +-0.005 cm and 0.001 cm quantisation on the measurement (metrics on the true level). */
    l->noise_cm = 0.005;
    l->rng = 1;
    assert_true(run_step_from(l, TANK_SIM_NONLINEAR, 9.0, 10.0, 1.0).overshoot_pct <= 1.0);
    assert_true(run_step_from(l, TANK_SIM_LINEAR, 9.0, 10.0, 1.0).overshoot_pct <= 1.0);
    l->noise_cm = 0.0;
    const double down[][2] = {{9.0, 8.0}, {14.0, 9.0}, {15.0, 14.0}};
    for (size_t i = 0; i < 3; i++) {
        (void)run_step_from(l, TANK_SIM_NONLINEAR, down[i][0], down[i][1], 1.0);
    }
}

static void test_fuzzy_disturbances_return_to_setpoint(void **state)
{
    loop_t *l = fuzzy_loop(state);
    run_disturbance(l, TANK_SIM_NONLINEAR, DIST_QD2);
    run_disturbance(l, TANK_SIM_NONLINEAR, DIST_A2);
    run_disturbance(l, TANK_SIM_LINEAR, DIST_LINEAR_INPUT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pid_steps),
        cmocka_unit_test(test_pid_disturbances),
        cmocka_unit_test(test_pid_unsaturated_linear_matches_notes),
        cmocka_unit_test(test_fuzzy_steps_no_overshoot),
        cmocka_unit_test(test_fuzzy_robustness),
        cmocka_unit_test(test_fuzzy_disturbances_return_to_setpoint),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
