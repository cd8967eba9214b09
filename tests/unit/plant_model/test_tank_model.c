/* Unit tests of tank_model: closed forms, the paper's linearisation, an independent RK4 reference,
 * events, volume balance, the linear plant's analytic step response and every error path. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sundials/sundials_context.h>

#include "tank_analysis.h"
#include "tank_model.h"
#include "test_util.h"

/* Counting allocator (interposes malloc for the whole process, SUNDIALS included) so a test can check
 * that nothing allocates after tank_model_init. AddressSanitizer brings its own malloc: skipped there. */
#if defined(__SANITIZE_ADDRESS__)
#define TEST_COUNTS_ALLOCATIONS 0
#else
#define TEST_COUNTS_ALLOCATIONS 1
extern void *__libc_malloc(size_t n);
extern void *__libc_calloc(size_t n, size_t size);
extern void *__libc_realloc(void *p, size_t n);
static volatile long alloc_count;
static volatile long alloc_fail_at = -1; /* the allocation with this count returns NULL */

static bool alloc_should_fail(void)
{
    alloc_count++;
    return alloc_count == alloc_fail_at;
}

void *malloc(size_t n)
{
    return alloc_should_fail() ? NULL : __libc_malloc(n);
}

void *calloc(size_t n, size_t size)
{
    return alloc_should_fail() ? NULL : __libc_calloc(n, size);
}

void *realloc(void *p, size_t n)
{
    return alloc_should_fail() ? NULL : __libc_realloc(p, n);
}
#endif

static tank_model_config_t base_config(void)
{
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    return cfg;
}

static void init_ok(tank_model_t *m, const tank_model_config_t *cfg)
{
    tank_error_t err;
    const tank_model_status_t st = tank_model_init(m, cfg, &err);
    if (st != TANK_MODEL_OK) {
        fail_msg("init: %s: %s", tank_model_strerror(st), err.message);
    }
}

static void advance_ok(tank_model_t *m, double dt)
{
    tank_error_t err;
    const tank_model_status_t st = tank_model_advance(m, dt, &err);
    if (st != TANK_MODEL_OK) {
        fail_msg("advance: %s: %s", tank_model_strerror(st), err.message);
    }
}

static tank_model_state_t state_of(const tank_model_t *m)
{
    tank_model_state_t s;
    assert_int_equal(tank_model_state(m, &s), TANK_MODEL_OK);
    return s;
}

/* Closed-form steady state for a constant pump flow, no disturbances: tank 2 balance
 * a2 sqrt(H2) = a3 sqrt(H1 - H2) gives H1 = k H2 with k = 1 + (a2/a3)^2, and all of Qp leaves through
 * the outlets: Qp = a1 sqrt(k H2) + a2 sqrt(H2). */
static void closed_form_steady(const tank_model_config_t *c, double qp, double *h1, double *h2)
{
    const double k = 1.0 + (c->a2 / c->a3) * (c->a2 / c->a3);
    const double s = qp / (c->a2 + c->a1 * sqrt(k));
    *h2 = s * s;
    *h1 = k * *h2;
}

static void test_steady_state_constant_pump(void **state)
{
    (void)state;
    const double flows[] = {50.0, 95.64, 130.0};
    for (size_t i = 0; i < sizeof flows / sizeof flows[0]; i++) {
        tank_model_config_t cfg = base_config();
        cfg.qp_init_cm3s = flows[i];
        tank_model_t m;
        init_ok(&m, &cfg);
        assert_int_equal(tank_model_set_inputs(&m, flows[i], 0.0, 0.0, NULL), TANK_MODEL_OK);
        advance_ok(&m, 600.0);
        double h1 = 0.0;
        double h2 = 0.0;
        closed_form_steady(&cfg, flows[i], &h1, &h2);
        const tank_model_state_t s = state_of(&m);
        assert_double_near(s.h1_cm, h1, 1e-5);
        assert_double_near(s.h2_cm, h2, 1e-5);
        assert_false(s.overflow1 || s.overflow2 || s.dry1 || s.dry2);
        tank_model_destroy(&m);
    }
}

static void test_steady_state_helper(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    double h1 = 0.0;
    double qp = 0.0;
    assert_int_equal(tank_analysis_steady_state(&cfg, 9.0, &h1, &qp), TANK_MODEL_OK);
    /* docs/paper.md: H1 = 13.60 cm, Qp = 95.64 cm^3/s = a1 sqrt(13.6) + a2 sqrt(9) = 52.74 + 42.90. */
    assert_double_near(h1, 9.0 * (1.0 + (14.3 / 20.0) * (14.3 / 20.0)), 1e-12);
    assert_double_near(h1, 13.60, 0.005);
    assert_double_near(qp, 95.64, 0.005);
    assert_double_near(qp, 14.3 * sqrt(h1) + 14.3 * 3.0, 1e-9);
    /* Round trip: the closed form of the other direction gives back H2 = 9. */
    double h1b = 0.0;
    double h2b = 0.0;
    closed_form_steady(&cfg, qp, &h1b, &h2b);
    assert_double_near(h2b, 9.0, 1e-9);

    cfg.kind = TANK_MODEL_LINEAR_PAPER;
    assert_int_equal(tank_analysis_steady_state(&cfg, 9.0, &h1, &qp), TANK_MODEL_OK);
    assert_double_near(h1, 13.60, 1e-12);
    assert_double_near(qp, 95.64, 1e-12);
    assert_int_equal(tank_analysis_steady_state(&cfg, 10.0, &h1, &qp), TANK_MODEL_OK);
    assert_double_near(qp, 95.64 + 0.65295 / 0.045, 1e-9);
    assert_double_near(h1, 13.60 + 0.23267 * 0.65295 / 0.045 + 0.6453, 1e-9);

    cfg = base_config();
    assert_int_equal(tank_analysis_steady_state(&cfg, 25.0, &h1, &qp),
                     TANK_MODEL_ERR_UNREACHABLE); /* H1 > rim */
    cfg.qmax_cm3s = 90.0;
    assert_int_equal(tank_analysis_steady_state(&cfg, 9.0, &h1, &qp),
                     TANK_MODEL_ERR_UNREACHABLE); /* Qp > Qmax */
    cfg = base_config();
    cfg.a3 = 0.0;
    assert_int_equal(tank_analysis_steady_state(&cfg, 9.0, &h1, &qp), TANK_MODEL_ERR_UNREACHABLE);
    cfg = base_config();
    assert_int_equal(tank_analysis_steady_state(&cfg, -1.0, &h1, &qp), TANK_MODEL_ERR_CONFIG);
    assert_int_equal(tank_analysis_steady_state(&cfg, 9.0, NULL, &qp), TANK_MODEL_ERR_CONFIG);
}

/* Central finite differences of tank_analysis_rhs at (H1, H2), giving the paper's eq. (21)-(23) constants. */
typedef struct {
    double tau1, tau2, k1, k2, k12, k21;
} paper_constants_t;

static paper_constants_t linearise_by_fd(tank_model_t *m, double h1, double h2)
{
    const double d = 1e-6;
    double jac[2][3];
    for (int j = 0; j < 3; j++) {
        double xp[3] = {h1, h2, 0.0};
        double xm[3] = {h1, h2, 0.0};
        xp[j] += d;
        xm[j] -= d;
        double fp[3];
        double fm[3];
        assert_int_equal(tank_analysis_rhs(m, xp, fp), TANK_MODEL_OK);
        assert_int_equal(tank_analysis_rhs(m, xm, fm), TANK_MODEL_OK);
        jac[0][j] = (fp[0] - fm[0]) / (2.0 * d);
        jac[1][j] = (fp[1] - fm[1]) / (2.0 * d);
    }
    /* An inflow into tank 2 (its disturbance flow) enters as 1/A2, like Qp enters tank 1 as 1/A1. */
    double base[3];
    double plus[3];
    const double x[3] = {h1, h2, 0.0};
    assert_int_equal(tank_analysis_rhs(m, x, base), TANK_MODEL_OK);
    assert_int_equal(tank_model_set_inputs(m, 0.0, 0.0, 1.0, NULL), TANK_MODEL_OK);
    assert_int_equal(tank_analysis_rhs(m, x, plus), TANK_MODEL_OK);
    assert_int_equal(tank_model_set_inputs(m, 0.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    const double dq2 = plus[1] - base[1];
    paper_constants_t p;
    p.tau1 = -1.0 / jac[0][0];
    p.tau2 = -1.0 / jac[1][1];
    p.k1 = jac[0][2] / -jac[0][0];
    p.k2 = dq2 / -jac[1][1];
    p.k12 = jac[0][1] / -jac[0][0];
    p.k21 = jac[1][0] / -jac[1][1];
    return p;
}

static void test_linearisation_matches_paper(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    tank_model_t m;
    init_ok(&m, &cfg);
    const paper_constants_t p = linearise_by_fd(&m, 22.0, 9.0);
    /* Eq. (21)-(23) with a1 in tank 1: c1 = a1/(2 sqrt H1), c2 = a2/(2 sqrt H2), c3 = a3/(2 sqrt(H1-H2)). */
    const double c1 = 14.3 / (2.0 * sqrt(22.0));
    const double c2 = 14.3 / (2.0 * sqrt(9.0));
    const double c3 = 20.0 / (2.0 * sqrt(13.0));
    assert_double_near(p.tau1, 32.0 / (c1 + c3), 1e-6);
    assert_double_near(p.tau2, 32.0 / (c2 + c3), 1e-6);
    assert_double_near(p.k1, 1.0 / (c1 + c3), 1e-8);
    assert_double_near(p.k2, 1.0 / (c2 + c3), 1e-8);
    assert_double_near(p.k12, c3 / (c1 + c3), 1e-8);
    assert_double_near(p.k21, c3 / (c2 + c3), 1e-8);
    /* The paper's printed values (rounded). */
    assert_double_near(p.tau1, 7.445, 0.001);
    assert_double_near(p.tau2, 6.2, 0.01);
    assert_double_near(p.k1, 0.23267, 0.00001);
    assert_double_near(p.k2, 0.1939, 0.0001);
    assert_double_near(p.k12, 0.6453, 0.0001);
    assert_double_near(p.k21, 0.5378, 0.0001);
    /* Eq. (26) denominator; the paper multiplied its rounded 7.445 * 6.2 = 46.159 (exact: 46.20). */
    assert_double_near(p.tau1 * p.tau2, 46.159, 0.05);
    assert_double_near(p.tau1 + p.tau2, 13.645, 0.01); /* 7.445 + 6.2; exact 13.651 */
    assert_double_near(1.0 - p.k12 * p.k21, 0.65295, 0.0001);
    tank_model_destroy(&m);
}

static void test_analytic_jacobian_matches_fd(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 120.0, -5.0, 3.0, NULL), TANK_MODEL_OK);
    /* Points in the sqrt region, in the regularised region (|x| < h_eps) and with reverse flow. */
    const double points[][3] = {
        {22.0, 9.0, 80.0}, {5.0, 12.0, 10.0}, {4e-4, 2e-4, 0.0}, {3.0, 3.0 + 5e-4, 1.0}};
    for (size_t k = 0; k < sizeof points / sizeof points[0]; k++) {
        double jac[3][3];
        assert_int_equal(tank_analysis_jacobian(&m, points[k], jac), TANK_MODEL_OK);
        for (int j = 0; j < 3; j++) {
            const double d = 1e-8;
            double xp[3] = {points[k][0], points[k][1], points[k][2]};
            double xm[3] = {points[k][0], points[k][1], points[k][2]};
            xp[j] += d;
            xm[j] -= d;
            double fp[3];
            double fm[3];
            assert_int_equal(tank_analysis_rhs(&m, xp, fp), TANK_MODEL_OK);
            assert_int_equal(tank_analysis_rhs(&m, xm, fm), TANK_MODEL_OK);
            for (int i = 0; i < 3; i++) {
                const double fd = (fp[i] - fm[i]) / (2.0 * d);
                assert_double_near(jac[i][j], fd, 1e-5 * fmax(1.0, fabs(fd)));
            }
        }
    }
    double ljac[TANK_LINEAR_N_DYNAMIC][TANK_LINEAR_N_DYNAMIC];
    double lx[TANK_LINEAR_N_DYNAMIC] = {0};
    assert_int_equal(tank_analysis_linear_jacobian(&m, ljac), TANK_MODEL_ERR_KIND);
    assert_int_equal(tank_analysis_linear_rhs(&m, lx, ljac[0]), TANK_MODEL_ERR_KIND);
    tank_model_destroy(&m);
    assert_int_equal(tank_analysis_linear_jacobian(&m, ljac), TANK_MODEL_ERR_NOT_INIT);

    /* Linear plant: its constant Jacobian against central differences of tank_analysis_linear_rhs, with
     * every input non-zero so that the qd1/qd2 paths are exercised. */
    cfg.kind = TANK_MODEL_LINEAR_PAPER;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 120.0, -5.0, 3.0, NULL), TANK_MODEL_OK);
    assert_int_equal(tank_analysis_linear_jacobian(&m, ljac), TANK_MODEL_OK);
    const double lpoint[TANK_LINEAR_N_DYNAMIC] = {80.0, 2.0, -0.3, -7.0, 0.4, 1.5};
    double max_err = 0.0;
    for (int j = 0; j < TANK_LINEAR_N_DYNAMIC; j++) {
        const double d = 1e-4;
        double xp[TANK_LINEAR_N_DYNAMIC];
        double xm[TANK_LINEAR_N_DYNAMIC];
        memcpy(xp, lpoint, sizeof xp);
        memcpy(xm, lpoint, sizeof xm);
        xp[j] += d;
        xm[j] -= d;
        double fp[TANK_LINEAR_N_DYNAMIC];
        double fm[TANK_LINEAR_N_DYNAMIC];
        assert_int_equal(tank_analysis_linear_rhs(&m, xp, fp), TANK_MODEL_OK);
        assert_int_equal(tank_analysis_linear_rhs(&m, xm, fm), TANK_MODEL_OK);
        for (int i = 0; i < TANK_LINEAR_N_DYNAMIC; i++) {
            const double fd = (fp[i] - fm[i]) / (2.0 * d);
            assert_double_near(ljac[i][j], fd, 1e-8 * fmax(1.0, fabs(fd)));
            max_err = fmax(max_err, fabs(ljac[i][j] - fd));
        }
    }
    printf("linear Jacobian vs central differences: max |error| = %.3g\n", max_err);
    tank_model_destroy(&m);
}

static double balance_error(const tank_model_state_t *s)
{
    const double in = s->vol_pumped_cm3 + s->vol_disturbance1_cm3 + s->vol_disturbance2_cm3;
    const double out = s->vol_drained1_cm3 + s->vol_drained2_cm3 + s->vol_spilled1_cm3 + s->vol_spilled2_cm3;
    return in - out - s->vol_stored_change_cm3;
}

static void run_balance(tank_model_integrator_t integrator)
{
    tank_model_config_t cfg = base_config();
    cfg.integrator = integrator;
    cfg.h1_init_cm = 5.0;
    cfg.h2_init_cm = 2.0;
    tank_model_t m;
    init_ok(&m, &cfg);
    /* 2000 s, 0.1 s samples: overflow of both tanks (300 cm^3/s), a draining disturbance that empties
     * tank 2, outlet changes, and a quiet phase. */
    uint32_t lcg = 12345u;
    double spilled_before[2] = {0.0, 0.0};
    for (int k = 0; k < 20000; k++) {
        if (k % 50 == 0) {
            lcg = lcg * 1664525u + 1013904223u;
            const double u = (double)(lcg >> 8) / 16777216.0;
            const int phase = (k / 2500) % 4;
            const double qc = phase == 0 ? 300.0 : 300.0 * u;
            const double qd2 = phase == 2 ? -150.0 * u : 0.0;
            assert_int_equal(tank_model_set_inputs(&m, qc, phase == 3 ? 20.0 * u : 0.0, qd2, NULL),
                             TANK_MODEL_OK);
            assert_int_equal(tank_model_set_coefficients(&m, 14.3, phase == 1 ? 5.0 : 14.3, 20.0, NULL),
                             TANK_MODEL_OK);
        }
        advance_ok(&m, 0.1);
        const tank_model_state_t s = state_of(&m);
        assert_true(s.h1_cm >= 0.0 && s.h1_cm <= 30.0 && s.h2_cm >= 0.0 && s.h2_cm <= 30.0);
        /* Water spilled never comes back: a missed "leave the rim" root would show as a falling spill of
         * cm^3; booking a root's tolerance-sized overshoot moves at most ~1e-7 cm^3. */
        assert_true(s.vol_spilled1_cm3 >= spilled_before[0] - 1e-6);
        assert_true(s.vol_spilled2_cm3 >= spilled_before[1] - 1e-6);
        spilled_before[0] = s.vol_spilled1_cm3;
        spilled_before[1] = s.vol_spilled2_cm3;
    }
    const tank_model_state_t s = state_of(&m);
    tank_model_stats_t st;
    assert_int_equal(tank_model_stats(&m, &st), TANK_MODEL_OK);
    assert_true(s.vol_spilled1_cm3 > 1000.0);
    assert_true(st.overflow_events[0] > 0 && st.dry_events[1] > 0 && st.mode_leave_events > 0);
    const double scale = s.vol_pumped_cm3;
    assert_true(scale > 1e5);
    assert_double_near(balance_error(&s) / scale, 0.0, 1e-6);
    tank_model_destroy(&m);
}

static void test_volume_balance_bdf(void **state)
{
    (void)state;
    run_balance(TANK_MODEL_BDF_NEWTON_DENSE);
}

static void test_volume_balance_adams(void **state)
{
    (void)state;
    run_balance(TANK_MODEL_ADAMS_FIXED_POINT);
}

/* Independent reference: classical RK4 of the unregularised ODE, step 1e-3 s. */
typedef struct {
    double a1, a2, a3, area1, area2, tc, qc, qd1, qd2;
} rk_params_t;

static double ssqrt(double x)
{
    return x >= 0.0 ? sqrt(x) : -sqrt(-x);
}

static void rk_f(const rk_params_t *p, const double x[3], double f[3])
{
    const double q12 = p->a3 * ssqrt(x[0] - x[1]);
    f[0] = (x[2] - p->a1 * sqrt(x[0]) - q12 + p->qd1) / p->area1;
    f[1] = (q12 - p->a2 * sqrt(x[1]) + p->qd2) / p->area2;
    f[2] = (p->qc - x[2]) / p->tc;
}

static void rk4_step(const rk_params_t *p, double x[3], double h)
{
    double k1[3];
    double k2[3];
    double k3[3];
    double k4[3];
    double t[3];
    rk_f(p, x, k1);
    for (int i = 0; i < 3; i++) {
        t[i] = x[i] + 0.5 * h * k1[i];
    }
    rk_f(p, t, k2);
    for (int i = 0; i < 3; i++) {
        t[i] = x[i] + 0.5 * h * k2[i];
    }
    rk_f(p, t, k3);
    for (int i = 0; i < 3; i++) {
        t[i] = x[i] + h * k3[i];
    }
    rk_f(p, t, k4);
    for (int i = 0; i < 3; i++) {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

static void run_rk4_agreement(tank_model_integrator_t integrator)
{
    tank_model_config_t cfg = base_config();
    cfg.integrator = integrator;
    cfg.rtol = 1e-10;
    cfg.atol_cm = 1e-12;
    cfg.h1_init_cm = 12.0;
    cfg.h2_init_cm = 6.0;
    cfg.qp_init_cm3s = 60.0;
    tank_model_t m;
    init_ok(&m, &cfg);
    rk_params_t p = {14.3, 14.3, 20.0, 32.0, 32.0, 1.0, 60.0, 0.0, 0.0};
    double x[3] = {12.0, 6.0, 60.0};
    double max_err = 0.0;
    for (int k = 0; k < 300; k++) { /* 150 s in 0.5 s samples, command changes every 2 s */
        if (k % 4 == 0) {
            p.qc = 90.0 + 40.0 * sin(0.05 * (double)k) + (k % 12 == 0 ? 15.0 : 0.0);
            p.qd1 = k % 40 < 20 ? 0.0 : -8.0;
            p.qd2 = k % 60 < 30 ? 0.0 : 5.0;
            assert_int_equal(tank_model_set_inputs(&m, p.qc, p.qd1, p.qd2, NULL), TANK_MODEL_OK);
        }
        advance_ok(&m, 0.5);
        for (int j = 0; j < 500; j++) {
            rk4_step(&p, x, 1e-3);
        }
        const tank_model_state_t s = state_of(&m);
        assert_true(x[0] > 1.0 && x[1] > 1.0 && x[0] < 29.0 && x[1] < 29.0); /* non-saturating */
        max_err = fmax(max_err, fmax(fabs(s.h1_cm - x[0]), fabs(s.h2_cm - x[1])));
        assert_double_near(s.qp_cm3s, x[2], 1e-5);
    }
    assert_double_near(max_err, 0.0, 1e-5);
    tank_model_stats_t st;
    assert_int_equal(tank_model_stats(&m, &st), TANK_MODEL_OK);
    assert_true(st.steps > 0 && st.rhs_evals > st.steps);
    if (integrator == TANK_MODEL_BDF_NEWTON_DENSE) {
        assert_true(st.jac_evals > 0);
    } else {
        assert_int_equal(st.jac_evals, 0);
    }
    tank_model_destroy(&m);
}

static void test_rk4_agreement_bdf(void **state)
{
    (void)state;
    run_rk4_agreement(TANK_MODEL_BDF_NEWTON_DENSE);
}

static void test_rk4_agreement_adams(void **state)
{
    (void)state;
    run_rk4_agreement(TANK_MODEL_ADAMS_FIXED_POINT);
}

/* Tank 1 with outlets closed (a1 = a3 = 0), so every event time has a closed form. */
static void test_overflow_and_dry_event_times(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.a1 = 0.0;
    cfg.a3 = 0.0;
    cfg.h1_init_cm = 10.0;
    cfg.h2_init_cm = 10.0;
    cfg.qp_init_cm3s = 100.0;
    cfg.rtol = 1e-9; /* event times are only as exact as the solution that crosses the bound */
    cfg.atol_cm = 1e-11;
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 100.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    /* Overflow at (30 - 10) cm * 32 cm^2 / 100 cm^3/s = 6.4 s, spill 100 * (10 - 6.4) = 360 cm^3. */
    advance_ok(&m, 10.0);
    tank_model_state_t s = state_of(&m);
    assert_double_near(s.last_event_t_s, 6.4, 1e-6);
    assert_true(s.overflow1);
    assert_false(s.overflow2);
    assert_double_near(s.h1_cm, 30.0, 1e-9);
    assert_double_near(s.vol_spilled1_cm3, 360.0, 360e-6);
    /* Command off: Qp = 100 exp(-(t - 10)) still spills over the rim, 100 (1 - e^-10) cm^3 in 10 s. */
    assert_int_equal(tank_model_set_inputs(&m, 0.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    advance_ok(&m, 10.0);
    s = state_of(&m);
    assert_true(s.overflow1);
    assert_double_near(s.vol_spilled1_cm3, 360.0 + 100.0 * (1.0 - exp(-10.0)), 1e-4);
    /* A drain of 32 cm^3/s at t = 20 s: the tank leaves the rim at once and, with
     * H1(t) = 30 - (t - 20) + 100/32 (e^-10 - e^-(t-10)), runs dry near t = 50 s (Newton on H1 = 0). */
    assert_int_equal(tank_model_set_inputs(&m, 0.0, -32.0, 0.0, NULL), TANK_MODEL_OK);
    advance_ok(&m, 0.01);
    s = state_of(&m);
    assert_false(s.overflow1);
    assert_double_near(s.last_event_t_s, 20.0, 1e-9);
    double t = 50.0;
    for (int i = 0; i < 30; i++) {
        const double h = 30.0 - (t - 20.0) + 100.0 / 32.0 * (exp(-10.0) - exp(-(t - 10.0)));
        const double dh = -1.0 + 100.0 / 32.0 * exp(-(t - 10.0));
        t -= h / dh;
    }
    advance_ok(&m, 40.0 - 0.01);
    s = state_of(&m);
    assert_double_near(s.last_event_t_s, t, 1e-6);
    assert_true(s.dry1);
    assert_double_near(s.h1_cm, 0.0, 0.0);
    /* Held empty: the drain draws only the inflow (Qp, e^-50 small), not its 32 cm^3/s. */
    const double drawn_before = s.vol_disturbance1_cm3;
    advance_ok(&m, 10.0);
    s = state_of(&m);
    assert_true(s.dry1);
    assert_double_near(s.h1_cm, 0.0, 0.0);
    assert_double_near(s.vol_disturbance1_cm3, drawn_before, 1e-9);
    /* Pump back on at 50 cm^3/s: leaves the empty mode when Qp passes 32 cm^3/s, t = 70 + ln(50/18). */
    assert_int_equal(tank_model_set_inputs(&m, 50.0, -32.0, 0.0, NULL), TANK_MODEL_OK);
    advance_ok(&m, 5.0);
    s = state_of(&m);
    assert_false(s.dry1);
    assert_true(s.h1_cm > 0.0);
    assert_double_near(s.last_event_t_s, 70.0 + log(50.0 / 18.0), 1e-6);
    tank_model_stats_t st;
    assert_int_equal(tank_model_stats(&m, &st), TANK_MODEL_OK);
    assert_int_equal(st.overflow_events[0], 1);
    assert_int_equal(st.dry_events[0], 1);
    assert_int_equal(st.mode_leave_events, 2);
    assert_double_near(balance_error(&s), 0.0, 1e-6);
    tank_model_destroy(&m);
}

static void test_reverse_flow(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.h1_init_cm = 5.0;
    cfg.h2_init_cm = 20.0;
    tank_model_t m;
    init_ok(&m, &cfg);
    tank_model_state_t s = state_of(&m);
    assert_double_near(s.q12_cm3s, -20.0 * sqrt(15.0), 1e-9);
    advance_ok(&m, 0.5);
    s = state_of(&m);
    assert_true(s.h1_cm > 5.0); /* fed from tank 2 although the pump is off */
    assert_true(s.h2_cm < 20.0);
    assert_true(s.q12_cm3s < 0.0);
    /* The levels meet and then both drain; tank 1 never exceeds tank 2 by more than the regularisation. */
    for (int k = 0; k < 200; k++) {
        advance_ok(&m, 0.5);
        s = state_of(&m);
        assert_true(s.h1_cm <= s.h2_cm + 1e-3);
    }
    tank_model_destroy(&m);
}

/* The documented regularised r() of tank_model.h, written again here so the test does not trust the model's.
 */
static double doc_r(double x, double h)
{
    const double ax = fabs(x);
    return ax >= h ? copysign(sqrt(ax), x) : x * (3.0 * h - ax) / (2.0 * h * sqrt(h));
}

/* Telemetry must report the flows the model integrates: q12 = a3*r(H1 - H2) with the regularised r (not
 * the unregularised square root) and the same q1_out, q2_out that tank_analysis_rhs balances. Checked near
 * equal levels (inside the regularisation zone), with a tank below h_eps, and with tank 1 at its rim. */
static void check_flows_match_rhs(const tank_model_t *m, const tank_model_config_t *cfg, double qd1,
                                  double qd2)
{
    const tank_model_state_t s = state_of(m);
    const double he = cfg->h_eps_cm;
    assert_double_near(s.q12_cm3s, cfg->a3 * doc_r(s.h1_cm - s.h2_cm, he), 1e-9);
    assert_double_near(s.q1_out_cm3s, cfg->a1 * doc_r(s.h1_cm, he), 1e-9);
    assert_double_near(s.q2_out_cm3s, cfg->a2 * doc_r(s.h2_cm, he), 1e-9);
    const double x[3] = {s.h1_cm, s.h2_cm, s.qp_cm3s};
    double f[3];
    assert_int_equal(tank_analysis_rhs(m, x, f), TANK_MODEL_OK);
    assert_double_near(cfg->area1_cm2 * f[0], s.qp_cm3s - s.q1_out_cm3s - s.q12_cm3s + qd1, 1e-9);
    assert_double_near(cfg->area2_cm2 * f[1], s.q12_cm3s - s.q2_out_cm3s + qd2, 1e-9);
}

static void test_reported_flows_are_integrated(void **state)
{
    (void)state;
    /* Equal levels: both outlets closed, no pump, the heads meet to within the zone. */
    tank_model_config_t cfg = base_config();
    cfg.a1 = 0.0;
    cfg.a2 = 0.0;
    cfg.h1_init_cm = 10.0005;
    cfg.h2_init_cm = 10.0;
    tank_model_t m;
    init_ok(&m, &cfg);
    for (int k = 0; k < 20; k++) {
        advance_ok(&m, 0.01);
        const tank_model_state_t s = state_of(&m);
        assert_true(fabs(s.h1_cm - s.h2_cm) < cfg.h_eps_cm);
        /* Inside the zone the regularised flow is clearly not the square root's (which would be ~0.45). */
        assert_true(fabs(s.q12_cm3s) < fabs(cfg.a3 * copysign(sqrt(fabs(s.h1_cm - s.h2_cm)), 1.0)));
        check_flows_match_rhs(&m, &cfg, 0.0, 0.0);
    }
    tank_model_destroy(&m);

    /* A tank below h_eps (draining through its outlet only) reports the regularised outflow and dry. */
    cfg = base_config();
    cfg.h1_init_cm = 0.0005;
    init_ok(&m, &cfg);
    advance_ok(&m, 0.01);
    check_flows_match_rhs(&m, &cfg, 0.0, 0.0);
    assert_true(state_of(&m).dry1);
    tank_model_destroy(&m);

    /* Tank 1 held at its rim while spilling, with disturbances in force. */
    cfg = base_config();
    cfg.h1_init_cm = 29.9;
    cfg.h2_init_cm = 5.0;
    cfg.qp_init_cm3s = 300.0;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 300.0, 5.0, -3.0, NULL), TANK_MODEL_OK);
    for (int k = 0; k < 100 && !state_of(&m).overflow1; k++) {
        advance_ok(&m, 0.01);
    }
    assert_true(state_of(&m).overflow1);
    check_flows_match_rhs(&m, &cfg, 5.0, -3.0);
    tank_model_destroy(&m);
}

static void test_runtime_coefficient_change(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.qp_init_cm3s = 60.0;
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 60.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    advance_ok(&m, 600.0);
    double h1 = 0.0;
    double h2 = 0.0;
    closed_form_steady(&cfg, 60.0, &h1, &h2);
    tank_model_state_t s = state_of(&m);
    assert_double_near(s.h2_cm, h2, 1e-5);
    tank_model_stats_t before;
    assert_int_equal(tank_model_stats(&m, &before), TANK_MODEL_OK);
    /* Outlet 2 closed (the paper's load disturbance taken to its limit): tank 2 fills to tank 1's level
     * and all of Qp leaves through outlet 1: H1 = H2 = (Qp / a1)^2. */
    assert_int_equal(tank_model_set_coefficients(&m, 14.3, 0.0, 20.0, NULL), TANK_MODEL_OK);
    /* 1 s advances: with equal levels the interconnection sits in the regularised zone, which is stiff
     * (about -60 1/s), so the default Adams integrator takes small steps there. */
    for (int k = 0; k < 1500; k++) {
        advance_ok(&m, 1.0);
    }
    s = state_of(&m);
    const double h_closed = (60.0 / 14.3) * (60.0 / 14.3);
    assert_double_near(s.h1_cm, h_closed, 1e-4);
    assert_double_near(s.h2_cm, h_closed, 1e-3);
    assert_double_near(s.q2_out_cm3s, 0.0, 0.0);
    tank_model_stats_t after;
    assert_int_equal(tank_model_stats(&m, &after), TANK_MODEL_OK);
    assert_true(after.reinits > before.reinits);
    /* Reopened: back to the first steady state. */
    assert_int_equal(tank_model_set_coefficients(&m, 14.3, 14.3, 20.0, NULL), TANK_MODEL_OK);
    for (int k = 0; k < 900; k++) {
        advance_ok(&m, 1.0);
    }
    s = state_of(&m);
    assert_double_near(s.h2_cm, h2, 1e-5);
    assert_double_near(s.h1_cm, h1, 1e-5);
    tank_model_destroy(&m);
}

/* The pump time constant changed at run time (a drive whose enable is cut coasts faster than its ramp): with
 * qc = 0 the flow decays as qp0 exp(-t / Tc) with the new Tc, on both models; bad values are refused. */
static void test_runtime_pump_tc_change(void **state)
{
    (void)state;
    for (int linear = 0; linear < 2; ++linear) {
        tank_model_config_t cfg = base_config();
        cfg.kind = linear ? TANK_MODEL_LINEAR_PAPER : TANK_MODEL_NONLINEAR;
        cfg.h1_init_cm = 13.6;
        cfg.h2_init_cm = 9.0;
        cfg.qp_init_cm3s = 200.0;
        tank_model_t m;
        init_ok(&m, &cfg);
        assert_int_equal(tank_model_set_inputs(&m, 0.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
        assert_int_equal(tank_model_set_pump_tc(&m, 0.2, NULL), TANK_MODEL_OK);
        advance_ok(&m, 0.2);
        assert_double_near(state_of(&m).qp_cm3s, 200.0 * exp(-1.0), 1e-4);
        assert_int_equal(tank_model_set_pump_tc(&m, 1.0, NULL), TANK_MODEL_OK);
        advance_ok(&m, 1.0);
        assert_double_near(state_of(&m).qp_cm3s, 200.0 * exp(-2.0), 1e-4);
        tank_error_t err;
        assert_int_equal(tank_model_set_pump_tc(&m, 0.0, &err), TANK_MODEL_ERR_INPUT);
        assert_string_equal(err.message, "set_pump_tc: tc = 0: allowed (0, 1e4] s");
        assert_int_equal(tank_model_set_pump_tc(&m, NAN, NULL), TANK_MODEL_ERR_INPUT);
        tank_model_destroy(&m);
    }
}

/* Linear plant: h2(s) = num / ((Tc s + 1)(den2 s^2 + den1 s + den0)) * dQ / s, by partial fractions. */
static void test_linear_step_response(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.kind = TANK_MODEL_LINEAR_PAPER;
    cfg.rtol = 1e-10;
    cfg.atol_cm = 1e-12;
    cfg.h1_init_cm = cfg.linear.h1op_cm;
    cfg.h2_init_cm = cfg.linear.h2op_cm;
    cfg.qp_init_cm3s = cfg.linear.qop_cm3s;
    const tank_model_linear_config_t l = cfg.linear;
    const double dq = 10.0;
    const double disc = sqrt(l.den1_s * l.den1_s - 4.0 * l.den2_s2 * l.den0);
    const double p[3] = {(-l.den1_s + disc) / (2.0 * l.den2_s2), (-l.den1_s - disc) / (2.0 * l.den2_s2),
                         -1.0 / cfg.tc_s};
    const double gain = l.num_cm_s_cm3 / (l.den2_s2 * cfg.tc_s);
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, l.qop_cm3s + dq, 0.0, 0.0, NULL), TANK_MODEL_OK);
    for (int k = 1; k <= 200; k++) {
        advance_ok(&m, 0.5);
        const double t = 0.5 * (double)k;
        double h2 = dq * l.num_cm_s_cm3 / l.den0;
        for (int i = 0; i < 3; i++) {
            double prod = p[i];
            for (int j = 0; j < 3; j++) {
                if (j != i) {
                    prod *= p[i] - p[j];
                }
            }
            h2 += dq * gain / prod * exp(p[i] * t);
        }
        const tank_model_state_t s = state_of(&m);
        assert_double_near(s.h2_cm, l.h2op_cm + h2, 1e-7);
        assert_false(s.overflow1 || s.overflow2 || s.dry1 || s.dry2);
    }
    /* Long run: h1 from eq. (19) at steady state, k1 dq + k12 h2. */
    advance_ok(&m, 400.0);
    const tank_model_state_t s = state_of(&m);
    const double h2_ss = dq * l.num_cm_s_cm3 / l.den0;
    assert_double_near(s.h2_cm, l.h2op_cm + h2_ss, 1e-7);
    assert_double_near(s.h1_cm, l.h1op_cm + l.k1_s_cm2 * dq + l.k12 * h2_ss, 1e-7);
    assert_true(s.vol_pumped_cm3 > (l.qop_cm3s + dq) * 499.0);
    double jac[3][3];
    const double x[3] = {1.0, 1.0, 1.0};
    assert_int_equal(tank_analysis_jacobian(&m, x, jac), TANK_MODEL_ERR_KIND);
    assert_int_equal(tank_analysis_rhs(&m, x, jac[0]), TANK_MODEL_ERR_KIND);
    tank_model_destroy(&m);
}

/* Linear plant at its operating point: the instance with the pump flow already stepped (qp_init) and
 * the one with the same step as qd1 must move identically: qd1 enters tank 1 like the pump flow. */
static void test_linear_qd1_acts_like_pump_flow(void **state)
{
    (void)state;
    const double dq = 10.0;
    tank_model_config_t cfg = base_config();
    cfg.kind = TANK_MODEL_LINEAR_PAPER;
    cfg.rtol = 1e-10;
    cfg.atol_cm = 1e-12;
    cfg.h1_init_cm = cfg.linear.h1op_cm;
    cfg.h2_init_cm = cfg.linear.h2op_cm;
    cfg.qp_init_cm3s = cfg.linear.qop_cm3s + dq;
    tank_model_t pump;
    init_ok(&pump, &cfg);
    cfg.qp_init_cm3s = cfg.linear.qop_cm3s;
    tank_model_t dist;
    init_ok(&dist, &cfg);
    assert_int_equal(tank_model_set_inputs(&dist, cfg.linear.qop_cm3s, dq, 0.0, NULL), TANK_MODEL_OK);
    double max_dh = 0.0;
    for (int k = 1; k <= 400; k++) {
        advance_ok(&pump, 0.5);
        advance_ok(&dist, 0.5);
        const tank_model_state_t sp = state_of(&pump);
        const tank_model_state_t sd = state_of(&dist);
        assert_double_near(sd.h2_cm, sp.h2_cm, 1e-7);
        assert_double_near(sd.h1_cm, sp.h1_cm, 1e-7);
        max_dh = fmax(max_dh, fmax(fabs(sd.h2_cm - sp.h2_cm), fabs(sd.h1_cm - sp.h1_cm)));
        assert_double_near(sd.vol_disturbance1_cm3, dq * 0.5 * (double)k, 1e-6);
        assert_double_near(sd.vol_disturbance2_cm3, 0.0, 0.0);
    }
    /* The step really moved the level (0.69 cm at the paper's DC gain 0.045/0.65295). */
    advance_ok(&dist, 400.0);
    const double h2_ss = dq * cfg.linear.num_cm_s_cm3 / cfg.linear.den0;
    assert_double_near(state_of(&dist).h2_cm, cfg.linear.h2op_cm + h2_ss, 1e-6);
    printf("linear qd1 vs pump step: max |dh| = %.3g cm over 200 s, h2 offset %.9f cm\n", max_dh,
           state_of(&dist).h2_cm - cfg.linear.h2op_cm);
    tank_model_destroy(&pump);
    tank_model_destroy(&dist);
}

/* h2 part of a qd2 step D through G2(s) = K2 (tau1 s + 1) / den(s): w = D * step response of 1/den(s),
 * by partial fractions over den's two real poles; h2 = K2 (tau1 w' + w). */
static double linear_qd2_step_h2(const tank_model_linear_config_t *l, double d, double t)
{
    const double disc = sqrt(l->den1_s * l->den1_s - 4.0 * l->den2_s2 * l->den0);
    const double p[2] = {(-l->den1_s + disc) / (2.0 * l->den2_s2), (-l->den1_s - disc) / (2.0 * l->den2_s2)};
    double w = d / l->den0;
    double wd = 0.0;
    for (int i = 0; i < 2; i++) {
        const double r = d / (l->den2_s2 * (p[i] - p[1 - i])) * exp(p[i] * t);
        w += r / p[i];
        wd += r;
    }
    return l->k2_s_cm2 * (l->tau1_s * wd + w);
}

/* Linear plant, qd2 step: h2 against the analytic response, its DC offset K2 qd2 / den0, h1 against an
 * RK4 of eq. (19) driven by the analytic h2 (dt = 1 ms), and a reset that clears the qd2 states. */
static void test_linear_qd2_step(void **state)
{
    (void)state;
    const double d = -20.0;
    tank_model_config_t cfg = base_config();
    cfg.kind = TANK_MODEL_LINEAR_PAPER;
    cfg.rtol = 1e-10;
    cfg.atol_cm = 1e-12;
    cfg.h1_init_cm = cfg.linear.h1op_cm;
    cfg.h2_init_cm = cfg.linear.h2op_cm;
    cfg.qp_init_cm3s = cfg.linear.qop_cm3s;
    const tank_model_linear_config_t l = cfg.linear;
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, l.qop_cm3s, 0.0, d, NULL), TANK_MODEL_OK);
    double h1_ref = 0.0;
    double t = 0.0;
    const double dt = 1e-3;
    double max_e2 = 0.0;
    double max_e1 = 0.0;
    for (int k = 1; k <= 400; k++) {
        advance_ok(&m, 0.5);
        for (int n = 0; n < 500; n++) {
            const double k1 = (-h1_ref + l.k12 * linear_qd2_step_h2(&l, d, t)) / l.tau1_s;
            const double hm = linear_qd2_step_h2(&l, d, t + 0.5 * dt);
            const double k2 = (-(h1_ref + 0.5 * dt * k1) + l.k12 * hm) / l.tau1_s;
            const double k3 = (-(h1_ref + 0.5 * dt * k2) + l.k12 * hm) / l.tau1_s;
            const double k4 = (-(h1_ref + dt * k3) + l.k12 * linear_qd2_step_h2(&l, d, t + dt)) / l.tau1_s;
            h1_ref += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            t += dt;
        }
        const tank_model_state_t s = state_of(&m);
        const double h2 = linear_qd2_step_h2(&l, d, 0.5 * (double)k);
        assert_double_near(s.h2_cm, l.h2op_cm + h2, 1e-7);
        assert_double_near(s.h1_cm, l.h1op_cm + h1_ref, 1e-7);
        max_e2 = fmax(max_e2, fabs(s.h2_cm - l.h2op_cm - h2));
        max_e1 = fmax(max_e1, fabs(s.h1_cm - l.h1op_cm - h1_ref));
        assert_double_near(s.vol_disturbance2_cm3, d * 0.5 * (double)k, 1e-6);
    }
    advance_ok(&m, 800.0);
    tank_model_state_t s = state_of(&m);
    const double h2_dc = l.k2_s_cm2 * d / l.den0;
    assert_double_near(s.h2_cm - l.h2op_cm, h2_dc, 1e-6);
    assert_double_near(s.h1_cm - l.h1op_cm, l.k12 * h2_dc, 1e-6);
    printf("linear qd2 = %g step: h2 offset %.9f cm (K2 qd2/den0 = %.9f, diff %.3g), max transient error h2 "
           "%.3g "
           "h1 %.3g cm\n",
           d, s.h2_cm - l.h2op_cm, h2_dc, s.h2_cm - l.h2op_cm - h2_dc, max_e2, max_e1);
    /* A reset is a disturbance-free steady state: the held qd2 then starts the same response again. */
    assert_int_equal(tank_model_reset(&m, l.h1op_cm, l.h2op_cm, l.qop_cm3s, NULL), TANK_MODEL_OK);
    s = state_of(&m);
    assert_double_near(s.h2_cm, l.h2op_cm, 1e-12);
    assert_double_near(s.vol_disturbance2_cm3, 0.0, 0.0);
    advance_ok(&m, 5.0);
    assert_double_near(state_of(&m).h2_cm, l.h2op_cm + linear_qd2_step_h2(&l, d, 5.0), 1e-7);
    /* K2 = 0 cuts qd2 off the levels. */
    tank_model_destroy(&m);
    cfg.linear.k2_s_cm2 = 0.0;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, l.qop_cm3s, 0.0, d, NULL), TANK_MODEL_OK);
    advance_ok(&m, 100.0);
    assert_double_near(state_of(&m).h2_cm, l.h2op_cm, 1e-9);
    tank_model_destroy(&m);
}

static void test_linear_adams_matches_bdf(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.kind = TANK_MODEL_LINEAR_PAPER;
    cfg.h1_init_cm = 10.0;
    cfg.h2_init_cm = 5.0;
    tank_model_t a;
    tank_model_t b;
    cfg.integrator = TANK_MODEL_BDF_NEWTON_DENSE; /* uses the analytic linear Jacobian */
    init_ok(&a, &cfg);
    cfg.integrator = TANK_MODEL_ADAMS_FIXED_POINT;
    init_ok(&b, &cfg);
    for (int k = 0; k < 100; k++) {
        const double qc = 50.0 + (double)(k % 7) * 20.0;
        const double qd1 = (double)(k % 5) * 4.0 - 8.0;
        const double qd2 = (double)(k % 3) * -10.0;
        assert_int_equal(tank_model_set_inputs(&a, qc, qd1, qd2, NULL), TANK_MODEL_OK);
        assert_int_equal(tank_model_set_inputs(&b, qc, qd1, qd2, NULL), TANK_MODEL_OK);
        advance_ok(&a, 1.0);
        advance_ok(&b, 1.0);
        assert_double_near(state_of(&a).h2_cm, state_of(&b).h2_cm, 1e-4);
        assert_double_near(state_of(&a).h1_cm, state_of(&b).h1_cm, 1e-4);
    }
    tank_model_destroy(&a);
    tank_model_destroy(&b);
}

typedef struct {
    const char *field;
    void (*mutate)(tank_model_config_t *c);
} bad_config_t;

#define BAD(name, stmt)                                                                                      \
    static void bad_##name(tank_model_config_t *c)                                                           \
    {                                                                                                        \
        stmt;                                                                                                \
    }
BAD(kind, c->kind = (tank_model_kind_t)7)
BAD(integrator, c->integrator = (tank_model_integrator_t)9)
BAD(area1, c->area1_cm2 = 0.0)
BAD(area2, c->area2_cm2 = -3.0)
BAD(a1, c->a1 = -1.0)
BAD(a2, c->a2 = NAN)
BAD(a3, c->a3 = INFINITY)
BAD(tc, c->tc_s = 0.0)
BAD(qmax, c->qmax_cm3s = -300.0)
BAD(rim1, c->rim1_cm = 0.0)
BAD(rim2, c->rim2_cm = NAN)
BAD(heps, c->h_eps_cm = 0.5)
BAD(h1init, c->h1_init_cm = 31.0)
BAD(h2init, c->h2_init_cm = -0.1)
BAD(qpinit, c->qp_init_cm3s = 301.0)
BAD(rtol, c->rtol = 0.5)
BAD(atol, c->atol_cm = 0.0)
BAD(steps, c->max_steps_per_advance = 0)
BAD(events, c->max_events_per_advance = 0)
BAD(h1op, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.h1op_cm = 40.0)
BAD(h2op, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.h2op_cm = -1.0)
BAD(qop, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.qop_cm3s = 400.0)
BAD(num, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.num_cm_s_cm3 = 0.0)
BAD(den2, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.den2_s2 = 0.0)
BAD(den1, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.den1_s = -1.0)
BAD(den0, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.den0 = NAN)
BAD(tau1, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.tau1_s = 0.0)
BAD(k1, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.k1_s_cm2 = -0.1)
BAD(k12, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.k12 = NAN)
BAD(k2, c->kind = TANK_MODEL_LINEAR_PAPER; c->linear.k2_s_cm2 = -0.1)

static void test_bad_config_each_named(void **state)
{
    (void)state;
    const bad_config_t cases[] = {
        {"kind", bad_kind},
        {"integrator", bad_integrator},
        {"area1_cm2", bad_area1},
        {"area2_cm2", bad_area2},
        {"a1 =", bad_a1},
        {"a2 =", bad_a2},
        {"a3 =", bad_a3},
        {"tc_s", bad_tc},
        {"qmax_cm3s", bad_qmax},
        {"rim1_cm", bad_rim1},
        {"rim2_cm", bad_rim2},
        {"h_eps_cm", bad_heps},
        {"h1_init_cm", bad_h1init},
        {"h2_init_cm", bad_h2init},
        {"qp_init_cm3s", bad_qpinit},
        {"rtol", bad_rtol},
        {"atol_cm", bad_atol},
        {"max_steps_per_advance", bad_steps},
        {"max_events_per_advance", bad_events},
        {"linear.h1op_cm", bad_h1op},
        {"linear.h2op_cm", bad_h2op},
        {"linear.qop_cm3s", bad_qop},
        {"linear.num_cm_s_cm3", bad_num},
        {"linear.den2_s2", bad_den2},
        {"linear.den1_s", bad_den1},
        {"linear.den0", bad_den0},
        {"linear.tau1_s", bad_tau1},
        {"linear.k1_s_cm2", bad_k1},
        {"linear.k12", bad_k12},
        {"linear.k2_s_cm2", bad_k2},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        tank_model_config_t cfg = base_config();
        cases[i].mutate(&cfg);
        tank_error_t err;
        assert_int_equal(tank_model_config_check(&cfg, &err), TANK_MODEL_ERR_CONFIG);
        const char *msg = err.message;
        if (strstr(msg, cases[i].field) == NULL || strstr(msg, "allowed") == NULL) {
            fail_msg("message for %s must name it and what is allowed: %s", cases[i].field, msg);
        }
        tank_model_t m;
        assert_int_equal(tank_model_init(&m, &cfg, &err), TANK_MODEL_ERR_CONFIG);
        assert_non_null(strstr(err.message, cases[i].field));
        assert_string_equal(err.file, "");
        assert_int_equal(err.sys_errno, 0);
        assert_int_equal(tank_model_init(&m, &cfg, NULL), TANK_MODEL_ERR_CONFIG); /* no detail wanted */
        tank_model_destroy(&m); /* safe after a failed init */
        assert_int_equal(tank_model_advance(&m, 0.01, &err), TANK_MODEL_ERR_NOT_INIT);
        assert_non_null(strstr(err.message, "not initialised"));
    }
    tank_model_config_t cfg = base_config();
    assert_int_equal(tank_model_config_check(&cfg, NULL), TANK_MODEL_OK);
    assert_int_equal(tank_model_config_check(NULL, NULL), TANK_MODEL_ERR_CONFIG);
    cfg.linear.den2_s2 = 0.0; /* ignored while the nonlinear plant is selected */
    assert_int_equal(tank_model_config_check(&cfg, NULL), TANK_MODEL_OK);
}

static void test_bad_inputs(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    tank_model_t m;
    init_ok(&m, &cfg);
    tank_error_t err;
    assert_int_equal(tank_model_set_inputs(&m, 50.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    assert_int_equal(tank_model_set_inputs(&m, NAN, 0.0, 0.0, &err), TANK_MODEL_ERR_INPUT);
    assert_non_null(strstr(err.message, "finite"));
    assert_int_equal(tank_model_set_inputs(&m, 10.0, INFINITY, 0.0, NULL), TANK_MODEL_ERR_INPUT);
    assert_int_equal(tank_model_set_inputs(&m, 10.0, 0.0, -NAN, NULL), TANK_MODEL_ERR_INPUT);
    assert_double_near(state_of(&m).qc_cm3s, 50.0, 0.0); /* rejected calls changed nothing */
    assert_int_equal(tank_model_set_coefficients(&m, -1.0, 14.3, 20.0, &err), TANK_MODEL_ERR_INPUT);
    assert_string_equal(err.message, "set_coefficients: a1 = -1: allowed [0, 1e4] cm^(5/2)/s");
    assert_int_equal(tank_model_set_coefficients(&m, 14.3, NAN, 20.0, NULL), TANK_MODEL_ERR_INPUT);
    assert_int_equal(tank_model_set_coefficients(&m, 14.3, 14.3, INFINITY, NULL), TANK_MODEL_ERR_INPUT);
    assert_int_equal(tank_model_advance(&m, 0.0, NULL), TANK_MODEL_ERR_INPUT);
    assert_int_equal(tank_model_advance(&m, NAN, NULL), TANK_MODEL_ERR_INPUT);
    assert_int_equal(tank_model_advance(&m, -1.0, &err), TANK_MODEL_ERR_INPUT);
    assert_string_equal(err.message, "advance(dt = -1 s): allowed (0, 1e6] s");
    /* Out-of-range commands are clamped and counted, not rejected. */
    assert_int_equal(tank_model_set_inputs(&m, 1000.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    assert_true(state_of(&m).qc_clamped);
    assert_double_near(state_of(&m).qc_cm3s, 300.0, 0.0);
    assert_int_equal(tank_model_set_inputs(&m, -5.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    assert_double_near(state_of(&m).qc_cm3s, 0.0, 0.0);
    assert_int_equal(tank_model_reset(&m, -1.0, 0.0, 0.0, NULL), TANK_MODEL_ERR_INPUT);
    assert_int_equal(tank_model_reset(&m, 1.0, 31.0, 0.0, &err), TANK_MODEL_ERR_INPUT);
    assert_non_null(strstr(err.message, "reset(h1 = 1, h2 = 31, qp = 0): allowed"));
    assert_int_equal(tank_model_reset(&m, 1.0, 1.0, 500.0, NULL), TANK_MODEL_ERR_INPUT);
    tank_model_stats_t st;
    assert_int_equal(tank_model_stats(&m, &st), TANK_MODEL_OK);
    assert_int_equal(st.input_rejects, 12);
    assert_int_equal(st.qc_clamps, 2);
    tank_model_destroy(&m);
    assert_int_equal(tank_model_set_inputs(&m, 1.0, 0.0, 0.0, &err), TANK_MODEL_ERR_NOT_INIT);
    assert_non_null(strstr(err.message, "set_inputs: TANK_MODEL_ERR_NOT_INIT"));
    assert_int_equal(tank_model_state(&m, &(tank_model_state_t){0}), TANK_MODEL_ERR_NOT_INIT);
}

static void test_solver_failure_faults_and_reset_recovers(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.max_steps_per_advance = 50;
    cfg.h1_init_cm = 10.0;
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 200.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    tank_error_t err;
    assert_int_equal(tank_model_advance(&m, 100.0, &err), TANK_MODEL_ERR_SOLVER);
    assert_non_null(strstr(err.message, "CV_TOO_MUCH_WORK"));
    /* CVODE's own text came through its error handler into the caller's err. */
    assert_non_null(strstr(err.message, "(CVODE CVODE/CVode)"));
    assert_null(m.call_err); /* the instance does not keep the caller's record beyond the call */
    assert_int_equal(tank_model_advance(&m, 100.0, NULL), TANK_MODEL_ERR_FAULTED);
    assert_int_equal(tank_model_advance(&m, 0.01, &err), TANK_MODEL_ERR_FAULTED);
    assert_non_null(strstr(err.message, "advance: TANK_MODEL_ERR_FAULTED"));
    assert_int_equal(tank_model_reset(&m, 3.0, 2.0, 0.0, NULL), TANK_MODEL_OK);
    advance_ok(&m, 0.01);
    const tank_model_state_t s = state_of(&m);
    assert_double_near(s.t_s, 0.01, 1e-15);
    assert_double_near(s.vol_pumped_cm3, 200.0 * 0.01 * 0.01 / 2.0, 1e-4);
    tank_model_destroy(&m);
}

static void test_event_chatter_limit(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.a1 = 0.0;
    cfg.a2 = 0.0;
    cfg.a3 = 0.0;
    cfg.h1_init_cm = 10.0;
    cfg.h2_init_cm = 10.0;
    cfg.qp_init_cm3s = 100.0;
    cfg.max_events_per_advance = 1;
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 100.0, 0.0, 50.0, NULL), TANK_MODEL_OK);
    /* Tank 1 overflows at 6.4 s, tank 2 at 12.8 s: two events in one advance. */
    tank_error_t err;
    assert_int_equal(tank_model_advance(&m, 20.0, &err), TANK_MODEL_ERR_EVENTS);
    assert_non_null(strstr(err.message, "max_events_per_advance"));
    assert_int_equal(tank_model_advance(&m, 1.0, NULL), TANK_MODEL_ERR_FAULTED);
    tank_model_destroy(&m);
}

static void test_strerror_names_every_status(void **state)
{
    (void)state;
    for (int s = TANK_MODEL_OK; s <= TANK_MODEL_ERR_UNREACHABLE; s++) {
        const char *text = tank_model_strerror((tank_model_status_t)s);
        assert_non_null(strstr(text, "TANK_MODEL_"));
    }
    assert_non_null(strstr(tank_model_strerror((tank_model_status_t)99), "unknown"));
    assert_non_null(strstr(tank_model_strerror(TANK_MODEL_ERR_SOLVER), "CVODE"));
}

static void test_starting_full_and_sample_boundaries_exact(void **state)
{
    (void)state;
    tank_model_config_t cfg = base_config();
    cfg.h1_init_cm = 30.0;
    cfg.h2_init_cm = 29.0;
    cfg.qp_init_cm3s = 300.0;
    tank_model_t m;
    init_ok(&m, &cfg);
    assert_int_equal(tank_model_set_inputs(&m, 300.0, 0.0, 0.0, NULL), TANK_MODEL_OK);
    for (int k = 0; k < 1000; k++) {
        advance_ok(&m, 0.01);
    }
    const tank_model_state_t s = state_of(&m);
    assert_double_near(s.t_s, 10.0, 1e-9);
    assert_true(s.overflow1);
    assert_double_near(s.h1_cm, 30.0, 0.0);
    assert_true(s.vol_spilled1_cm3 > 0.0);
    assert_double_near(balance_error(&s) / s.vol_pumped_cm3, 0.0, 1e-9);
    tank_model_destroy(&m);
}

static void test_no_allocation_after_init(void **state)
{
    (void)state;
    if (!TEST_COUNTS_ALLOCATIONS) {
        skip();
    }
#if TEST_COUNTS_ALLOCATIONS
    for (int variant = 0; variant < 4; variant++) {
        tank_model_config_t cfg = base_config();
        cfg.integrator = variant % 2 == 0 ? TANK_MODEL_BDF_NEWTON_DENSE : TANK_MODEL_ADAMS_FIXED_POINT;
        cfg.kind = variant < 2 ? TANK_MODEL_NONLINEAR : TANK_MODEL_LINEAR_PAPER;
        cfg.h1_init_cm = 10.0;
        cfg.h2_init_cm = 5.0;
        tank_model_t m;
        init_ok(&m, &cfg);
        const long before = alloc_count;
        /* 200 s at 10 ms: command changes every sample, overflow, a drain that empties tank 2,
         * coefficient changes, state and stats reads: the control loop's whole use of the API. */
        for (int k = 0; k < 20000; k++) {
            const bool filling = k < 6000; /* 60 s at full pump: tank 1 overflows */
            const double qc = (filling ? 300.0 : 0.0) + 1e-3 * (double)(k % 2);
            const double qd2 = filling ? 0.0 : -60.0; /* then a drain empties tank 2 */
            tank_error_t err;
            const tank_model_status_t st = tank_model_set_inputs(&m, qc, 0.0, qd2, &err);
            const tank_model_status_t sc =
                tank_model_set_coefficients(&m, 14.3, (k / 7000) % 2 ? 5.0 : 14.3, 20.0, &err);
            const tank_model_status_t sa = tank_model_advance(&m, 0.01, &err);
            tank_model_state_t s;
            tank_model_stats_t stats;
            if (st != TANK_MODEL_OK || sc != TANK_MODEL_OK || sa != TANK_MODEL_OK ||
                tank_model_state(&m, &s) != TANK_MODEL_OK || tank_model_stats(&m, &stats) != TANK_MODEL_OK) {
                fail_msg("variant %d sample %d: %s", variant, k, err.message);
            }
        }
        const long after = alloc_count;
        tank_model_stats_t stats;
        assert_int_equal(tank_model_stats(&m, &stats), TANK_MODEL_OK);
        if (variant < 2) {
            assert_true(stats.overflow_events[0] > 0 && stats.dry_events[1] > 0);
        }
        assert_int_equal(after - before, 0);
        tank_model_destroy(&m);
    }
#endif
}

/* Allocation failures at init: each allocation of the SUNDIALS constructors that report failure by
 * returning NULL (N_VNew_Serial for y and abstol, CVodeCreate) is failed in turn; init must return
 * ERR_ALLOC naming the constructor, free what it had, and the instance must stay unusable. SUNDIALS
 * 6.4.1 itself dereferences NULL when an allocation inside SUNContext_Create (SUNLogger_Create) or
 * CVodeInit (N_VClone) fails, so the injection starts after the context and stops at CVodeCreate. */
static void test_init_allocation_failures(void **state)
{
    (void)state;
    if (!TEST_COUNTS_ALLOCATIONS) {
        skip();
    }
#if TEST_COUNTS_ALLOCATIONS
    SUNContext ctx = NULL;
    const long before_ctx = alloc_count;
#if SUNDIALS_VERSION_MAJOR >= 7
    assert_int_equal(SUNContext_Create(SUN_COMM_NULL, &ctx), 0);
#else
    assert_int_equal(SUNContext_Create(NULL, &ctx), 0);
#endif
    const long ctx_allocs = alloc_count - before_ctx;
    assert_int_equal(SUNContext_Free(&ctx), 0);
    const char *expected[] = {"N_VNew_Serial(y)", "N_VNew_Serial(abstol)", "CVodeCreate"};
    unsigned seen = 0;
    tank_model_config_t cfg = base_config();
    for (long n = ctx_allocs + 1; n < ctx_allocs + 100; n++) {
        tank_model_t m;
        alloc_fail_at = alloc_count + n;
        tank_error_t err;
        const tank_model_status_t st = tank_model_init(&m, &cfg, &err);
        alloc_fail_at = -1;
        const char *msg = err.message;
        assert_int_equal(st, TANK_MODEL_ERR_ALLOC);
        assert_non_null(strstr(msg, "out of memory"));
        for (unsigned e = 0; e < 3; e++) {
            seen |= strstr(msg, expected[e]) != NULL ? 1u << e : 0u;
        }
        assert_int_equal(tank_model_advance(&m, 0.1, NULL), TANK_MODEL_ERR_NOT_INIT);
        tank_model_destroy(&m);
        if (strstr(msg, "CVodeCreate") != NULL) {
            break;
        }
    }
    assert_int_equal(seen, 7u);
    tank_model_t m;
    init_ok(&m, &cfg); /* and without injected failures all is well */
    advance_ok(&m, 0.1);
    tank_model_destroy(&m);
#endif
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_steady_state_constant_pump),
        cmocka_unit_test(test_runtime_pump_tc_change),
        cmocka_unit_test(test_steady_state_helper),
        cmocka_unit_test(test_linearisation_matches_paper),
        cmocka_unit_test(test_analytic_jacobian_matches_fd),
        cmocka_unit_test(test_volume_balance_bdf),
        cmocka_unit_test(test_volume_balance_adams),
        cmocka_unit_test(test_rk4_agreement_bdf),
        cmocka_unit_test(test_rk4_agreement_adams),
        cmocka_unit_test(test_overflow_and_dry_event_times),
        cmocka_unit_test(test_reverse_flow),
        cmocka_unit_test(test_reported_flows_are_integrated),
        cmocka_unit_test(test_runtime_coefficient_change),
        cmocka_unit_test(test_linear_step_response),
        cmocka_unit_test(test_linear_qd1_acts_like_pump_flow),
        cmocka_unit_test(test_linear_qd2_step),
        cmocka_unit_test(test_linear_adams_matches_bdf),
        cmocka_unit_test(test_bad_config_each_named),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_solver_failure_faults_and_reset_recovers),
        cmocka_unit_test(test_event_chatter_limit),
        cmocka_unit_test(test_strerror_names_every_status),
        cmocka_unit_test(test_starting_full_and_sample_boundaries_exact),
        cmocka_unit_test(test_no_allocation_after_init),
        cmocka_unit_test(test_init_allocation_failures),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
