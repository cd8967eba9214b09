/*
 * tank_linearize: the analytic linearisation of the nonlinear plant (tank_model.h, TANK_MODEL_NONLINEAR:
 * the corrected eq. (6)/(7) with the reversing Q12 and the pump lag of eq. (25)) at the steady state of a
 * tank-2 level H2, with no disturbance flow:
 *
 *   H1 = H2 (1 + (a2/a3)^2)          Qp = a1 sqrt(H1) + a2 sqrt(H2)
 *
 * States x = (h1, h2, qp) (deviations in cm, cm, cm^3/s), inputs u = (q_cmd, qd1, qd2) (cm^3/s), outputs
 * y = (h1, h2) (cm):  dx/dt = A x + B u,  y = C x + D u, with the slopes g1 = a1 r'(H1), g2 = a2 r'(H2),
 * g3 = a3 r'(H1 - H2) (r' = 1/(2 sqrt) above the regularisation head h_eps, the model's own slope below it):
 *
 *       | -(g1+g3)/A1   g3/A1        1/A1  |        | 0     1/A1  0    |
 *   A = |  g3/A2       -(g2+g3)/A2   0     |    B = | 0     0     1/A2 |    C = [I2 0], D = 0
 *       |  0            0           -1/Tc  |        | 1/Tc  0     0    |
 *
 * The pump clamp [0, Qmax] and the rim/empty modes are not in A: they are where the steady state is
 * refused. A second public header of the model library (beside tank_model.h), for processes that report
 * or design from the linearisation (plant_linearize, `tank-plant linearize`). Pure arithmetic, no
 * allocation, no global state.
 */
#ifndef TANK_LINEARIZE_H
#define TANK_LINEARIZE_H

#include "tank_error.h"
#include "tank_model.h"

enum { TANK_LINEARIZE_N_STATE = 3, TANK_LINEARIZE_N_INPUT = 3, TANK_LINEARIZE_N_OUTPUT = 2 };

/* Highest transfer-function degree (the pump lag times the two tanks). */
enum { TANK_LINEARIZE_MAX_DEGREE = 3 };

typedef enum {
    TANK_LINEARIZE_OK = 0,
    TANK_LINEARIZE_ERR_NULL,        /* cfg or out is NULL */
    TANK_LINEARIZE_ERR_CONFIG,      /* cfg fails tank_model_config_check (err names the key) */
    TANK_LINEARIZE_ERR_H2,          /* H2 not finite or outside (0, rim2] */
    TANK_LINEARIZE_ERR_UNREACHABLE, /* a3 = 0, H1 above rim1, or Qp above Qmax (err gives the limit) */
} tank_linearize_status_t;

/* A rational transfer function in s, coefficients from the highest power down; den is monic
 * (den[0] = 1). num has num_degree + 1 entries, den den_degree + 1; the rest are 0. */
typedef struct {
    int num_degree;
    int den_degree;
    double num[TANK_LINEARIZE_MAX_DEGREE + 1];
    double den[TANK_LINEARIZE_MAX_DEGREE + 1];
} tank_linearize_tf_t;

/* The paper's eq. (21)-(23) constants at the same point (s, cm per cm^3/s, dimensionless). */
typedef struct {
    double tau1_s, tau2_s;
    double k1_s_cm2, k2_s_cm2;
    double k12, k21;
} tank_linearize_paper_t;

typedef struct {
    double h1_cm, h2_cm, qp_cm3s;                              /* the operating point */
    double a[TANK_LINEARIZE_N_STATE][TANK_LINEARIZE_N_STATE];  /* 1/s, and cm^-2 in row 1 column 3 */
    double b[TANK_LINEARIZE_N_STATE][TANK_LINEARIZE_N_INPUT];  /* 1/cm^2 (level rows), 1/s (pump row) */
    double c[TANK_LINEARIZE_N_OUTPUT][TANK_LINEARIZE_N_STATE]; /* dimensionless */
    double d[TANK_LINEARIZE_N_OUTPUT][TANK_LINEARIZE_N_INPUT]; /* all 0 */
    tank_linearize_tf_t q_cmd_h2;         /* cm per cm^3/s, with the pump lag (3 poles) */
    tank_linearize_tf_t q_cmd_h1;         /* cm per cm^3/s, with the pump lag */
    tank_linearize_tf_t qd2_h2;           /* cm per cm^3/s, a flow into tank 2 (no pump lag, 2 poles) */
    tank_linearize_tf_t qp_h2;            /* cm per cm^3/s, from the delivered pump flow (no lag, 2 poles) */
    double poles[TANK_LINEARIZE_N_STATE]; /* eigenvalues of A, 1/s, all real and <= 0; slowest first */
    tank_linearize_paper_t paper;
} tank_linearization_t;

/* Linearises the nonlinear equations of cfg (kind and integrator are not looked at; areas, a1..a3, Tc,
 * Qmax, rims and h_eps are) at the steady state of h2_cm. On error *out is untouched and err (may be
 * NULL) names the value and the limit, e.g. "H2 = 25 cm needs H1 = H2 (1 + (a2/a3)^2) = 37.8 cm, above
 * the tank-1 rim model.rim1 = 30 cm". */
tank_linearize_status_t tank_linearize(const tank_model_config_t *cfg, double h2_cm,
                                       tank_linearization_t *out, tank_error_t *err);

/* Steady-state gain num(0)/den(0) of tf (cm per cm^3/s here). */
double tank_linearize_dc_gain(const tank_linearize_tf_t *tf);

/* Static text of a status, never NULL. */
const char *tank_linearize_strerror(tank_linearize_status_t status);

#endif
