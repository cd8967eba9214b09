/*
 * tank_sim: a test fake of the coupled-tank rig for the closed-loop tests (not a product model: the plant
 * emulator has its own CVODE model). Fixed-step RK4 with a zero-order hold on the pump command.
 *
 * Nonlinear (corrected paper eq. (6)-(7), see docs/paper.md), levels in cm, flows in cm^3/s:
 *   A1 dH1/dt = Qp - a1 sqrt(H1) - Q12 + Qd1
 *   A2 dH2/dt = Q12 - a2 sqrt(H2) + Qd2,       Q12 = a3 sign(H1 - H2) sqrt(|H1 - H2|)
 *   Tc dQp/dt + Qp = Qc,                        Qc limited to qmin..qmax
 * Levels are kept in [0, rim] (an empty tank cannot go negative; above the rim it overflows).
 * Linear (paper eq. (26) + actuator eq. (25)) in perturbation variables around the operating point:
 *   46.159 h2'' + 13.645 h2' + 0.65295 h2 = num (q + qd),  q = Qp - Q0,  H2 = H2_0 + h2,
 * where qd (cm^3/s) is an input-side load disturbance for the linear plant and num is the paper's 0.045
 * (K1 K2) by default; K1 K21 = 0.1251 is the numerator the coupling really gives (the plant emulator's
 * linear.num key; its steady-state gain 0.1916 cm per cm^3/s matches the nonlinear rig's 0.19 at 9 cm).
 */
#ifndef TANK_SIM_H
#define TANK_SIM_H

#include <stdbool.h>
#include <stddef.h>

typedef enum { TANK_SIM_NONLINEAR, TANK_SIM_LINEAR } tank_sim_kind_t;

typedef struct {
    tank_sim_kind_t kind;
    double a1_cm2, a2_cm2; /* tank areas A1, A2 */
    double k1, k2, k3;     /* outlet coefficients a1, a2, a3, cm^(3/2)/s */
    double tc_s;           /* pump lag */
    double qmin, qmax; /* pump command limits (the paper's 0..300; tests widen them to remove saturation) */
    double rim_cm;     /* tank height */
    double qd1, qd2;   /* disturbance flows (nonlinear) */
    double qd_lin;     /* input disturbance (linear) */
    double h2_0, q0;   /* linear operating point */
    double lin_num;    /* numerator of eq. (26), cm per cm^3/s (s^0 coefficient) */
    double substep_s;  /* RK4 step */
    double x[3];       /* nonlinear: H1, H2, Qp; linear: h2, h2', Qp */
} tank_sim_t;

/* Paper's rig at the equilibrium H2 = h2_cm (H1 = h2 (1 + (a2/a3)^2), Qp = a1 sqrt(H1) + a2 sqrt(H2)). */
void tank_sim_init(tank_sim_t *self, tank_sim_kind_t kind, double h2_cm);
/* Equilibrium pump flow for H2 = h2_cm on the nonlinear rig. */
double tank_sim_equilibrium_flow(double h2_cm);
/* Advances dt_s with pump command qc held. */
void tank_sim_step(tank_sim_t *self, double qc, double dt_s);
double tank_sim_h2(const tank_sim_t *self);
double tank_sim_h1(const tank_sim_t *self);

/* Step metrics of y(t) sampled at t_k = k dt from a step y0 -> r at t = 0. */
typedef struct {
    double overshoot_pct;
    double rise_s;     /* 10 % -> 90 % of the step */
    double settling_s; /* last exit from the 2 % band */
    double final_error_cm;
} tank_sim_step_metrics_t;

tank_sim_step_metrics_t tank_sim_step_metrics(const double *y, size_t n, double dt_s, double y0, double r);

/* Disturbance metrics of y from sample k_dist on: largest |y - r| and the time after the disturbance when
 * |y - r| < band_cm for good (negative if never). */
typedef struct {
    double max_dev_cm;
    double recovery_s;
    double final_error_cm;
} tank_sim_dist_metrics_t;

tank_sim_dist_metrics_t tank_sim_dist_metrics(const double *y, size_t n, size_t k_dist, double dt_s, double r,
                                              double band_cm);

#endif
