/* Controller design (issue 10, sections 5 (c), (d) and 7): the scheduled PID, the static feedforward and the
 * improved fuzzy PID against SIMC PIDs, with the real controller_t configured through the same
 * "section.key=value" path as `tank-controller --set` and the [controller] set table of `hil run`, closing
 * the loop in lockstep on a fake bus with the real plant model (tank_model, CVODE; the nonlinear rig and
 * the linear plant).
 *
 * SIMC: the rig linearised at the steady state of H2 = 9 cm (loop_design.h) has two tank modes (14.84 s,
 * 2.79 s) and the 1 s pump lag, no dead time; Skogestad's half rule gives the SOPDT
 * k = 0.1882 cm per cm^3/s, tau1 = 14.84 s, tau2 = 2.79 + 1/2 = 3.29 s, theta = 1/2 (pump) + h/2 (hold of
 * the 10 ms period) = 0.505 s. Ms is computed on the linearised loop (3 states, the 2DOF PID's feedback
 * path with its derivative filter, the hold's h/2 delay).
 *
 * Figures are printed for the report (docs/controller.md, docs/fuzzy_pid.md); the assertions are the
 * claims those docs make. */
#include "loop_design.h"
#include "rig_loop.h"

#include "../test_util.h"

#include <stdlib.h>
#include <string.h>

#ifndef TEST_FIS_PATH
#error "TEST_FIS_PATH must name controller/fis/fuzzy_pid.fis"
#endif
#ifndef TEST_IMPROVED_FIS_PATH
#error "TEST_IMPROVED_FIS_PATH must name controller/fis/fuzzy_pid_improved.fis"
#endif

#define PERIOD_US RIG_LOOP_PERIOD_US
#define PERIOD_S RIG_LOOP_PERIOD_S
#define H_S 0.01
#define MS_LIMIT 1.6
#define BAND_CM 0.05    /* disturbance recovery band */
#define EVENT_AT_S 10.0 /* setpoint step or disturbance, after this long at rest in RUN */

/* ---- the loop: controller_t + tank_model in lockstep (rig_loop.h) ---- */

typedef enum { PLANT_NONLINEAR, PLANT_LINEAR } plant_kind_t;

/* A controller configured by the NULL-terminated assignments sets (after setpoint.h2 = h2_cm), the plant at
 * its steady state at h2_cm (linear: eq. (26) with numerator lin_num around that point). */
static rig_loop_t *loop_new(const char *const *sets, double h2_cm, plant_kind_t kind, double lin_num)
{
    const rig_loop_config_t rig = {.kind = kind == PLANT_LINEAR ? RIG_LOOP_LINEAR : RIG_LOOP_NONLINEAR,
                                   .lin_num_cm_s_cm3 = lin_num,
                                   .lin_op = RIG_LOOP_OP_AT_H2,
                                   .fis_path = TEST_FIS_PATH,
                                   .improved_fis_path = TEST_IMPROVED_FIS_PATH};
    return rig_loop_new(&rig, h2_cm, sets);
}

/* ---- scenarios and their figures ---- */

typedef struct {
    const char *name;
    plant_kind_t plant;
    double lin_num;
    double from_cm;
    double to_cm;    /* == from_cm: the drain scenario */
    double qd2_cm3s; /* disturbance from EVENT_AT_S on */
    double run_s;    /* after the event */
} scenario_t;

typedef struct {
    double overshoot_pct; /* steps: beyond the new setpoint, % of the step; drain: largest deviation, cm */
    double settle_s;      /* steps: last exit from the 2 % band; drain: last exit from BAND_CM (recovery) */
    double tv;            /* total variation of q_cmd after the event, cm^3/s */
    double final_err_cm;  /* |r - H2| at the end */
    double h1_max_cm;     /* highest tank-1 level */
    double pump_off_s;    /* time the pump was off in RUN (the high-high interlock) */
    bool stayed_in_run;
} result_t;

static bool is_step(const scenario_t *s)
{
    return islessgreater(s->to_cm, s->from_cm);
}

static result_t run(const char *const *sets, const scenario_t *s)
{
    rig_loop_t *l = loop_new(sets, s->from_cm, s->plant, s->lin_num);
    rig_loop_start(l);
    for (int i = 0; i < (int)lround(EVENT_AT_S / PERIOD_S); i++) {
        (void)rig_loop_period(l);
    }
    if (is_step(s)) {
        tank_error_t why;
        if (controller_request_setpoint(&l->ctrl, s->to_cm, NULL, &why) != CONTROLLER_OK) {
            fail_msg("setpoint %.3g: %s", s->to_cm, why.message);
        }
    }
    l->qd2_cm3s = s->qd2_cm3s;
    const double step = s->to_cm - s->from_cm;
    const double dir = step > 0.0 ? 1.0 : -1.0;
    const double band = is_step(s) ? 0.02 * fabs(step) : BAND_CM;
    const int n = (int)lround(s->run_s / PERIOD_S);
    result_t res = {.stayed_in_run = true};
    double peak = 0.0;
    double u_prev = controller_telemetry(&l->ctrl)->q_cmd_cm3s;
    double e = 0.0;
    for (int i = 1; i <= n; i++) {
        const tank_model_state_t st = rig_loop_period(l);
        e = s->to_cm - st.h2_cm;
        peak = is_step(s) ? fmax(peak, -dir * e) : fmax(peak, fabs(e));
        if (fabs(e) >= band) {
            res.settle_s = i * PERIOD_S;
        }
        const double u = controller_telemetry(&l->ctrl)->q_cmd_cm3s;
        res.tv += fabs(u - u_prev);
        u_prev = u;
        res.stayed_in_run = res.stayed_in_run && l->bus.state == SUPERVISOR_RUN;
        res.h1_max_cm = fmax(res.h1_max_cm, st.h1_cm);
        if (!l->bus.enable) {
            res.pump_off_s += PERIOD_S;
        }
    }
    res.overshoot_pct = is_step(s) ? 100.0 * peak / fabs(step) : peak;
    res.final_err_cm = fabs(e);
    rig_loop_free(l);
    return res;
}

/* ---- the design numbers ---- */

static loop_design_plant_t plant_at(double h2_cm)
{
    loop_design_plant_t p;
    assert_int_equal(loop_design_linearise(h2_cm, 1.0, &p), 0);
    return p;
}

/* SIMC from the linearisation at 9 cm, tau_c = mult theta; N = 10 as pid.filter_n. */
static pid_gains_t simc_at_9(double mult, double *ms)
{
    const loop_design_plant_t p = plant_at(9.0);
    const loop_design_sopdt_t m = loop_design_half_rule(&p, H_S);
    const pid_gains_t g = loop_design_simc(&m, mult * m.theta_s);
    if (ms != NULL) {
        *ms = loop_design_ms(&p, &g, g.kd / g.kp / 10.0, H_S, 0.0);
    }
    return g;
}

static void test_simc_from_linearisation(void **state)
{
    (void)state;
    const loop_design_plant_t p = plant_at(9.0);
    const loop_design_sopdt_t m = loop_design_half_rule(&p, H_S);
    /* docs/paper.md section 4: DC gain 0.1882, tank modes 14.8 s and 2.8 s. */
    assert_double_near(m.k, 0.1882, 5e-4);
    assert_double_near(m.tau1_s, 14.84, 0.01);
    assert_double_near(m.tau2_s, 3.285, 0.01);
    assert_double_near(m.theta_s, 0.505, 1e-12);
    double ms1 = 0.0;
    double ms2 = 0.0;
    const pid_gains_t g1 = simc_at_9(1.0, &ms1);
    const pid_gains_t g2 = simc_at_9(2.0, &ms2);
    print_message(
        "SIMC tau_c = theta: Kp %.2f Ki %.3f Kd %.1f, Ms %.3f; tau_c = 2 theta: Kp %.2f Ki %.3f Kd %.1f, "
        "Ms %.3f\n",
        g1.kp, g1.ki, g1.kd, ms1, g2.kp, g2.ki, g2.kd, ms2);
    /* Kc = tau1/(k (tau_c + theta)), tau_I = 4 (tau_c + theta), tau_D = tau2, to parallel form. */
    const double kc = m.tau1_s / (m.k * 2.0 * m.theta_s);
    assert_double_near(g1.ki, kc / (8.0 * m.theta_s), 1e-9);
    assert_double_near(g1.kp, kc * (1.0 + m.tau2_s / (8.0 * m.theta_s)), 1e-9);
    /* Neither rule reaches Ms <= 1.6 on this plant (the half rule's theta is a small share of the lag). */
    assert_true(ms1 > 2.1 && ms2 > 1.65);
    /* Ms against a known case: the paper's Table II PID, Td/N filter, is 1.87 on the rig at 9 cm. */
    const pid_gains_t t2 = {.kp = 83.5, .ki = 14.5, .kd = 120.0};
    assert_double_near(loop_design_ms(&p, &t2, 120.0 / 83.5 / 10.0, H_S, 0.0), 1.870, 0.005);
}

/* ---- the shoot-out ---- */

static const scenario_t scenarios[] = {
    {"9 -> 10 cm", PLANT_NONLINEAR, 0.0, 9.0, 10.0, 0.0, 100.0},
    {"9 -> 14 cm", PLANT_NONLINEAR, 0.0, 9.0, 14.0, 0.0, 120.0},
    {"5 -> 15 cm", PLANT_NONLINEAR, 0.0, 5.0, 15.0, 0.0, 150.0},
    {"10 -> 9 cm", PLANT_NONLINEAR, 0.0, 10.0, 9.0, 0.0, 100.0},
    {"14 -> 9 cm", PLANT_NONLINEAR, 0.0, 14.0, 9.0, 0.0, 120.0},
    {"Qd2 = -20 at 9 cm", PLANT_NONLINEAR, 0.0, 9.0, 9.0, -20.0, 60.0},
    {"linear 0.1251, 9 -> 10 cm", PLANT_LINEAR, 0.1251, 9.0, 10.0, 0.0, 100.0},
    {"linear 0.1251, 9 -> 14 cm", PLANT_LINEAR, 0.1251, 9.0, 14.0, 0.0, 120.0},
};
#define N_SCENARIOS (sizeof scenarios / sizeof scenarios[0])

/* tau_c for Ms = 1.6 at 9 cm, as a multiple of theta (the [schedule] point at 9 cm), and its b. */
#define SIMC_MS16_MULT 2.3895
#define SIMC_MS16_B 0.5

#define MAX_SETS 12
typedef struct {
    const char *name;
    char text[MAX_SETS][64];
    const char *sets[MAX_SETS + 1];
} controller_def_t;

/* Appends "key=value" (value NAN: key is the whole assignment). */
static void def_add(controller_def_t *d, const char *key, double v)
{
    size_t n = 0;
    while (n < MAX_SETS && d->text[n][0] != '\0') {
        n++;
    }
    assert_true(n < MAX_SETS);
    if (isnan(v)) {
        (void)snprintf(d->text[n], sizeof d->text[n], "%s", key);
    } else {
        (void)snprintf(d->text[n], sizeof d->text[n], "%s=%.17g", key, v);
    }
}

/* The assignments as the NULL-terminated list loop_new takes (pointers into d: call where d stays). */
static const char *const *def_sets(controller_def_t *d)
{
    size_t n = 0;
    for (; n < MAX_SETS && d->text[n][0] != '\0'; n++) {
        d->sets[n] = d->text[n];
    }
    d->sets[n] = NULL;
    return d->sets;
}

/* A fixed-gain 2DOF PID: derivative on the measurement, setpoint weight b. */
static controller_def_t def_pid(const char *name, const pid_gains_t *g, double b)
{
    controller_def_t d = {.name = name};
    def_add(&d, "pid.kp", g->kp);
    def_add(&d, "pid.ki", g->ki);
    def_add(&d, "pid.kd", g->kd);
    def_add(&d, "pid.b", b);
    def_add(&d, "pid.deriv=on_measurement", NAN);
    return d;
}

static void print_result(const char *ctrl, const scenario_t *s, const result_t *r)
{
    if (is_step(s)) {
        print_message("| %s | %s | %.2f %% | %.1f s | | %.0f | %.2f cm, %.2f s |%s\n", s->name, ctrl,
                      r->overshoot_pct, r->settle_s, r->tv, r->h1_max_cm, r->pump_off_s,
                      r->stayed_in_run ? "" : " left RUN");
    } else {
        print_message("| %s | %s | %.3f cm | | %.1f s | %.0f | %.2f cm, %.2f s |%s\n", s->name, ctrl,
                      r->overshoot_pct, r->settle_s, r->tv, r->h1_max_cm, r->pump_off_s,
                      r->stayed_in_run ? "" : " left RUN");
    }
}

/* The controllers of the table (docs/controller.md): b of each SIMC PID is the largest in steps of 0.1
 * that keeps every step of the table within 1 % overshoot. */
#define SIMC_B_THETA 0.5
#define SIMC_B_2THETA 0.4

enum {
    C_FUZZY_PAPER,
    C_FUZZY_IMPROVED,
    C_SIMC_THETA,
    C_SIMC_2THETA,
    C_SIMC_MS16,
    C_SCHEDULED,
    C_SIMC_2THETA_FF,
    C_SCHEDULED_FF,
    N_CONTROLLERS
};

static void make_defs(controller_def_t defs[N_CONTROLLERS])
{
    const pid_gains_t g1 = simc_at_9(1.0, NULL);
    const pid_gains_t g2 = simc_at_9(2.0, NULL);
    const pid_gains_t g16 = simc_at_9(SIMC_MS16_MULT, NULL);
    memset(defs, 0, N_CONTROLLERS * sizeof defs[0]);
    defs[C_FUZZY_PAPER].name = "fuzzy paper";
    def_add(&defs[C_FUZZY_PAPER], "control.algorithm=fuzzy", NAN);
    defs[C_FUZZY_IMPROVED].name = "fuzzy improved";
    def_add(&defs[C_FUZZY_IMPROVED], "control.algorithm=fuzzy", NAN);
    def_add(&defs[C_FUZZY_IMPROVED], "fuzzy.rule_base=improved", NAN);
    defs[C_SIMC_THETA] = def_pid("SIMC tau_c = theta", &g1, SIMC_B_THETA);
    defs[C_SIMC_2THETA] = def_pid("SIMC tau_c = 2 theta", &g2, SIMC_B_2THETA);
    defs[C_SIMC_MS16] = def_pid("SIMC Ms = 1.6", &g16, SIMC_MS16_B);
    defs[C_SCHEDULED].name = "scheduled PID";
    def_add(&defs[C_SCHEDULED], "control.algorithm=scheduled_pid", NAN);
    defs[C_SIMC_2THETA_FF] = def_pid("SIMC 2 theta + feedforward", &g2, SIMC_B_2THETA);
    def_add(&defs[C_SIMC_2THETA_FF], "control.feedforward=true", NAN);
    defs[C_SCHEDULED_FF].name = "scheduled PID + feedforward";
    def_add(&defs[C_SCHEDULED_FF], "control.algorithm=scheduled_pid", NAN);
    def_add(&defs[C_SCHEDULED_FF], "control.feedforward=true", NAN);
}

static result_t results[N_SCENARIOS][N_CONTROLLERS];

/* Every controller on every scenario: the table of docs/controller.md, and the claims made there. */
static void test_shootout(void **state)
{
    (void)state;
    controller_def_t defs[N_CONTROLLERS];
    make_defs(defs);
    print_message(
        "| Scenario | Controller | Overshoot / largest deviation | Settling 2 %% | Recovery 0.05 cm | "
        "TV(u) cm^3/s | H1 peak, pump off (interlock) |\n");
    for (size_t k = 0; k < N_SCENARIOS; k++) {
        for (size_t i = 0; i < N_CONTROLLERS; i++) {
            results[k][i] = run(def_sets(&defs[i]), &scenarios[k]);
            print_result(defs[i].name, &scenarios[k], &results[k][i]);
            assert_true(results[k][i].final_err_cm < 0.01);
        }
    }
    for (size_t k = 0; k < N_SCENARIOS; k++) {
        if (is_step(&scenarios[k])) {
            /* The improved fuzzy PID never overshoots more than 1 %. */
            assert_true(results[k][C_FUZZY_IMPROVED].overshoot_pct <= 1.0);
        }
    }
    /* Where it is at least as fast as the SIMC PID of the same robustness (Ms 1.6): 9 -> 10, 9 -> 14,
     * 10 -> 9, 14 -> 9, the drain and the linear 9 -> 10; on 5 -> 15 and the linear 9 -> 14 tank 1 reaches
     * the high-high interlock and it is slower (docs/fuzzy_pid.md). */
    const size_t wins[] = {0, 1, 3, 4, 6};
    for (size_t w = 0; w < sizeof wins / sizeof wins[0]; w++) {
        assert_true(results[wins[w]][C_FUZZY_IMPROVED].settle_s <= results[wins[w]][C_SIMC_MS16].settle_s);
    }
    assert_true(results[5][C_FUZZY_IMPROVED].settle_s <= results[5][C_SIMC_MS16].settle_s);
    assert_true(results[2][C_FUZZY_IMPROVED].settle_s > results[2][C_SIMC_MS16].settle_s);
    /* ... where it drives tank 1 into the high-high interlock (28 cm), as on the linear 9 -> 14. */
    assert_true(results[2][C_FUZZY_IMPROVED].pump_off_s > 0.5 &&
                results[7][C_FUZZY_IMPROVED].pump_off_s > 0.5);
    assert_true(results[2][C_SCHEDULED].pump_off_s < PERIOD_S / 2.0);
    /* The paper rule base is the shipped one: its figures of docs/fuzzy_pid.md (0.35 %, 20.9 s in-process
     * from the exact equilibrium; here the controller starts through WAIT_FOR_NODES). */
    assert_double_near(results[0][C_FUZZY_PAPER].overshoot_pct, 0.36, 0.02);
    assert_double_near(results[5][C_FUZZY_PAPER].settle_s, 26.9, 0.2);
}

/* ---- robustness of the tables ---- */

/* A loop of the defaults (its schedule), not run. */
static rig_loop_t *loop_defaults(const char *const *sets)
{
    return loop_new(sets, 9.0, PLANT_NONLINEAR, 0.0);
}

/* The default [schedule] (SIMC at Ms = 1.6 per point) keeps Ms <= 1.6 at and between its points. */
static void test_schedule_ms(void **state)
{
    (void)state;
    rig_loop_t *l = loop_defaults(NULL);
    const double h2s[] = {3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 7.0, 8.0, 9.0, 10.5, 12.0, 13.5, 15.0, 16.5, 18.0};
    for (size_t i = 0; i < sizeof h2s / sizeof h2s[0]; i++) {
        const loop_design_plant_t p = plant_at(h2s[i]);
        const pid_gains_t g = gain_schedule_lookup(&l->ctrl.schedule, h2s[i]);
        const double ms = loop_design_ms(&p, &g, g.kd / g.kp / l->cfg.pid.filter_n, H_S, 0.0);
        print_message("schedule at %4.1f cm: Kp %.2f Ki %.3f Kd %.1f, Ms %.4f\n", h2s[i], g.kp, g.ki, g.kd,
                      ms);
        /* At the points Ms = 1.6 to the rounding of the table; between them the interpolated gains add a
         * little. */
        assert_true(ms <= MS_LIMIT + 0.002);
    }
    /* The 9 cm point is the SIMC PID of the comparison. */
    const pid_gains_t g16 = simc_at_9(SIMC_MS16_MULT, NULL);
    const pid_gains_t at9 = gain_schedule_lookup(&l->ctrl.schedule, 9.0);
    assert_double_near(at9.kp, g16.kp, 0.01);
    assert_double_near(at9.ki, g16.ki, 0.001);
    assert_double_near(at9.kd, g16.kd, 0.1);
    rig_loop_free(l);
}

/* The improved fuzzy PID's equivalent of Ms: the largest Ms of the gains it can schedule, i.e. the factors
 * its FIS gives over a 41 x 41 grid of (En, CEn) times the base gains at 5, 9 and 15 cm, with its derivative
 * filter Td/N. */
static void test_improved_ms(void **state)
{
    (void)state;
    static const char *const sets[] = {"control.algorithm=fuzzy", "fuzzy.rule_base=improved", NULL};
    rig_loop_t *l = loop_defaults(sets);
    fuzzy_t *f = &l->ctrl.fuzzy.fis;
    double ms_max = 0.0;
    double lo[3] = {1e9, 1e9, 1e9};
    double hi[3] = {0.0, 0.0, 0.0};
    const double h2s[] = {5.0, 9.0, 15.0};
    loop_design_plant_t plants[3];
    for (size_t h = 0; h < 3; h++) {
        plants[h] = plant_at(h2s[h]);
    }
    for (int i = 0; i <= 40; i++) {
        for (int j = 0; j <= 40; j++) {
            const double x[2] = {-1.0 + i / 20.0, -1.0 + j / 20.0};
            fuzzy_result_t fr;
            assert_int_equal(fuzzy_evaluate(f, x, 2, &fr), FUZZY_OK);
            for (size_t o = 0; o < 3; o++) {
                lo[o] = fmin(lo[o], fr.outputs[o]);
                hi[o] = fmax(hi[o], fr.outputs[o]);
            }
            for (size_t h = 0; h < 3; h++) {
                const pid_gains_t b = gain_schedule_lookup(&l->ctrl.schedule, h2s[h]);
                const pid_gains_t g = {
                    .kp = fr.outputs[0] * b.kp, .ki = fr.outputs[1] * b.ki, .kd = fr.outputs[2] * b.kd};
                ms_max =
                    fmax(ms_max, loop_design_ms(&plants[h], &g, g.kd / g.kp / l->cfg.pid.filter_n, H_S, 0.0));
            }
        }
    }
    print_message(
        "improved rule base: factors Kp %.3f..%.3f, Ki %.3f..%.3f, Kd %.3f..%.3f; largest Ms %.4f\n", lo[0],
        hi[0], lo[1], hi[1], lo[2], hi[2], ms_max);
    assert_true(ms_max <= MS_LIMIT);
    /* At rest (E = CE = 0): 0.98 Kp, Ki, 0.98 Kd of the scheduled SIMC PID (the 2 % leave room for the Ki
     * boost within Ms 1.6). */
    const double rest[2] = {0.0, 0.0};
    fuzzy_result_t fr;
    assert_int_equal(fuzzy_evaluate(f, rest, 2, &fr), FUZZY_OK);
    assert_double_near(fr.outputs[0], 0.98, 1e-9);
    assert_double_near(fr.outputs[1], 1.0, 1e-9);
    assert_double_near(fr.outputs[2], 0.98, 1e-9);
    rig_loop_free(l);
}

/* ---- scheduled PID: gain changes are bumpless ---- */

/* A table whose gains jump from Kp 50 to 200 between 8.99 and 9.01 cm, and the level moved across it by
 * 0.02 cm with the error at 1 cm: a positional retune would jump the output by dKp e = 150 cm^3/s; the
 * bumpless one moves it only by the increments Kp dP + Ki h e + Kd dD. */
static void test_scheduled_bumpless(void **state)
{
    (void)state;
    static const char *const sets[] = {"control.algorithm=scheduled_pid",
                                       "schedule.h2=8.99, 9.01",
                                       "schedule.kp=50, 200",
                                       "schedule.ki=5, 5",
                                       "schedule.kd=0, 0",
                                       "schedule.b=1",
                                       NULL};
    rig_loop_t *l = loop_new(sets, 10.0, PLANT_NONLINEAR, 0.0);
    /* The controller alone: levels fed by hand, H2 at 8.98 cm with the setpoint at 10 cm. */
    double y = 8.98;
    rig_loop_heartbeats(l, 0);
    double u_prev = 0.0;
    double jump = 0.0;
    bool was_run = false;
    for (int k = 0; k < 40; k++) {
        const uint64_t t = (uint64_t)k * PERIOD_US;
        if (k >= 20 && k < 24) {
            y += 0.01; /* crosses the table's step */
        }
        if (t % 100000u == 0) {
            rig_loop_heartbeats(l, t);
        }
        (void)supervisor_on_level_switch(&l->ctrl.sup, SUPERVISOR_SWITCH_HEALTHY, SUPERVISOR_SWITCH_HEALTHY,
                                         false, E2E_OK, t);
        controller_on_level(&l->ctrl, 1, 13.6, 0, E2E_OK, t);
        controller_on_level(&l->ctrl, 2, y, 0, E2E_OK, t);
        controller_on_pump_fb(&l->ctrl, l->bus.flow, 1, 0, l->bus.sync_counter, E2E_OK, t);
        assert_int_equal(controller_step(&l->ctrl, t), CONTROLLER_OK);
        const controller_telemetry_t *tel = controller_telemetry(&l->ctrl);
        if (was_run && tel->state == SUPERVISOR_RUN) {
            jump = fmax(jump, fabs(tel->q_cmd_cm3s - u_prev));
        }
        was_run = tel->state == SUPERVISOR_RUN;
        u_prev = tel->q_cmd_cm3s;
    }
    assert_int_equal(l->bus.state, SUPERVISOR_RUN);
    assert_double_near(controller_telemetry(&l->ctrl)->gains.kp, 200.0, 1e-9);
    /* Largest increment: Kp dy = 200 x 0.01 plus Ki h e; far below the 150 cm^3/s of a positional jump. */
    print_message("scheduled PID across a gain step: largest |du| per period %.3f cm^3/s\n", jump);
    assert_true(jump < 2.2);
    rig_loop_free(l);
}

/* ---- feedforward ---- */

/* With control.feedforward the output at rest is the steady-state flow and the integral holds only the
 * correction (0 on the nominal rig); a setpoint step moves the output by the new steady flow at once;
 * the loop still ends at the setpoint; off, nothing changes (the same runs as without the key). */
static void test_feedforward(void **state)
{
    (void)state;
    static const char *const on[] = {"control.feedforward=true", "pid.b=0.4", "pid.deriv=on_measurement",
                                     NULL};
    static const char *const off[] = {"control.feedforward=false", "pid.b=0.4", "pid.deriv=on_measurement",
                                      NULL};
    static const char *const plain[] = {"pid.b=0.4", "pid.deriv=on_measurement", NULL};
    rig_loop_t *l = loop_new(on, 9.0, PLANT_NONLINEAR, 0.0);
    rig_loop_start(l);
    for (int i = 0; i < 500; i++) {
        (void)rig_loop_period(l);
    }
    const controller_telemetry_t *t = controller_telemetry(&l->ctrl);
    const double q9 = controller_config_steady_flow_cm3s(&l->cfg.rig, 9.0);
    assert_double_near(t->q_cmd_cm3s, q9, 0.5);
    /* The integral carries the correction only: J = I - Kp (1 - b) r is the flow beyond the feedforward. */
    const double j = t->terms.i - t->gains.kp * (1.0 - 0.4) * 9.0;
    print_message(
        "feedforward at rest, 9 cm: q %.3f cm^3/s (steady flow %.3f), integral beyond the offset %.3f\n",
        t->q_cmd_cm3s, q9, j);
    assert_true(fabs(j) < 1.0);
    const double u_before = t->q_cmd_cm3s;
    tank_error_t why;
    assert_int_equal(controller_request_setpoint(&l->ctrl, 10.0, NULL, &why), CONTROLLER_OK);
    (void)rig_loop_period(l);
    const double q10 = controller_config_steady_flow_cm3s(&l->cfg.rig, 10.0);
    /* The step adds the feedforward's change and the weighted P kick Kp b dr, nothing from the integral. */
    assert_double_near(t->q_cmd_cm3s - u_before, (q10 - q9) + t->gains.kp * 0.4 * 1.0, 0.5);
    for (int i = 0; i < 10000; i++) {
        (void)rig_loop_period(l);
    }
    assert_double_near(t->h2_cm, 10.0, 0.005);
    rig_loop_free(l);

    /* Off is the plain controller, sample for sample. */
    const scenario_t s = {"9 -> 10", PLANT_NONLINEAR, 0.0, 9.0, 10.0, 0.0, 30.0};
    const result_t a = run(off, &s);
    const result_t b = run(plain, &s);
    assert_true(!islessgreater(a.overshoot_pct, b.overshoot_pct) && !islessgreater(a.settle_s, b.settle_s) &&
                !islessgreater(a.tv, b.tv) && !islessgreater(a.final_err_cm, b.final_err_cm));
}

/* ---- configuration errors ---- */

static void expect_init_error(const char *const *sets, const char *message)
{
    controller_config_t cfg;
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&cfg, &err), TANK_CONFIG_OK);
    for (size_t i = 0; sets[i] != NULL; i++) {
        rig_loop_set(&cfg, sets[i]);
    }
    static fuzzy_config_t fis;
    assert_int_equal(fis_load_file(TEST_FIS_PATH, &fis, &err), FIS_OK);
    static controller_t ctrl;
    rig_loop_bus_t rec = {0};
    const controller_bus_t bus = rig_loop_bus(&rec);
    assert_int_equal(controller_init(&ctrl, &cfg, &fis, &bus, &err), CONTROLLER_ERR_CONFIG);
    assert_string_equal(err.message, message);
}

static void test_schedule_config_errors(void **state)
{
    (void)state;
    static const char *const short_kp[] = {"schedule.kp=1, 2", NULL};
    expect_init_error(short_kp,
                      "[schedule]: schedule.h2, kp, ki, kd must have the same number of points, 1 .. 8 "
                      "(have 8, 2, 8, 8)");
    static const char *const order[] = {"schedule.h2=3, 4, 5, 5, 9, 12, 15, 18", NULL};
    expect_init_error(order,
                      "[schedule]: schedule.h2 must increase strictly: point 4 (5 cm) is not above point 3 "
                      "(5 cm)");
    /* Through the file loader too: a list with a bad element names it. */
    controller_config_t cfg;
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&cfg, &err), TANK_CONFIG_OK);
    assert_int_equal(
        tank_config_load_string(controller_config_schema(), &cfg, "c.ini", "[schedule]\nkd = 1, -2\n", &err),
        TANK_CONFIG_ERR_RANGE);
    assert_string_equal(err.message, "[schedule] kd = '1, -2': element 2 out of range; allowed: 1 .. 8 "
                                     "comma-separated numbers, each 0 .. 1000000 cm^3/s per cm/s");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_simc_from_linearisation),
        cmocka_unit_test(test_schedule_ms),
        cmocka_unit_test(test_improved_ms),
        cmocka_unit_test(test_scheduled_bumpless),
        cmocka_unit_test(test_feedforward),
        cmocka_unit_test(test_schedule_config_errors),
        cmocka_unit_test(test_shootout),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
