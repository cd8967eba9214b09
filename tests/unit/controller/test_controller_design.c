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
#include "controller.h"
#include "fis.h"
#include "loop_design.h"
#include "tank_analysis.h"
#include "tank_model.h"

#include "../test_util.h"

#include <stdlib.h>
#include <string.h>

#ifndef TEST_FIS_PATH
#error "TEST_FIS_PATH must name controller/fis/fuzzy_pid.fis"
#endif
#ifndef TEST_IMPROVED_FIS_PATH
#error "TEST_IMPROVED_FIS_PATH must name controller/fis/fuzzy_pid_improved.fis"
#endif

#define PERIOD_US 10000u
#define PERIOD_S 0.01
#define H_S 0.01
#define MS_LIMIT 1.6
#define BAND_CM 0.05    /* disturbance recovery band */
#define EVENT_AT_S 10.0 /* setpoint step or disturbance, after this long at rest in RUN */

/* ---- the loop: controller_t + tank_model in lockstep ---- */

typedef struct {
    double flow;
    bool enable;
    uint8_t sync_counter;
    uint8_t state;
} bus_record_t;

static controller_status_t rec_pump_cmd(void *user, double flow, bool enable, bool safe_mode)
{
    bus_record_t *b = user;
    (void)safe_mode;
    b->flow = flow;
    b->enable = enable;
    return CONTROLLER_OK;
}

static controller_status_t rec_sync(void *user, uint8_t counter)
{
    ((bus_record_t *)user)->sync_counter = counter;
    return CONTROLLER_OK;
}

static controller_status_t rec_status(void *user, uint8_t state, uint8_t algorithm, double setpoint, uint32_t faults)
{
    (void)algorithm;
    (void)setpoint;
    (void)faults;
    ((bus_record_t *)user)->state = state;
    return CONTROLLER_OK;
}

static controller_status_t rec_emcy(void *user, uint16_t code, uint8_t severity, uint32_t info)
{
    (void)user;
    (void)code;
    (void)severity;
    (void)info;
    return CONTROLLER_OK;
}

static controller_status_t rec_heartbeat(void *user, uint8_t nmt, bool fault)
{
    (void)user;
    (void)nmt;
    (void)fault;
    return CONTROLLER_OK;
}

typedef enum { PLANT_NONLINEAR, PLANT_LINEAR } plant_kind_t;

typedef struct {
    controller_config_t cfg;
    fuzzy_config_t fis;
    controller_t ctrl;
    bus_record_t bus;
    tank_model_t plant; /* must not move after tank_model_init: the loop lives on the heap */
    bool plant_up;
    uint64_t now_us;
    double qd2_cm3s;
} loop_t;

static void set_key(controller_config_t *cfg, const char *assignment)
{
    tank_error_t err;
    if (tank_config_set(controller_config_schema(), cfg, assignment, &err) != TANK_CONFIG_OK) {
        fail_msg("--set %s: %s", assignment, err.message);
    }
}

/* A controller configured by the NULL-terminated assignments sets (after setpoint.h2 = h2_cm), the plant at
 * its steady state at h2_cm (linear: eq. (26) with numerator lin_num around that point). */
static loop_t *loop_new(const char *const *sets, double h2_cm, plant_kind_t kind, double lin_num)
{
    loop_t *l = calloc(1, sizeof *l);
    assert_non_null(l);
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&l->cfg, &err), TANK_CONFIG_OK);
    char kv[64];
    (void)snprintf(kv, sizeof kv, "setpoint.h2=%.17g", h2_cm);
    set_key(&l->cfg, kv);
    for (size_t i = 0; sets != NULL && sets[i] != NULL; i++) {
        set_key(&l->cfg, sets[i]);
    }
    const char *fis_path =
        l->cfg.fuzzy.rule_base == CONTROLLER_RULE_BASE_IMPROVED ? TEST_IMPROVED_FIS_PATH : TEST_FIS_PATH;
    tank_error_t fe;
    if (fis_load_file(fis_path, &l->fis, &fe) != FIS_OK) {
        fail_msg("%s: %s", fis_path, fe.message);
    }

    tank_model_config_t pc;
    tank_model_default_config(&pc);
    double h1 = 0.0;
    double qp = 0.0;
    assert_int_equal(tank_analysis_steady_state(&pc, h2_cm, &h1, &qp), TANK_MODEL_OK);
    if (kind == PLANT_LINEAR) {
        pc.kind = TANK_MODEL_LINEAR_PAPER;
        pc.linear.h1op_cm = h1;
        pc.linear.h2op_cm = h2_cm;
        pc.linear.qop_cm3s = qp;
        pc.linear.num_cm_s_cm3 = lin_num;
    }
    pc.h1_init_cm = h1;
    pc.h2_init_cm = h2_cm;
    pc.qp_init_cm3s = qp;
    if (tank_model_init(&l->plant, &pc) != TANK_MODEL_OK) {
        fail_msg("tank_model_init: %s", tank_model_last_error(&l->plant));
    }
    l->plant_up = true;
    const controller_bus_t bus = {.send_pump_cmd = rec_pump_cmd,
                                  .send_sync = rec_sync,
                                  .send_status = rec_status,
                                  .send_emcy = rec_emcy,
                                  .send_heartbeat = rec_heartbeat,
                                  .user = &l->bus};
    tank_error_t why;
    if (controller_init(&l->ctrl, &l->cfg, &l->fis, &bus, &why) != CONTROLLER_OK) {
        fail_msg("controller_init: %s", why.message);
    }
    return l;
}

static void loop_free(loop_t *l)
{
    if (l != NULL && l->plant_up) {
        tank_model_destroy(&l->plant);
    }
    free(l);
}

static void nodes_report(loop_t *l)
{
    tank_model_state_t st;
    assert_int_equal(tank_model_state(&l->plant, &st), TANK_MODEL_OK);
    if (l->now_us % 100000u == 0) {
        controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_PUMP, 5, false, l->now_us);
        controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL1, 5, false, l->now_us);
        controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL2, 5, false, l->now_us);
    }
    controller_on_level(&l->ctrl, 1, st.h1_cm, 0, E2E_OK, l->now_us);
    controller_on_level(&l->ctrl, 2, st.h2_cm, 0, E2E_OK, l->now_us);
    controller_on_pump_fb(&l->ctrl, st.qp_cm3s, 1, 0, l->bus.sync_counter, E2E_OK, l->now_us);
}

/* One lockstep period; returns H2 after it. */
static double loop_period(loop_t *l)
{
    assert_int_equal(controller_step(&l->ctrl, l->now_us), CONTROLLER_OK);
    const double u = l->bus.enable ? l->bus.flow : 0.0;
    if (tank_model_set_inputs(&l->plant, u, 0.0, l->qd2_cm3s) != TANK_MODEL_OK ||
        tank_model_advance(&l->plant, PERIOD_S) != TANK_MODEL_OK) {
        fail_msg("plant: %s", tank_model_last_error(&l->plant));
    }
    l->now_us += PERIOD_US;
    nodes_report(l);
    tank_model_state_t st;
    assert_int_equal(tank_model_state(&l->plant, &st), TANK_MODEL_OK);
    return st.h2_cm;
}

static void loop_start(loop_t *l)
{
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_PUMP, 5, false, l->now_us);
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL1, 5, false, l->now_us);
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL2, 5, false, l->now_us);
    nodes_report(l);
    for (int i = 0; i < 10 && l->bus.state != SUPERVISOR_RUN; i++) {
        (void)loop_period(l);
    }
    assert_int_equal(l->bus.state, SUPERVISOR_RUN);
}

/* ---- scenarios and their figures ---- */

typedef struct {
    const char *name;
    plant_kind_t plant;
    double lin_num;
    double from_cm;
    double to_cm;      /* == from_cm: the drain scenario */
    double qd2_cm3s;   /* disturbance from EVENT_AT_S on */
    double run_s;      /* after the event */
} scenario_t;

typedef struct {
    double overshoot_pct; /* steps: beyond the new setpoint, % of the step; drain: largest deviation, cm */
    double settle_s;      /* steps: last exit from the 2 % band; drain: last exit from BAND_CM (recovery) */
    double tv;            /* total variation of q_cmd after the event, cm^3/s */
    double final_err_cm;  /* |r - H2| at the end */
    bool stayed_in_run;
} result_t;

static bool is_step(const scenario_t *s)
{
    return islessgreater(s->to_cm, s->from_cm);
}

static result_t run(const char *const *sets, const scenario_t *s)
{
    loop_t *l = loop_new(sets, s->from_cm, s->plant, s->lin_num);
    loop_start(l);
    for (int i = 0; i < (int)lround(EVENT_AT_S / PERIOD_S); i++) {
        (void)loop_period(l);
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
        const double h2 = loop_period(l);
        e = s->to_cm - h2;
        peak = is_step(s) ? fmax(peak, -dir * e) : fmax(peak, fabs(e));
        if (fabs(e) >= band) {
            res.settle_s = i * PERIOD_S;
        }
        const double u = controller_telemetry(&l->ctrl)->q_cmd_cm3s;
        res.tv += fabs(u - u_prev);
        u_prev = u;
        res.stayed_in_run = res.stayed_in_run && l->bus.state == SUPERVISOR_RUN;
    }
    res.overshoot_pct = is_step(s) ? 100.0 * peak / fabs(step) : peak;
    res.final_err_cm = fabs(e);
    loop_free(l);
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
    print_message("SIMC tau_c = theta: Kp %.2f Ki %.3f Kd %.1f, Ms %.3f; tau_c = 2 theta: Kp %.2f Ki %.3f Kd %.1f, "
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
        print_message("| %s | %s | %.2f %% | %.1f s | | %.0f |%s\n", s->name, ctrl, r->overshoot_pct, r->settle_s,
                      r->tv, r->stayed_in_run ? "" : " left RUN");
    } else {
        print_message("| %s | %s | %.3f cm | | %.1f s | %.0f |%s\n", s->name, ctrl, r->overshoot_pct, r->settle_s,
                      r->tv, r->stayed_in_run ? "" : " left RUN");
    }
}

static void test_shootout(void **state)
{
    (void)state;
    const pid_gains_t g1 = simc_at_9(1.0, NULL);
    const pid_gains_t g2 = simc_at_9(2.0, NULL);
    const char *env_b = getenv("DESIGN_SIMC_B");
    const double b_simc = env_b != NULL ? atof(env_b) : 0.5;
    controller_def_t defs[8];
    size_t n = 0;
    defs[n++] = (controller_def_t){.name = "fuzzy paper", .text = {"control.algorithm=fuzzy"}};
    defs[n++] = (controller_def_t){.name = "fuzzy improved",
                                   .text = {"control.algorithm=fuzzy", "fuzzy.rule_base=improved"}};
    defs[n++] = def_pid("SIMC tau_c = theta", &g1, b_simc);
    defs[n++] = def_pid("SIMC tau_c = 2 theta", &g2, b_simc);
    defs[n++] = (controller_def_t){.name = "scheduled PID", .text = {"control.algorithm=scheduled_pid"}};
    defs[n] = def_pid("SIMC 2 theta + feedforward", &g2, b_simc);
    def_add(&defs[n++], "control.feedforward=true", NAN);
    const char *only = getenv("DESIGN_ONLY");
    print_message("| Scenario | Controller | Overshoot | Settling | Recovery | TV(u) |\n");
    for (size_t k = 0; k < N_SCENARIOS; k++) {
        for (size_t i = 0; i < n; i++) {
            if (only != NULL && strstr(defs[i].name, only) == NULL) {
                continue;
            }
            const result_t r = run(def_sets(&defs[i]), &scenarios[k]);
            print_result(defs[i].name, &scenarios[k], &r);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_simc_from_linearisation),
        cmocka_unit_test(test_shootout),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
