/*
 * tank_linear: the paper's linear plant (TANK_MODEL_LINEAR_PAPER, tank_model.h) as a state-space
 * realisation of its transfer functions around the operating point (H1op, H2op, qop): eq. (26) for the
 * pump and qd1, eq. (19)/(20) for qd2 and tank 1, the actuator eq. (25). Internal to the model library:
 * tank_model.c (the CVODE driver) calls these; processes use tank_model.h. Pure arithmetic, no SUNDIALS
 * call, no allocation.
 *
 * State vector (TANK_LINEAR_N_STATE = 9), with den(x) = den2 x'' + den1 x' + den0 x:
 *   Qp                                           eq. (25): Tc Qp' = Qc - Qp
 *   z, z'     den(z) = Qp - qop + qd1            eq. (26): qd1 enters tank 1 like the pump flow
 *   w, w'     den(w) = qd2                       eq. (19)/(20) solved for h2/q2 over the paper's den
 *   h1        tau1 h1' = -h1 + k1 (Qp - qop + qd1) + k12 h2    eq. (19) with the total h2
 *   then the pumped, disturbance1 and disturbance2 volumes (cm^3),
 * with h2 = H2 - H2op = num z + k2 (tau1 w' + w) and h1 = H1 - H1op. The first TANK_LINEAR_N_DYNAMIC
 * states are the dynamics; the volumes are accounts only.
 */
#ifndef TANK_LINEAR_H
#define TANK_LINEAR_H

#include "tank_model.h"

enum {
    TANK_LINEAR_QP = 0,
    TANK_LINEAR_Z,
    TANK_LINEAR_ZD,
    TANK_LINEAR_W,
    TANK_LINEAR_WD,
    TANK_LINEAR_H1,
    TANK_LINEAR_N_DYNAMIC,
    TANK_LINEAR_VP = TANK_LINEAR_N_DYNAMIC,
    TANK_LINEAR_VQ1,
    TANK_LINEAR_VQ2,
    TANK_LINEAR_N_STATE
};

/* Receives one Jacobian entry d(dy[row])/dy[col]; m is the caller's matrix. */
typedef void (*tank_linear_jac_set_fn)(void *m, int row, int col, double v);

/* dy/dt of the 9 states with the instance's inputs. */
void tank_linear_rhs(const tank_model_t *self, const double *y, double *dy);

/* The constant Jacobian of tank_linear_rhs: only the nonzero entries go through set (the caller zeroes
 * the matrix first). */
void tank_linear_jacobian(const tank_model_t *self, tank_linear_jac_set_fn set, void *m);

/* Initial levels (cm) and pump flow (cm^3/s) into y (already zeroed): the whole level offset goes to the
 * pump part, a steady state without disturbance (w, w' start at 0). */
void tank_linear_initial_state(const tank_model_config_t *cfg, double *y, double h1_cm, double h2_cm,
                               double qp_cm3s);

/* Absolute tolerances of the 9 states, each meaning the same level error atol_cm. */
void tank_linear_abstol(const tank_model_config_t *cfg, double *tol);

/* The telemetry of state y (out already zeroed, time and command filled by the caller): absolute levels,
 * the linearised flows at the operating point (telemetry only: eq. (26) has no such state), the flags
 * for a level outside [0, rim] and the pumped and disturbance volumes. */
void tank_linear_state(const tank_model_t *self, const double *y, tank_model_state_t *out);

#endif
