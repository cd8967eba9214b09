#include "loop_design.h"

#include <math.h>

#include "tank_linearize.h"
#include "tank_model.h"

int loop_design_linearise(double h2_cm, double tc_s, loop_design_plant_t *out)
{
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    cfg.tc_s = tc_s;
    tank_linearization_t lin;
    if (tank_linearize(&cfg, h2_cm, &lin, NULL) != TANK_LINEARIZE_OK) {
        return -1;
    }
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            out->a[i][j] = lin.a[i][j];
        }
        out->b[i] = lin.b[i][0]; /* the pump command's column */
    }
    out->h2_cm = h2_cm;
    out->tc_s = tc_s;
    out->gain = creal(loop_design_plant_freq(out, 0.0));
    /* Tank modes: eigenvalues of the 2x2 tank block (real and negative for this plant). */
    const double tr = out->a[0][0] + out->a[1][1];
    const double det = out->a[0][0] * out->a[1][1] - out->a[0][1] * out->a[1][0];
    const double disc = sqrt(tr * tr / 4.0 - det);
    const double l_slow = tr / 2.0 + disc;
    const double l_fast = tr / 2.0 - disc;
    out->tau_a_s = -1.0 / l_slow;
    out->tau_b_s = -1.0 / l_fast;
    return 0;
}

double complex loop_design_plant_freq(const loop_design_plant_t *p, double w_rad_s)
{
    /* Solve (j w I - A) x = B by Gaussian elimination with partial pivoting on the 3x3 complex system. */
    double complex m[3][4];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            m[i][j] = CMPLX(0.0, i == j ? w_rad_s : 0.0) - p->a[i][j];
        }
        m[i][3] = p->b[i];
    }
    for (int c = 0; c < 3; c++) {
        int piv = c;
        for (int r = c + 1; r < 3; r++) {
            if (cabs(m[r][c]) > cabs(m[piv][c])) {
                piv = r;
            }
        }
        for (int j = 0; j < 4; j++) {
            const double complex t = m[c][j];
            m[c][j] = m[piv][j];
            m[piv][j] = t;
        }
        for (int r = c + 1; r < 3; r++) {
            const double complex f = m[r][c] / m[c][c];
            for (int j = c; j < 4; j++) {
                m[r][j] -= f * m[c][j];
            }
        }
    }
    double complex x[3] = {0.0, 0.0, 0.0}; /* every entry is set before it is read; cppcheck cannot tell */
    for (int r = 2; r >= 0; r--) {
        double complex s = m[r][3];
        for (int j = r + 1; j < 3; j++) {
            s -= m[r][j] * x[j];
        }
        x[r] = s / m[r][r];
    }
    return x[1];
}

loop_design_sopdt_t loop_design_half_rule(const loop_design_plant_t *p, double h_s)
{
    return (loop_design_sopdt_t){.k = p->gain,
                                 .tau1_s = p->tau_a_s,
                                 .tau2_s = p->tau_b_s + p->tc_s / 2.0,
                                 .theta_s = p->tc_s / 2.0 + h_s / 2.0};
}

pid_gains_t loop_design_simc(const loop_design_sopdt_t *m, double tau_c_s)
{
    const double kc = m->tau1_s / (m->k * (tau_c_s + m->theta_s));
    const double ti = fmin(m->tau1_s, 4.0 * (tau_c_s + m->theta_s));
    const double td = m->tau2_s;
    return (pid_gains_t){.kp = kc * (1.0 + td / ti), .ki = kc / ti, .kd = kc * td};
}

double loop_design_ms(const loop_design_plant_t *p, const pid_gains_t *g, double tf_s, double h_s,
                      double extra_delay_s)
{
    double ms = 0.0;
    const int per_decade = 400;
    for (int i = 0; i <= 5 * per_decade; i++) {
        const double w = 1e-3 * pow(10.0, (double)i / per_decade);
        const double complex jw = CMPLX(0.0, w);
        const double complex c = g->kp + g->ki / jw + g->kd * jw / (tf_s * jw + 1.0);
        const double complex l = c * loop_design_plant_freq(p, w) * cexp(-jw * (h_s / 2.0 + extra_delay_s));
        ms = fmax(ms, 1.0 / cabs(1.0 + l));
    }
    return ms;
}
