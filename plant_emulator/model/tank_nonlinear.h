/*
 * tank_nonlinear: the equations of the nonlinear plant (TANK_MODEL_NONLINEAR, tank_model.h): right-hand
 * side, analytic Jacobian, the hybrid rim/empty modes and their root functions, the volume accounts, and
 * the state's tolerances and telemetry. Internal to the model library: tank_model.c (the CVODE driver)
 * calls these; processes use tank_model.h. Pure arithmetic on the instance's configuration, inputs and
 * mode: no SUNDIALS call, no allocation.
 *
 * State vector (TANK_NONLINEAR_N_STATE = 10): H1, H2 [cm], Qp [cm^3/s], then cumulative volumes [cm^3]:
 * pumped, drained1, drained2, spilled1, spilled2, disturbance1, disturbance2. The volume rates are the
 * same flows that enter the level equations, so c^T f = 0 for c = (A1, A2, 0, -1, 1, 1, 1, 1, -1, -1) in
 * every mode: the balance is a linear invariant, kept exactly by BDF/Newton and Adams/fixed point alike.
 *
 * Per tank i a mode: NORMAL, RIM (level held, spill rate = net inflow, which is > 0 while held) or EMPTY
 * (level held, the negative disturbance draws only the net inflow of the other flows). Root functions,
 * two per tank:  NORMAL: g = H - rim (overflow), g = H (dry-out);  RIM/EMPTY: g = net inflow (leave),
 * g = 1 (inactive). Every mode switch ends the CVODE step sequence and restarts with CVodeReInit,
 * because the RHS is discontinuous there (the driver does that when need_reinit is set).
 */
#ifndef TANK_NONLINEAR_H
#define TANK_NONLINEAR_H

#include <stdbool.h>

#include "tank_model.h"

enum {
    TANK_NONLINEAR_H1 = 0,
    TANK_NONLINEAR_H2,
    TANK_NONLINEAR_QP,
    TANK_NONLINEAR_VP,
    TANK_NONLINEAR_VD1,
    TANK_NONLINEAR_VD2,
    TANK_NONLINEAR_VS1,
    TANK_NONLINEAR_VS2,
    TANK_NONLINEAR_VQ1,
    TANK_NONLINEAR_VQ2,
    TANK_NONLINEAR_N_STATE
};

/* Values of tank_model_t.mode[i]. */
enum { TANK_NONLINEAR_NORMAL = 0, TANK_NONLINEAR_RIM = 1, TANK_NONLINEAR_EMPTY = 2 };

/* Root functions: two per tank (g[2i], g[2i+1]). */
enum { TANK_NONLINEAR_N_ROOTS = 4 };

/* Receives one Jacobian entry d(dy[row])/dy[col]; m is the caller's matrix. */
typedef void (*tank_nonlinear_jac_set_fn)(void *m, int row, int col, double v);

/* r(x) = sign(x) sqrt(|x|), regularised for |x| < h (h > 0, cm): the outlet law of every flow. */
double tank_nonlinear_rsqrt(double x, double h);

/* dr/dx of tank_nonlinear_rsqrt (1/cm^0.5): 1/(2 sqrt|x|), and the quadratic's slope, at most
 * 1.5/sqrt(h), for |x| < h. The Jacobian and the linearisation (tank_linearize.h) share it. */
double tank_nonlinear_rsqrt_slope(double x, double h);

/* False when a level lies so far below zero (10 h_eps) that the trial step overshot a dry-out root by far:
 * the RHS then asks CVODE to retry with a smaller step instead of integrating an unphysical state. */
bool tank_nonlinear_admissible(const tank_model_t *self, const double *y);

/* dy/dt of the 10 states with the instance's inputs, coefficients and modes. */
void tank_nonlinear_rhs(const tank_model_t *self, const double *y, double *dy);

/* The analytic Jacobian of tank_nonlinear_rhs: only the nonzero entries go through set (the caller zeroes
 * the matrix first). */
void tank_nonlinear_jacobian(const tank_model_t *self, const double *y, tank_nonlinear_jac_set_fn set,
                             void *m);

/* The TANK_NONLINEAR_N_ROOTS root function values g at state y for the current modes. */
void tank_nonlinear_roots(const tank_model_t *self, const double *y, double *g);

/* The crossing direction of each root function that means an event in the current modes (for
 * CVodeSetRootDirection): NORMAL H - rim rising (overflow) and H falling (dry-out); RIM net inflow falling
 * (leave the rim); EMPTY net inflow rising (refill). */
void tank_nonlinear_root_directions(const tank_model_t *self, int dir[TANK_NONLINEAR_N_ROOTS]);

/* Switches the modes of the tanks whose roots CVODE found (CVodeGetRootInfo's found[]), counting the
 * events; y is the state at the root, whose held level is put exactly on its bound. The directions make
 * every reported root a real event for its mode, so the sign of the net inflow is not looked at again (at
 * a leave root it is zero to within round-off). */
void tank_nonlinear_on_roots(tank_model_t *self, double *y, const int found[TANK_NONLINEAR_N_ROOTS]);

/* After an input or coefficient jump (or at a start) a tank may be on a bound with a net flow that no
 * root saw change sign: brings each mode in line with state y and the new inputs (events counted when
 * count is true). */
void tank_nonlinear_settle_modes(tank_model_t *self, double *y, bool count);

/* Initial levels (cm) and pump flow (cm^3/s) into y (already zeroed: the volumes start at 0). */
void tank_nonlinear_initial_state(double *y, double h1_cm, double h2_cm, double qp_cm3s);

/* Absolute tolerances of the 10 states: atol on levels; flows and volumes get the ones that mean the same
 * level error (a flow error of atol*A/1 s, a volume error of atol*A), so that they never limit the step. */
void tank_nonlinear_abstol(const tank_model_config_t *cfg, double *tol);

/* The telemetry of state y (out already zeroed, time and command filled by the caller): levels clamped
 * to [0, rim], the flows the RHS integrates at the raw state, mode flags and volumes. */
void tank_nonlinear_state(const tank_model_t *self, const double *y, tank_model_state_t *out);

#endif
