#include "tank_analysis.h"

#include <math.h>
#include <string.h>

#include "tank_nonlinear.h"

static void array_set(void *m, int row, int col, double v)
{
    if (row < 3 && col < 3) {
        double(*jac)[3] = m;
        jac[row][col] = v;
    }
}

/* A copy of the nonlinear instance with both tanks in NORMAL mode: the analysis sees the plain
 * equations, whatever mode the running plant is in. */
static tank_model_status_t normal_mode_copy(const tank_model_t *model, tank_model_t *normal)
{
    if (model == NULL || !model->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    if (model->cfg.kind != TANK_MODEL_NONLINEAR) {
        return TANK_MODEL_ERR_KIND;
    }
    *normal = *model;
    normal->mode[0] = TANK_NONLINEAR_NORMAL;
    normal->mode[1] = TANK_NONLINEAR_NORMAL;
    return TANK_MODEL_OK;
}

tank_model_status_t tank_analysis_rhs(const tank_model_t *model, const double x[3], double dxdt[3])
{
    tank_model_t normal;
    const tank_model_status_t st = normal_mode_copy(model, &normal);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    double y[TANK_NONLINEAR_N_STATE] = {x[0], x[1], x[2]};
    double dy[TANK_NONLINEAR_N_STATE] = {0};
    tank_nonlinear_rhs(&normal, y, dy);
    dxdt[0] = dy[TANK_NONLINEAR_H1];
    dxdt[1] = dy[TANK_NONLINEAR_H2];
    dxdt[2] = dy[TANK_NONLINEAR_QP];
    return TANK_MODEL_OK;
}

tank_model_status_t tank_analysis_jacobian(const tank_model_t *model, const double x[3], double jac[3][3])
{
    tank_model_t normal;
    const tank_model_status_t st = normal_mode_copy(model, &normal);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    const double y[TANK_NONLINEAR_N_STATE] = {x[0], x[1], x[2]};
    memset(jac, 0, sizeof(double) * 9);
    tank_nonlinear_jacobian(&normal, y, array_set, jac);
    return TANK_MODEL_OK;
}

static tank_model_status_t linear_instance(const tank_model_t *model)
{
    if (model == NULL || !model->initialised) {
        return TANK_MODEL_ERR_NOT_INIT;
    }
    return model->cfg.kind == TANK_MODEL_LINEAR_PAPER ? TANK_MODEL_OK : TANK_MODEL_ERR_KIND;
}

tank_model_status_t tank_analysis_linear_rhs(const tank_model_t *model, const double x[TANK_LINEAR_N_DYNAMIC],
                                             double dxdt[TANK_LINEAR_N_DYNAMIC])
{
    const tank_model_status_t st = linear_instance(model);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    double y[TANK_LINEAR_N_STATE] = {0};
    double dy[TANK_LINEAR_N_STATE] = {0};
    memcpy(y, x, sizeof(double) * TANK_LINEAR_N_DYNAMIC);
    tank_linear_rhs(model, y, dy);
    memcpy(dxdt, dy, sizeof(double) * TANK_LINEAR_N_DYNAMIC);
    return TANK_MODEL_OK;
}

static void linear_array_set(void *m, int row, int col, double v)
{
    if (row < TANK_LINEAR_N_DYNAMIC && col < TANK_LINEAR_N_DYNAMIC) {
        double(*jac)[TANK_LINEAR_N_DYNAMIC] = m;
        jac[row][col] = v;
    }
}

tank_model_status_t tank_analysis_linear_jacobian(const tank_model_t *model,
                                                  double jac[TANK_LINEAR_N_DYNAMIC][TANK_LINEAR_N_DYNAMIC])
{
    const tank_model_status_t st = linear_instance(model);
    if (st != TANK_MODEL_OK) {
        return st;
    }
    memset(jac, 0, sizeof(double) * TANK_LINEAR_N_DYNAMIC * TANK_LINEAR_N_DYNAMIC);
    tank_linear_jacobian(model, linear_array_set, jac);
    return TANK_MODEL_OK;
}

tank_model_status_t tank_analysis_steady_state(const tank_model_config_t *cfg, double h2_cm, double *h1_cm,
                                               double *qp_cm3s)
{
    if (tank_model_config_check(cfg, NULL) != TANK_MODEL_OK || h1_cm == NULL || qp_cm3s == NULL ||
        !(h2_cm >= 0.0 && h2_cm <= cfg->rim2_cm)) {
        return TANK_MODEL_ERR_CONFIG;
    }
    double h1 = 0.0;
    double qp = 0.0;
    if (cfg->kind == TANK_MODEL_LINEAR_PAPER) {
        const tank_model_linear_config_t *l = &cfg->linear;
        const double dh2 = h2_cm - l->h2op_cm;
        qp = l->qop_cm3s + l->den0 / l->num_cm_s_cm3 * dh2;
        h1 = l->h1op_cm + l->k1_s_cm2 * (qp - l->qop_cm3s) + l->k12 * dh2;
    } else {
        if (h2_cm > 0.0 && cfg->a3 <= 0.0) {
            return TANK_MODEL_ERR_UNREACHABLE;
        }
        const double ratio = cfg->a3 > 0.0 ? cfg->a2 / cfg->a3 : 0.0;
        h1 = h2_cm * (1.0 + ratio * ratio);
        qp = cfg->a1 * sqrt(h1) + cfg->a2 * sqrt(h2_cm);
    }
    if (qp < 0.0 || qp > cfg->qmax_cm3s || h1 < 0.0 || h1 > cfg->rim1_cm) {
        return TANK_MODEL_ERR_UNREACHABLE;
    }
    *h1_cm = h1;
    *qp_cm3s = qp;
    return TANK_MODEL_OK;
}
