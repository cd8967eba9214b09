/* The analytic linearisation of the nonlinear plant (tank_linearize.h; derivation in docs/paper.md
 * sections 3-4 and docs/plant_model.md). */
#include "tank_linearize.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "tank_nonlinear.h"

const char *tank_linearize_strerror(tank_linearize_status_t status)
{
    switch (status) {
    case TANK_LINEARIZE_OK:
        return "ok";
    case TANK_LINEARIZE_ERR_NULL:
        return "NULL configuration or output";
    case TANK_LINEARIZE_ERR_CONFIG:
        return "the model configuration is invalid";
    case TANK_LINEARIZE_ERR_H2:
        return "H2 must be finite and in (0, rim2] cm";
    case TANK_LINEARIZE_ERR_UNREACHABLE:
        return "no steady state at that H2 (tank-1 rim, pump limit or a3 = 0)";
    }
    return "unknown tank_linearize status";
}

double tank_linearize_dc_gain(const tank_linearize_tf_t *tf)
{
    return tf->num[tf->num_degree] / tf->den[tf->den_degree];
}

/* The steady state of tank_linearize.h, or the limit it breaks. */
static tank_linearize_status_t steady_state(const tank_model_config_t *cfg, double h2, double *h1, double *qp,
                                            tank_error_t *err)
{
    if (!isfinite(h2) || h2 <= 0.0 || h2 > cfg->rim2_cm) {
        tank_error_set(err, "H2 = %g cm: must be in (0, %g] cm (0 < H2 <= the tank-2 rim model.rim2)", h2,
                       cfg->rim2_cm);
        return TANK_LINEARIZE_ERR_H2;
    }
    if (!(cfg->a3 > 0.0)) {
        tank_error_set(err,
                       "H2 = %g cm: no steady state with model.a3 = %g (tank 2 gets no inflow; needs a3 > 0)",
                       h2, cfg->a3);
        return TANK_LINEARIZE_ERR_UNREACHABLE;
    }
    const double ratio = cfg->a2 / cfg->a3;
    *h1 = h2 * (1.0 + ratio * ratio);
    if (*h1 > cfg->rim1_cm) {
        tank_error_set(
            err,
            "H2 = %g cm needs H1 = H2 (1 + (a2/a3)^2) = %.4g cm, above the tank-1 rim model.rim1 = %g cm "
            "(highest H2 = %.4g cm)",
            h2, *h1, cfg->rim1_cm, cfg->rim1_cm / (1.0 + ratio * ratio));
        return TANK_LINEARIZE_ERR_UNREACHABLE;
    }
    *qp = cfg->a1 * sqrt(*h1) + cfg->a2 * sqrt(h2);
    if (*qp > cfg->qmax_cm3s) {
        tank_error_set(
            err,
            "H2 = %g cm needs a pump flow Qp = a1 sqrt(H1) + a2 sqrt(H2) = %.4g cm^3/s, above the pump "
            "limit model.qmax = %g cm^3/s",
            h2, *qp, cfg->qmax_cm3s);
        return TANK_LINEARIZE_ERR_UNREACHABLE;
    }
    return TANK_LINEARIZE_OK;
}

static tank_linearize_tf_t tf_make(int num_degree, const double *num, int den_degree, const double *den)
{
    tank_linearize_tf_t tf;
    memset(&tf, 0, sizeof(tf));
    tf.num_degree = num_degree;
    tf.den_degree = den_degree;
    for (int i = 0; i <= num_degree; i++) {
        tf.num[i] = num[i];
    }
    for (int i = 0; i <= den_degree; i++) {
        tf.den[i] = den[i];
    }
    return tf;
}

tank_linearize_status_t tank_linearize(const tank_model_config_t *cfg, double h2_cm,
                                       tank_linearization_t *out, tank_error_t *err)
{
    if (cfg == NULL || out == NULL) {
        tank_error_set(err, "tank_linearize: %s", tank_linearize_strerror(TANK_LINEARIZE_ERR_NULL));
        return TANK_LINEARIZE_ERR_NULL;
    }
    if (tank_model_config_check(cfg, err) != TANK_MODEL_OK) {
        return TANK_LINEARIZE_ERR_CONFIG;
    }
    double h1_cm = 0.0;
    double qp_cm3s = 0.0;
    const tank_linearize_status_t st = steady_state(cfg, h2_cm, &h1_cm, &qp_cm3s, err);
    if (st != TANK_LINEARIZE_OK) {
        return st;
    }
    tank_linearization_t lin;
    memset(&lin, 0, sizeof(lin));
    lin.h1_cm = h1_cm;
    lin.h2_cm = h2_cm;
    lin.qp_cm3s = qp_cm3s;
    const double he = cfg->h_eps_cm;
    const double g1 = cfg->a1 * tank_nonlinear_rsqrt_slope(h1_cm, he);
    const double g2 = cfg->a2 * tank_nonlinear_rsqrt_slope(h2_cm, he);
    const double g3 = cfg->a3 * tank_nonlinear_rsqrt_slope(h1_cm - h2_cm, he);
    const double area1 = cfg->area1_cm2;
    const double area2 = cfg->area2_cm2;
    const double inv_tc = 1.0 / cfg->tc_s;

    const double a11 = -(g1 + g3) / area1;
    const double a12 = g3 / area1;
    const double a21 = g3 / area2;
    const double a22 = -(g2 + g3) / area2;
    lin.a[0][0] = a11;
    lin.a[0][1] = a12;
    lin.a[0][2] = 1.0 / area1;
    lin.a[1][0] = a21;
    lin.a[1][1] = a22;
    lin.a[2][2] = -inv_tc;
    lin.b[0][1] = 1.0 / area1;
    lin.b[1][2] = 1.0 / area2;
    lin.b[2][0] = inv_tc;
    lin.c[0][0] = 1.0;
    lin.c[1][1] = 1.0;

    /* The two tanks: det(sI - A_tanks) = s^2 + p1 s + p0; the pump lag multiplies it by (s + 1/Tc). */
    const double p1 = -(a11 + a22);
    const double p0 = a11 * a22 - a12 * a21;
    const double tanks[3] = {1.0, p1, p0};
    const double lagged[4] = {1.0, p1 + inv_tc, p0 + p1 * inv_tc, p0 * inv_tc};
    const double k_h2 = a21 / area1; /* qp -> h2 through tank 1 then the opening */
    const double num_cmd_h2[1] = {k_h2 * inv_tc};
    const double num_cmd_h1[2] = {inv_tc / area1, -a22 * inv_tc / area1};
    const double num_qd2_h2[2] = {1.0 / area2, -a11 / area2};
    const double num_qp_h2[1] = {k_h2};
    lin.q_cmd_h2 = tf_make(0, num_cmd_h2, 3, lagged);
    lin.q_cmd_h1 = tf_make(1, num_cmd_h1, 3, lagged);
    lin.qd2_h2 = tf_make(1, num_qd2_h2, 2, tanks);
    lin.qp_h2 = tf_make(0, num_qp_h2, 2, tanks);

    /* Real roots: the discriminant (a11 - a22)^2 + 4 a12 a21 is >= 0 because a12, a21 >= 0. The
     * cancellation-free form keeps the slow root accurate. */
    const double disc = sqrt((a11 - a22) * (a11 - a22) + 4.0 * a12 * a21);
    const double fast = -0.5 * (p1 + disc);
    const double slow = fast < 0.0 ? p0 / fast : 0.0;
    double poles[3] = {slow, fast, -inv_tc};
    /* Slowest (smallest magnitude) first: three values, insertion sort. */
    for (int i = 1; i < 3; i++) {
        for (int j = i; j > 0 && fabs(poles[j]) < fabs(poles[j - 1]); j--) {
            const double t = poles[j];
            poles[j] = poles[j - 1];
            poles[j - 1] = t;
        }
    }
    for (int i = 0; i < 3; i++) {
        lin.poles[i] = poles[i];
    }

    lin.paper.tau1_s = area1 / (g1 + g3);
    lin.paper.tau2_s = area2 / (g2 + g3);
    lin.paper.k1_s_cm2 = 1.0 / (g1 + g3);
    lin.paper.k2_s_cm2 = 1.0 / (g2 + g3);
    lin.paper.k12 = g3 / (g1 + g3);
    lin.paper.k21 = g3 / (g2 + g3);
    *out = lin;
    return TANK_LINEARIZE_OK;
}
