/*
 * loop_design: the linear-design figures the controller-design tests need, from the real plant model:
 * the analytic linearisation of the nonlinear rig (the model library's tank_linearize, as
 * `tank-plant linearize` reports it) at the steady state of an H2, its frequency response, the SOPDT
 * approximation by Skogestad's half rule, SIMC PID gains from it, and the peak sensitivity Ms of a PID loop
 * on the linearised plant. Test support only; no allocation, no global state.
 */
#ifndef LOOP_DESIGN_H
#define LOOP_DESIGN_H

#include <complex.h>

#include "pid.h"

/* The rig linearised at the steady state of H2: states x = {H1 cm, H2 cm, Qp cm^3/s}, input the pump
 * command Qc (cm^3/s), output H2. */
typedef struct {
    double h2_cm;
    double a[3][3]; /* dx/dt = A x + B u */
    double b[3];    /* B = (0, 0, 1/Tc) */
    double gain;    /* DC gain H2/Qc, cm per cm^3/s */
    double tau_a_s; /* slow tank mode, s */
    double tau_b_s; /* fast tank mode, s */
    double tc_s;    /* pump lag, s */
} loop_design_plant_t;

/* SOPDT by the half rule: k e^{-theta s}/((tau1 s + 1)(tau2 s + 1)); the pump lag Tc is the third time
 * constant, split half into tau2 and half into theta; the zero-order hold of period h adds h/2 to theta. */
typedef struct {
    double k; /* cm per cm^3/s */
    double tau1_s;
    double tau2_s;
    double theta_s;
} loop_design_sopdt_t;

/* Linearises the nonlinear rig (tank_model defaults, pump lag tc_s) at the steady state of h2_cm. 0 on
 * success, -1 where tank_linearize refuses the point (H2 unreachable or a bad tc_s). */
int loop_design_linearise(double h2_cm, double tc_s, loop_design_plant_t *out);

/* P(j w) = C (j w I - A)^-1 B. */
double complex loop_design_plant_freq(const loop_design_plant_t *p, double w_rad_s);

/* Half rule with sample period h_s. */
loop_design_sopdt_t loop_design_half_rule(const loop_design_plant_t *p, double h_s);

/* SIMC PID (Skogestad 2003) for the SOPDT with closed-loop time constant tau_c_s, cascade form
 * Kc = tau1/(k (tau_c + theta)), tau_I = min(tau1, 4 (tau_c + theta)), tau_D = tau2, converted to the
 * parallel gains of pid.h: Kp = Kc (1 + tau_D/tau_I), Ki = Kc/tau_I, Kd = Kc tau_D. */
pid_gains_t loop_design_simc(const loop_design_sopdt_t *m, double tau_c_s);

/* Peak of |1/(1 + L(jw))| over w in [1e-3, 1e2] rad/s (2000 points per decade... dense log grid), L = C P
 * e^{-j w (h/2 + extra_delay)}, C = Kp + Ki/(j w) + Kd j w/(Tf j w + 1) (the feedback path of the 2DOF PID:
 * setpoint weights do not change it). */
double loop_design_ms(const loop_design_plant_t *p, const pid_gains_t *g, double tf_s, double h_s,
                      double extra_delay_s);

#endif
