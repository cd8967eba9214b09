/* Issue 11, defect 1: a level sensor that fails low, in the closed loop of tests/support/rig_loop (the real
 * controller_t against the real plant model, in lockstep, in process).
 *
 * Faults (injected between the plant and the controller, silent: no status bit unless the test says so):
 * a jump of the reading to 0, or a drift of the reading towards 0 at a given rate, held at 0 once it gets
 * there (a sensor clamped at the bottom of its span). Targets (docs/controller.md, "Plausibility"):
 *   - a jump, or a drift of 1 cm/s or faster: SAFE within FAST_DETECT_S of the fault's start;
 *   - a slow drift (0.01 .. 1 cm/s): SAFE before the reading is SLOW_OFFSET_CM off the truth;
 *   - in every case no true level above MAX_LEVEL_CM.
 * And no false trip: the paper's step and disturbance (nonlinear and the paper's linear plant), a drain to
 * the lowest setpoint and a large step, on the nominal plant and with each of a1, a2, a3, A1, A2, pump gain
 * and pump lag off by +-20 %. */
#include "rig_loop.h"

#include "../test_util.h"

#include <stdlib.h>
#include <string.h>

#ifndef TEST_FIS_PATH
#error "TEST_FIS_PATH must name controller/fis/fuzzy_pid.fis"
#endif

#define PERIOD_S RIG_LOOP_PERIOD_S
#define FAULT_T_S 20.0
/* The 2 s, with a margin (the first round took up to 1.96 s). */
#define FAST_DETECT_S 1.5
#define SLOW_OFFSET_CM 13.0
#define MAX_LEVEL_CM 28.5

typedef struct {
    int tank;         /* 1 or 2; 0 = no fault */
    double rate_cm_s; /* drift towards 0; 0 = a jump */
    bool under_range; /* once at 0 the sensor flags UnderRange (a 4-20 mA loop below 4 mA) */
    double t0_s;      /* fault start */
    double start_cm;  /* reading at t0 (taken from the truth at the first faulty sample) */
    bool started;
    double offset_cm; /* largest |reading - truth| so far */
    double t_1cm_s;   /* the reading first 1 cm off the truth (0: not yet) */
} fail_low_t;

static double fail_low_sensor(void *user, int tank, double truth_cm, uint64_t t_us, uint8_t *flags)
{
    fail_low_t *f = user;
    const double t = (double)t_us * 1e-6;
    if (tank != f->tank || t < f->t0_s) {
        return truth_cm;
    }
    if (!f->started) {
        f->started = true;
        f->start_cm = truth_cm;
    }
    double y = f->rate_cm_s > 0.0 ? f->start_cm - f->rate_cm_s * (t - f->t0_s) : 0.0;
    if (y <= 0.0) {
        y = 0.0;
        if (f->under_range) {
            *flags |= RIG_LEVEL_UNDER_RANGE;
        }
    }
    f->offset_cm = fmax(f->offset_cm, fabs(truth_cm - y));
    if (f->offset_cm >= 1.0 && !(f->t_1cm_s > 0.0)) {
        f->t_1cm_s = t;
    }
    return y;
}

/* "The reading leaves what the physics allows" (issue 11's 2 s target runs from there): the first instant t
 * at which the faulty reading's fall over [t - PHYS_WINDOW_S, t] exceeds PHYS_WINDOW_S times the largest fall
 * rate the tank equations allow over that window: the outflows at the tank's highest reading in the window,
 * the inflows (tank 1: the lowest pump feedback; tank 2: from tank 1 at the lowest H1 reading) subtracted,
 * every coefficient PHYS_UNCERTAINTY off in the worst direction, the area that much smaller, plus the
 * disturbance allowance plausibility.disturbance1/2 as configured. No noise band: the readings of this test
 * are exact. The rate check must then find it within FAST_DETECT_S with its own margins (uncertainty 0.25,
 * the noise band). */
#define PHYS_WINDOW_S 0.1
#define PHYS_UNCERTAINTY 0.2
#define PHYS_N 10

typedef struct {
    double h[2][PHYS_N + 1]; /* readings, newest at index k % (PHYS_N + 1) */
    double q[PHYS_N + 1];    /* pump feedback */
    int k;
    double t_leave_s; /* NAN until it left */
} physics_t;

static double sq(double x)
{
    return x > 0.0 ? sqrt(x) : 0.0;
}

static void physics_step(physics_t *p, const rig_loop_t *l, int tank, double t_s)
{
    const int slot = p->k % (PHYS_N + 1);
    p->h[0][slot] = l->reading_cm[0];
    p->h[1][slot] = l->reading_cm[1];
    p->q[slot] = isfinite(l->ctrl.sup.pump_fb_cm3s) ? l->ctrl.sup.pump_fb_cm3s : 0.0;
    p->k++;
    if (p->k <= PHYS_N || tank == 0 || !isnan(p->t_leave_s)) {
        return;
    }
    double hi[2] = {-INFINITY, -INFINITY};
    double lo[2] = {INFINITY, INFINITY};
    double qlo = INFINITY;
    for (int j = 0; j <= PHYS_N; j++) {
        for (int i = 0; i < 2; i++) {
            hi[i] = fmax(hi[i], p->h[i][j]);
            lo[i] = fmin(lo[i], p->h[i][j]);
        }
        qlo = fmin(qlo, p->q[j]);
    }
    const controller_config_t *c = &l->cfg;
    const double up = 1.0 + PHYS_UNCERTAINTY;
    const double down = 1.0 - PHYS_UNCERTAINTY;
    double fall = 0.0;
    if (tank == 1) {
        fall = up * (c->rig.a1 * sq(hi[0]) + c->rig.a3 * sq(hi[0] - lo[1])) +
               c->plausibility.disturbance1_cm3s - down * (qlo + c->rig.a3 * sq(lo[1] - hi[0]));
    } else {
        fall = up * (c->rig.a2 * sq(hi[1]) + c->rig.a3 * sq(hi[1] - lo[0])) +
               c->plausibility.disturbance2_cm3s - down * c->rig.a3 * sq(lo[0] - hi[1]);
    }
    const double area = down * (tank == 1 ? c->plausibility.area1_cm2 : c->plausibility.area2_cm2);
    const int i = tank - 1;
    const double change = p->h[i][slot] - p->h[i][(slot + 1) % (PHYS_N + 1)];
    if (-change > fmax(fall, 0.0) / area * PHYS_WINDOW_S) {
        p->t_leave_s = t_s;
    }
}

typedef struct {
    double t_leave_s; /* the reading left what the physics allows (NAN if never) */
    double t_safe_s;  /* first SAFE (NAN if never) */
    uint32_t cause;   /* safe_cause */
    double offset_cm; /* |reading - truth| of the faulty sensor when SAFE came */
    double max_h1_cm; /* true levels over the whole run */
    double max_h2_cm;
    double run_s;       /* time spent in RUN */
    int hh_engagements; /* times the high-high interlock engaged */
} run_result_t;

static const rig_loop_config_t NOMINAL = {.kind = RIG_LOOP_NONLINEAR, .fis_path = TEST_FIS_PATH};

/* Runs l for run_s seconds; stops early seconds_after_safe after SAFE when stop_at_safe. */
static run_result_t run(rig_loop_t *l, double run_s, const fail_low_t *f)
{
    run_result_t r = {.t_safe_s = NAN};
    physics_t phys = {.t_leave_s = NAN};
    const int n = (int)lround(run_s / PERIOD_S);
    bool interlock = false;
    for (int i = 0; i < n; i++) {
        const tank_model_state_t st = rig_loop_period(l);
        const controller_telemetry_t *t = controller_telemetry(&l->ctrl);
        if (isnan(r.t_safe_s)) {
            physics_step(&phys, l, f != NULL ? f->tank : 0, (double)t->t_us * 1e-6);
        }
        r.max_h1_cm = fmax(r.max_h1_cm, st.h1_cm);
        r.max_h2_cm = fmax(r.max_h2_cm, st.h2_cm);
        const bool hh = (t->fault_bits & CTRL_FAULT_HIGH_HIGH) != 0;
        if (getenv("TRACE") != NULL && (hh != interlock || (i % 500) == 0)) {
            printf("t %.2f H1 %.3f H2 %.3f read %.3f %.3f q %.1f hh %d d %.1f %.1f\n", (double)t->t_us * 1e-6,
                   st.h1_cm, st.h2_cm, l->reading_cm[0], l->reading_cm[1], t->q_cmd_cm3s, hh,
                   l->ctrl.monitor.obs[0].d_cm3s, l->ctrl.monitor.obs[1].d_cm3s);
        }
        r.hh_engagements += hh && !interlock;
        interlock = hh;
        if (t->state == SUPERVISOR_RUN) {
            r.run_s += PERIOD_S;
        }
        if (t->state == SUPERVISOR_SAFE && isnan(r.t_safe_s)) {
            r.t_safe_s = (double)t->t_us * 1e-6;
            r.cause = t->safe_cause;
            r.offset_cm = f != NULL ? f->offset_cm : 0.0;
        }
    }
    r.t_leave_s = phys.t_leave_s;
    return r;
}

static const char *cause_name(uint32_t cause)
{
    static char buf[128];
    return supervisor_fault_names(cause, buf, sizeof buf);
}

/* At rest at H2 = 9 cm, then the fault at FAULT_T_S; 200 s in all. */
static run_result_t fault_run(fail_low_t *f, const char *algorithm)
{
    char kv[64];
    (void)snprintf(kv, sizeof kv, "control.algorithm=%s", algorithm);
    const char *const sets[] = {kv, NULL};
    rig_loop_t *l = rig_loop_new(&NOMINAL, 9.0, sets);
    rig_loop_start(l);
    l->sensor = fail_low_sensor;
    l->sensor_user = f;
    const double len = f->rate_cm_s > 0.0 ? fmax(180.0, (SLOW_OFFSET_CM + 2.0) / f->rate_cm_s) : 180.0;
    const run_result_t r = run(l, FAULT_T_S + len, f);
    rig_loop_free(l);
    print_message(
        "fail-low LEVEL%d %s rate %.3g cm/s%s: SAFE at %.2f s (%.2f s after the fault, %.2f s after "
        "leaving the physics, %.2f s after 1 cm off, offset %.2f cm, cause %s), RUN %.1f s, max H1 %.2f H2 "
        "%.2f cm, %d "
        "interlock engagements\n",
        f->tank, algorithm, f->rate_cm_s, f->under_range ? " +UnderRange" : "", r.t_safe_s,
        r.t_safe_s - f->t0_s, r.t_safe_s - r.t_leave_s, r.t_safe_s - f->t_1cm_s, r.offset_cm,
        cause_name(r.cause), r.run_s, r.max_h1_cm, r.max_h2_cm, r.hh_engagements);
    return r;
}

/* Limits of one fault case: SAFE within detect_s of the fault (fast cases) or before the reading is
 * offset_cm off the truth (slow drifts), and no true level above level_cm. */
typedef struct {
    double detect_s;
    double offset_cm;
    double level_cm;
} limits_t;

static void check_fault(int tank, double rate_cm_s, bool under_range, const char *algorithm, limits_t lim)
{
    fail_low_t f = {.tank = tank, .rate_cm_s = rate_cm_s, .under_range = under_range, .t0_s = FAULT_T_S};
    const run_result_t r = fault_run(&f, algorithm);
    if (isnan(r.t_safe_s)) {
        fail_msg("LEVEL%d failing low at %.3g cm/s: never SAFE (RUN %.1f s, max H1 %.2f cm)", tank, rate_cm_s,
                 r.run_s, r.max_h1_cm);
    }
    if (r.t_safe_s - FAULT_T_S > lim.detect_s) {
        fail_msg("LEVEL%d failing low at %.3g cm/s: SAFE %.2f s after the fault, allowed %.1f s", tank,
                 rate_cm_s, r.t_safe_s - FAULT_T_S, lim.detect_s);
    }
    if (r.offset_cm > lim.offset_cm) {
        fail_msg("LEVEL%d drifting at %.3g cm/s: SAFE only %.2f cm off the truth, allowed %.1f cm", tank,
                 rate_cm_s, r.offset_cm, lim.offset_cm);
    }
    if (r.max_h1_cm > lim.level_cm || r.max_h2_cm > lim.level_cm) {
        fail_msg("LEVEL%d failing low at %.3g cm/s: H1 reached %.2f cm, H2 %.2f cm (allowed %.1f)", tank,
                 rate_cm_s, r.max_h1_cm, r.max_h2_cm, lim.level_cm);
    }
}

#define ANY_OFFSET 50.0
#define ANY_TIME 1e6

/* The review's case: LEVEL2 drifting silently to 0 at steady state kept the controller in RUN for 110 s,
 * cycling the pump against the interlock with H1 up to 29.2 cm. Now MODEL_RESIDUAL; but the PID drives the
 * true levels up faster than the residual can tell the reading from a 30 cm^3/s drain (docs/controller.md,
 * "What the checks cannot see"): SAFE at 12.4 cm off, H1 28.67 cm. */
static void test_level2_slow_drift_to_zero_trips(void **state)
{
    (void)state;
    check_fault(2, 0.1, false, "pid", (limits_t){ANY_TIME, 13.0, MAX_LEVEL_CM});
}

/* Jumps: the rate check, at the first faulty sample. */
static void test_jumps_to_zero_trip_at_once(void **state)
{
    (void)state;
    const limits_t at_once = {0.05, ANY_OFFSET, MAX_LEVEL_CM};
    check_fault(2, 0.0, false, "pid", at_once);
    check_fault(2, 0.0, false, "fuzzy", at_once);
    check_fault(1, 0.0, false, "pid", at_once);
    check_fault(1, 0.0, false, "fuzzy", at_once);
}

/* Jumps and drifts of 1 cm/s and faster: SAFE within FAST_DETECT_S of the reading leaving the physics
 * (physics_t). */
static void check_fast(int tank, double rate_cm_s, const char *algorithm)
{
    fail_low_t f = {.tank = tank, .rate_cm_s = rate_cm_s, .t0_s = FAULT_T_S};
    const run_result_t r = fault_run(&f, algorithm);
    if (isnan(r.t_leave_s) || isnan(r.t_safe_s)) {
        fail_msg("LEVEL%d failing low at %.3g cm/s: left the physics at %.2f s, SAFE at %.2f s", tank,
                 rate_cm_s, r.t_leave_s, r.t_safe_s);
    }
    if (r.t_safe_s - r.t_leave_s > FAST_DETECT_S) {
        fail_msg("LEVEL%d failing low at %.3g cm/s (%s): SAFE %.2f s after the reading left the physics (at "
                 "%.2f s), allowed %.1f s",
                 tank, rate_cm_s, algorithm, r.t_safe_s - r.t_leave_s, r.t_leave_s, FAST_DETECT_S);
    }
    if (r.max_h1_cm > MAX_LEVEL_CM || r.max_h2_cm > MAX_LEVEL_CM) {
        fail_msg("LEVEL%d failing low at %.3g cm/s: H1 reached %.2f cm, H2 %.2f cm (allowed %.1f)", tank,
                 rate_cm_s, r.max_h1_cm, r.max_h2_cm, MAX_LEVEL_CM);
    }
}

static void test_fast_drifts_trip(void **state)
{
    (void)state;
    const double rates[] = {1.0, 1.3, 1.6, 2.0, 2.5, 3.0, 5.0, 10.0};
    for (size_t i = 0; i < sizeof rates / sizeof rates[0]; i++) {
        check_fast(1, rates[i], "pid");
        check_fast(1, rates[i], "fuzzy");
        check_fast(2, rates[i], "pid");
        check_fast(2, rates[i], "fuzzy");
    }
}

/* Slow drifts: LEVEL1 before 4.5 cm off; LEVEL2 (the controlled level: the loop follows the reading) before
 * 13 cm off, with H1 held near the high-high level by the interlock until then. */
static void test_slow_drifts_trip(void **state)
{
    (void)state;
    const double rates[] = {0.01, 0.03, 0.1, 0.3};
    for (size_t i = 0; i < sizeof rates / sizeof rates[0]; i++) {
        check_fault(1, rates[i], false, "pid", (limits_t){ANY_TIME, 4.5, MAX_LEVEL_CM});
        check_fault(2, rates[i], false, "pid", (limits_t){ANY_TIME, 13.0, MAX_LEVEL_CM});
        check_fault(2, rates[i], false, "fuzzy", (limits_t){ANY_TIME, 13.0, MAX_LEVEL_CM});
    }
}

/* UnderRange (a broken 4-20 mA loop): refused by the supervisor, LEVELn_IMPLAUSIBLE at the first frame. */
static void test_under_range_trips(void **state)
{
    (void)state;
    const limits_t lim = {2.0, ANY_OFFSET, MAX_LEVEL_CM};
    check_fault(1, 3.0, true, "pid", lim);
    check_fault(2, 3.0, true, "fuzzy", lim);
}

/* ---- no false trip ---- */

typedef enum { SC_STEP, SC_DISTURBANCE, SC_DRAIN, SC_BIG_STEP } scenario_t;

static const char *const SCENARIO_NAMES[] = {"step 9 -> 10 cm", "Qd2 = -20 cm^3/s for 60 s",
                                             "drain 9 -> 0.5 cm", "step 9 -> 14 cm"};

/* Largest |d_i| / bound_i of the residual over a run (1 is the trip level). */
static double residual_ratio(const rig_loop_t *l)
{
    const level_monitor_t *m = &l->ctrl.monitor;
    const level_monitor_config_t *c = &m->cfg;
    const double dist[2] = {c->disturbance1_cm3s, c->disturbance2_cm3s};
    double worst = 0.0;
    for (int i = 0; i < 2; i++) {
        worst = fmax(worst, fabs(m->obs[i].d_cm3s) / (dist[i] + c->uncertainty * m->obs[i].bound_f));
    }
    const double cb = c->coupling_disturbance_cm3s + c->uncertainty * m->coupling_f;
    return fmax(worst, fmin(m->obs[0].d_cm3s, -m->obs[1].d_cm3s) / cb);
}

/* The plant's level sensor defaults (plant_emulator/plant_config.c): Gaussian noise of 0.02 cm, readings
 * quantised to 0.01 cm; seeded, so every run is the same. */
#define NOISE_STD_CM 0.02
#define NOISE_QUANT_CM 0.01

typedef struct {
    uint64_t state;
} noise_t;

static double noise_uniform(noise_t *n)
{
    n->state ^= n->state << 13;
    n->state ^= n->state >> 7;
    n->state ^= n->state << 17;
    return ((double)(n->state >> 11) + 0.5) / 9007199254740992.0;
}

static double noisy_sensor(void *user, int tank, double truth_cm, uint64_t t_us, uint8_t *flags)
{
    (void)tank;
    (void)t_us;
    (void)flags;
    noise_t *n = user;
    const double g = sqrt(-2.0 * log(noise_uniform(n))) * cos(6.283185307179586 * noise_uniform(n));
    return NOISE_QUANT_CM * round((truth_cm + NOISE_STD_CM * g) / NOISE_QUANT_CM);
}

/* A scenario from rest at 9 cm: 10 s, the change, 120 s. Fails on any SAFE. Returns the worst residual
 * ratio. */
static double no_trip_run(const rig_loop_config_t *rig, scenario_t sc, const char *algorithm,
                          const char *what, bool noisy)
{
    char kv[64];
    (void)snprintf(kv, sizeof kv, "control.algorithm=%s", algorithm);
    /* The paper's linear plant runs with the paper's interlock, as its golden scenarios do. */
    const char *const sets[] = {kv, rig->kind == RIG_LOOP_LINEAR ? "supervisor.hh_predict=false" : NULL,
                                NULL};
    rig_loop_t *l = rig_loop_new(rig, 9.0, sets);
    noise_t noise = {.state = 0x9e3779b97f4a7c15u};
    if (noisy) {
        l->sensor = noisy_sensor;
        l->sensor_user = &noise;
    }
    rig_loop_start(l);
    double worst = 0.0;
    for (int i = 0; i < 13000; i++) {
        if (i == 1000) {
            if (sc == SC_DISTURBANCE) {
                l->qd2_cm3s = -20.0;
            } else {
                const double to = sc == SC_STEP ? 10.0 : sc == SC_DRAIN ? 0.5 : 14.0;
                tank_error_t why;
                if (controller_request_setpoint(&l->ctrl, to, NULL, &why) != CONTROLLER_OK) {
                    fail_msg("setpoint %.3g: %s", to, why.message);
                }
            }
        }
        if (i == 7000 && sc == SC_DISTURBANCE) {
            l->qd2_cm3s = 0.0;
        }
        (void)rig_loop_period(l);
        const controller_telemetry_t *t = controller_telemetry(&l->ctrl);
        worst = fmax(worst, residual_ratio(l));
        if (t->state != SUPERVISOR_RUN) {
            char buf[128];
            fail_msg("%s, %s, %s: left RUN at %.2f s: %s (sensor check: LEVEL1 %s, LEVEL2 %s)", what,
                     SCENARIO_NAMES[sc], algorithm, (double)t->t_us * 1e-6,
                     supervisor_fault_names(t->fault_bits, buf, sizeof buf),
                     level_monitor_check_name(level_monitor_why(&l->ctrl.monitor, 1)),
                     level_monitor_check_name(level_monitor_why(&l->ctrl.monitor, 2)));
        }
    }
    rig_loop_free(l);
    print_message("no trip: %s, %s, %s%s: worst residual %.2f of its bound\n", what, SCENARIO_NAMES[sc],
                  algorithm, noisy ? ", sensor noise" : "", worst);
    return worst;
}

static void all_scenarios(const rig_loop_config_t *rig, const char *what)
{
    for (int sc = SC_STEP; sc <= SC_BIG_STEP; sc++) {
        (void)no_trip_run(rig, (scenario_t)sc, "pid", what, false);
        (void)no_trip_run(rig, (scenario_t)sc, "fuzzy", what, false);
        (void)no_trip_run(rig, (scenario_t)sc, "pid", what, true);
        (void)no_trip_run(rig, (scenario_t)sc, "fuzzy", what, true);
    }
}

static void test_nominal_plant_does_not_trip(void **state)
{
    (void)state;
    all_scenarios(&NOMINAL, "nominal");
}

/* The golden demo's plant: the paper's linear model (eq. (26), numerator 0.045), whose H2 is 2.7 times less
 * sensitive than the rig's: under the 20 cm^3/s load H1 sits at the high-high level. */
static void test_paper_linear_plant_does_not_trip(void **state)
{
    (void)state;
    const rig_loop_config_t rig = {
        .kind = RIG_LOOP_LINEAR, .lin_num_cm_s_cm3 = 0.045, .fis_path = TEST_FIS_PATH};
    /* as scenarios/paper_disturbance_linear.toml: the paper's interlock (no prediction) */
    (void)no_trip_run(&rig, SC_STEP, "pid", "paper linear", false);
    (void)no_trip_run(&rig, SC_STEP, "fuzzy", "paper linear", false);
    (void)no_trip_run(&rig, SC_DISTURBANCE, "pid", "paper linear", false);
    (void)no_trip_run(&rig, SC_DISTURBANCE, "fuzzy", "paper linear", false);
}

static void off_nominal(double factor)
{
    static const char *const names[] = {"a1", "a2", "a3", "A1", "A2", "pump lag", "pump gain"};
    for (int k = 0; k < 7; k++) {
        rig_loop_config_t rig = NOMINAL;
        double *f[] = {&rig.off.a1,    &rig.off.a2, &rig.off.a3,       &rig.off.area1,
                       &rig.off.area2, &rig.off.tc, &rig.off.pump_gain};
        *f[k] = factor;
        char what[64];
        (void)snprintf(what, sizeof what, "%s x %.2f", names[k], factor);
        all_scenarios(&rig, what);
    }
}

static void test_off_nominal_plant_minus_20_does_not_trip(void **state)
{
    (void)state;
    off_nominal(0.8);
}

static void test_off_nominal_plant_plus_20_does_not_trip(void **state)
{
    (void)state;
    off_nominal(1.2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_level2_slow_drift_to_zero_trips),
        cmocka_unit_test(test_jumps_to_zero_trip_at_once),
        cmocka_unit_test(test_fast_drifts_trip),
        cmocka_unit_test(test_slow_drifts_trip),
        cmocka_unit_test(test_under_range_trips),
        cmocka_unit_test(test_nominal_plant_does_not_trip),
        cmocka_unit_test(test_paper_linear_plant_does_not_trip),
        cmocka_unit_test(test_off_nominal_plant_minus_20_does_not_trip),
        cmocka_unit_test(test_off_nominal_plant_plus_20_does_not_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
