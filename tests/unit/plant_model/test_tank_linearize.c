/* Unit tests of tank_linearize: the analytic A, B against central differences of the model's own
 * right-hand side, the transfer functions against C (sI - A)^-1 B, the paper's point (docs/paper.md
 * section 4) and the refused operating points. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "tank_analysis.h"
#include "tank_linearize.h"
#include "test_util.h"

static tank_model_config_t paper_config(void)
{
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    return cfg;
}

static tank_linearization_t linearize_ok(const tank_model_config_t *cfg, double h2)
{
    tank_linearization_t lin;
    tank_error_t err;
    const tank_linearize_status_t st = tank_linearize(cfg, h2, &lin, &err);
    if (st != TANK_LINEARIZE_OK) {
        fail_msg("tank_linearize(%g): %s: %s", h2, tank_linearize_strerror(st), err.message);
    }
    return lin;
}

static double poly_at(const double *c, int degree, double s)
{
    double v = 0.0;
    for (int i = 0; i <= degree; i++) {
        v = v * s + c[i];
    }
    return v;
}

static double tf_at(const tank_linearize_tf_t *tf, double s)
{
    return poly_at(tf->num, tf->num_degree, s) / poly_at(tf->den, tf->den_degree, s);
}

/* x = M^-1 v for a 3x3 M by Cramer's rule (well conditioned here). */
static void solve3(double m[3][3], const double v[3], double x[3])
{
    const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                       m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                       m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    for (int k = 0; k < 3; k++) {
        double mk[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                mk[i][j] = j == k ? v[i] : m[i][j];
            }
        }
        x[k] = (mk[0][0] * (mk[1][1] * mk[2][2] - mk[1][2] * mk[2][1]) -
                mk[0][1] * (mk[1][0] * mk[2][2] - mk[1][2] * mk[2][0]) +
                mk[0][2] * (mk[1][0] * mk[2][1] - mk[1][1] * mk[2][0])) /
               det;
    }
}

/* Output `out` of the state-space model for input `in` at a real s: C (sI - A)^-1 B. */
static double ss_at(const tank_linearization_t *lin, int out, int in, double s)
{
    double m[3][3];
    double v[3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            m[i][j] = (i == j ? s : 0.0) - lin->a[i][j];
        }
        v[i] = lin->b[i][in];
    }
    double x[3];
    solve3(m, v, x);
    return lin->c[out][0] * x[0] + lin->c[out][1] * x[1] + lin->c[out][2] * x[2];
}

static void test_jacobian_matches_model_rhs(void **state)
{
    (void)state;
    tank_model_config_t cfg = paper_config();
    const double h2s[] = {0.2, 5.0, 9.0, 15.0, 19.5};
    for (size_t k = 0; k < sizeof h2s / sizeof h2s[0]; k++) {
        const tank_linearization_t lin = linearize_ok(&cfg, h2s[k]);
        tank_model_t m;
        assert_int_equal(tank_model_init(&m, &cfg, NULL), TANK_MODEL_OK);
        const double x0[3] = {lin.h1_cm, lin.h2_cm, lin.qp_cm3s};
        const double u0[3] = {lin.qp_cm3s, 0.0, 0.0};
        assert_int_equal(tank_model_set_inputs(&m, u0[0], u0[1], u0[2], NULL), TANK_MODEL_OK);
        /* The point is a steady state of the model: f(x0, u0) = 0. */
        double f0[3];
        assert_int_equal(tank_analysis_rhs(&m, x0, f0), TANK_MODEL_OK);
        for (int i = 0; i < 3; i++) {
            assert_double_near(f0[i], 0.0, 1e-12);
        }
        const double d = 1e-6;
        for (int j = 0; j < 3; j++) {
            double xp[3] = {x0[0], x0[1], x0[2]};
            double xm[3] = {x0[0], x0[1], x0[2]};
            xp[j] += d;
            xm[j] -= d;
            double fp[3];
            double fm[3];
            assert_int_equal(tank_analysis_rhs(&m, xp, fp), TANK_MODEL_OK);
            assert_int_equal(tank_analysis_rhs(&m, xm, fm), TANK_MODEL_OK);
            for (int i = 0; i < 3; i++) {
                const double fd = (fp[i] - fm[i]) / (2.0 * d);
                assert_double_near(lin.a[i][j], fd, 1e-7 * fmax(1.0, fabs(fd)));
            }
        }
        /* B: the RHS is affine in the inputs, so a one-sided difference of 1 cm^3/s is exact. */
        for (int j = 0; j < 3; j++) {
            double u[3] = {u0[0], u0[1], u0[2]};
            u[j] += 1.0;
            assert_int_equal(tank_model_set_inputs(&m, u[0], u[1], u[2], NULL), TANK_MODEL_OK);
            double f1[3];
            assert_int_equal(tank_analysis_rhs(&m, x0, f1), TANK_MODEL_OK);
            for (int i = 0; i < 3; i++) {
                assert_double_near(lin.b[i][j], f1[i] - f0[i], 1e-12);
            }
        }
        tank_model_destroy(&m);
        /* The transfer functions are the state-space model's, at points on both sides of the poles. */
        const double ss[] = {0.0, 0.05, 0.7, 3.0};
        for (size_t q = 0; q < sizeof ss / sizeof ss[0]; q++) {
            const double s = ss[q];
            assert_double_near(tf_at(&lin.q_cmd_h2, s), ss_at(&lin, 1, 0, s),
                               1e-9 * fabs(ss_at(&lin, 1, 0, s)));
            assert_double_near(tf_at(&lin.q_cmd_h1, s), ss_at(&lin, 0, 0, s),
                               1e-9 * fabs(ss_at(&lin, 0, 0, s)));
            assert_double_near(tf_at(&lin.qd2_h2, s), ss_at(&lin, 1, 2, s),
                               1e-9 * fabs(ss_at(&lin, 1, 2, s)));
            assert_double_near(tf_at(&lin.qp_h2, s) / (s * cfg.tc_s + 1.0), ss_at(&lin, 1, 0, s),
                               1e-9 * fabs(ss_at(&lin, 1, 0, s)));
        }
        /* The poles are the roots of the lagged denominator, slowest first. */
        for (int i = 0; i < 3; i++) {
            assert_double_near(poly_at(lin.q_cmd_h2.den, 3, lin.poles[i]), 0.0, 1e-12);
            assert_true(lin.poles[i] < 0.0);
        }
        assert_true(fabs(lin.poles[0]) <= fabs(lin.poles[1]) && fabs(lin.poles[1]) <= fabs(lin.poles[2]));
    }
}

/* docs/paper.md section 4: the corrected model at its real operating point H2 = 9 cm. */
static void test_paper_operating_point(void **state)
{
    (void)state;
    const tank_model_config_t cfg = paper_config();
    const tank_linearization_t lin = linearize_ok(&cfg, 9.0);
    assert_double_near(lin.h1_cm, 13.601, 0.001);
    assert_double_near(lin.qp_cm3s, 95.64, 0.01);
    assert_int_equal(lin.q_cmd_h2.den_degree, 3);
    assert_double_near(lin.q_cmd_h2.den[0], 1.0, 0.0);
    assert_double_near(lin.q_cmd_h2.den[1], 1.426, 0.0005);
    assert_double_near(lin.q_cmd_h2.den[2], 0.4506, 0.00005);
    assert_double_near(lin.q_cmd_h2.den[3], 0.02419, 0.000005);
    assert_int_equal(lin.q_cmd_h2.num_degree, 0);
    assert_double_near(lin.q_cmd_h2.num[0], 0.004553, 0.0000005);
    assert_double_near(tank_linearize_dc_gain(&lin.q_cmd_h2), 0.1882, 0.00005);
    /* The tank modes 14.8 s and 2.8 s and the 1 s pump. */
    assert_double_near(-1.0 / lin.poles[0], 14.8, 0.05);
    assert_double_near(-1.0 / lin.poles[1], 2.8, 0.05);
    assert_double_near(-1.0 / lin.poles[2], 1.0, 1e-12);
    assert_double_near(lin.paper.tau1_s, 4.85, 0.005);
    assert_double_near(lin.paper.tau2_s, 4.54, 0.005);
    assert_double_near(lin.paper.k12, 0.706, 0.0005);
    assert_double_near(lin.paper.k21, 0.662, 0.0005);
    /* The same gain from the paper's constants: K1 K21 / (1 - K12 K21). */
    assert_double_near(tank_linearize_dc_gain(&lin.q_cmd_h2),
                       lin.paper.k1_s_cm2 * lin.paper.k21 / (1.0 - lin.paper.k12 * lin.paper.k21), 1e-12);
    /* A disturbance into tank 2 sees K2 (tau1 s + 1) / ((tau1 s + 1)(tau2 s + 1) - K12 K21): at DC
     * K2 / (1 - K12 K21). */
    assert_double_near(tank_linearize_dc_gain(&lin.qd2_h2),
                       lin.paper.k2_s_cm2 / (1.0 - lin.paper.k12 * lin.paper.k21), 1e-12);
}

static void expect_refused(const tank_model_config_t *cfg, double h2, tank_linearize_status_t want,
                           const char *needle)
{
    tank_linearization_t lin;
    memset(&lin, 0x5a, sizeof(lin));
    const tank_linearization_t before = lin;
    tank_error_t err;
    tank_error_clear(&err);
    assert_int_equal(tank_linearize(cfg, h2, &lin, &err), want);
    if (strstr(err.message, needle) == NULL) {
        fail_msg("H2 = %g: message '%s' does not name '%s'", h2, err.message, needle);
    }
    assert_memory_equal(&lin, &before, sizeof(lin));
}

static void test_refused_points(void **state)
{
    (void)state;
    tank_model_config_t cfg = paper_config();
    expect_refused(&cfg, 0.0, TANK_LINEARIZE_ERR_H2, "(0, 30]");
    expect_refused(&cfg, -2.0, TANK_LINEARIZE_ERR_H2, "rim2");
    expect_refused(&cfg, 31.0, TANK_LINEARIZE_ERR_H2, "rim2");
    expect_refused(&cfg, NAN, TANK_LINEARIZE_ERR_H2, "rim2");
    /* H1 = 1.511 H2 reaches the 30 cm rim at H2 = 19.85 cm. */
    expect_refused(&cfg, 20.0, TANK_LINEARIZE_ERR_UNREACHABLE, "model.rim1 = 30 cm (highest H2 = 19.85 cm)");
    (void)linearize_ok(&cfg, 19.8);
    cfg.qmax_cm3s = 90.0;
    expect_refused(&cfg, 9.0, TANK_LINEARIZE_ERR_UNREACHABLE,
                   "95.64 cm^3/s, above the pump limit model.qmax");
    cfg = paper_config();
    cfg.a3 = 0.0;
    expect_refused(&cfg, 9.0, TANK_LINEARIZE_ERR_UNREACHABLE, "a3");
    cfg = paper_config();
    cfg.area1_cm2 = -1.0;
    tank_linearization_t lin;
    assert_int_equal(tank_linearize(&cfg, 9.0, &lin, NULL), TANK_LINEARIZE_ERR_CONFIG);
    assert_int_equal(tank_linearize(NULL, 9.0, &lin, NULL), TANK_LINEARIZE_ERR_NULL);
    assert_int_equal(tank_linearize(&cfg, 9.0, NULL, NULL), TANK_LINEARIZE_ERR_NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_jacobian_matches_model_rhs),
        cmocka_unit_test(test_paper_operating_point),
        cmocka_unit_test(test_refused_points),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
