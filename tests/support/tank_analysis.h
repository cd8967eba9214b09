/*
 * tank_analysis: what the tests want to know about a tank_model beyond its run: the plain equations of
 * the nonlinear plant (RHS and analytic Jacobian of the 3 dynamic states, whatever modes the instance is
 * in), the linear plant's RHS and Jacobian of its TANK_LINEAR_N_DYNAMIC states, and the steady states.
 * Test support only (no process uses it): built as the library tank_analysis under tests/, on the model
 * library's internal headers. No side effects on the instance, no allocation.
 */
#ifndef TANK_ANALYSIS_H
#define TANK_ANALYSIS_H

#include "tank_linear.h"
#include "tank_model.h"

/* Nonlinear plant only (else TANK_MODEL_ERR_KIND; TANK_MODEL_ERR_NOT_INIT for an instance that is not
 * initialised): dx/dt of x = {H1 cm, H2 cm, Qp cm^3/s} with the current inputs and coefficients, away from
 * the rim and empty modes (the equations of tank_model.h, regularised r). */
tank_model_status_t tank_analysis_rhs(const tank_model_t *model, const double x[3], double dxdt[3]);

/* Nonlinear plant only: the analytic Jacobian d(dx/dt)/dx of tank_analysis_rhs, row-major jac[i][j]. */
tank_model_status_t tank_analysis_jacobian(const tank_model_t *model, const double x[3], double jac[3][3]);

/* Linear plant only (else TANK_MODEL_ERR_KIND): dx/dt of the dynamic states (order TANK_LINEAR_QP ..
 * TANK_LINEAR_H1, tank_linear.h) with the current inputs, what CVODE integrates. */
tank_model_status_t tank_analysis_linear_rhs(const tank_model_t *model, const double x[TANK_LINEAR_N_DYNAMIC],
                                             double dxdt[TANK_LINEAR_N_DYNAMIC]);

/* Linear plant only: the constant Jacobian of tank_analysis_linear_rhs, row-major jac[i][j]. */
tank_model_status_t tank_analysis_linear_jacobian(const tank_model_t *model,
                                                  double jac[TANK_LINEAR_N_DYNAMIC][TANK_LINEAR_N_DYNAMIC]);

/* Steady state for tank 2 level h2_cm with no disturbance flows: tank 1 level and the pump flow.
 * Nonlinear: a2*sqrt(H2) = a3*sqrt(H1 - H2) gives H1 = H2*(1 + (a2/a3)^2), and
 * Qp = a1*sqrt(H1) + a3*sqrt(H1 - H2) = a1*sqrt(H1) + a2*sqrt(H2) (all of it leaves through outlets 1 and 2).
 * Linear: Qp = qop + den0/num*(H2 - H2op), H1 = H1op + k1*(Qp - qop) + k12*(H2 - H2op).
 * TANK_MODEL_ERR_UNREACHABLE if a3 = 0 with h2 > 0, Qp > Qmax or H1 > rim1; TANK_MODEL_ERR_CONFIG for a bad
 * cfg, a NULL output or h2 outside [0, rim2]. */
tank_model_status_t tank_analysis_steady_state(const tank_model_config_t *cfg, double h2_cm, double *h1_cm,
                                               double *qp_cm3s);

#endif
