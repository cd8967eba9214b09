#include "pump_curve.h"

#include <math.h>
#include <string.h>

pump_curve_status_t pump_curve_init(pump_curve_t *self, double dead_band_cm3s, const double *cmd_cm3s,
                                    size_t n_cmd, const double *flow_cm3s, size_t n_flow, tank_error_t *err)
{
    if (n_cmd != n_flow || n_cmd < 2u || n_cmd > PUMP_CURVE_MAX) {
        tank_error_set(
            err,
            "pump.curve_cmd has %zu points, pump.curve_flow %zu; allowed: the same number of points, "
            "2 .. %u",
            n_cmd, n_flow, PUMP_CURVE_MAX);
        return PUMP_CURVE_ERR_POINTS;
    }
    for (size_t i = 0; i < n_cmd; ++i) {
        if (!isfinite(cmd_cm3s[i]) || !isfinite(flow_cm3s[i])) {
            tank_error_set(err, "pump.curve_cmd/curve_flow point %zu is not a number; allowed: finite flows",
                           i + 1u);
            return PUMP_CURVE_ERR_ORDER;
        }
        if (i > 0 && !(cmd_cm3s[i] > cmd_cm3s[i - 1])) {
            tank_error_set(
                err,
                "pump.curve_cmd point %zu = %g: not above point %zu = %g; allowed: strictly increasing "
                "commands",
                i + 1u, cmd_cm3s[i], i, cmd_cm3s[i - 1]);
            return PUMP_CURVE_ERR_ORDER;
        }
        if (i > 0 && flow_cm3s[i] < flow_cm3s[i - 1]) {
            tank_error_set(
                err,
                "pump.curve_flow point %zu = %g: below point %zu = %g; allowed: non-decreasing flows "
                "(a monotonic curve: the controller inverts it)",
                i + 1u, flow_cm3s[i], i, flow_cm3s[i - 1]);
            return PUMP_CURVE_ERR_ORDER;
        }
    }
    if (!(flow_cm3s[n_cmd - 1u] > flow_cm3s[0])) {
        tank_error_set(err, "pump.curve_flow is %g at every point; allowed: a curve whose flow rises",
                       flow_cm3s[0]);
        return PUMP_CURVE_ERR_ORDER;
    }
    if (!(dead_band_cm3s >= 0.0 && dead_band_cm3s < cmd_cm3s[n_cmd - 1u])) {
        tank_error_set(err, "pump.dead_band = %g cm^3/s; allowed: 0 .. below the last pump.curve_cmd (%g)",
                       dead_band_cm3s, cmd_cm3s[n_cmd - 1u]);
        return PUMP_CURVE_ERR_DEAD_BAND;
    }
    memset(self, 0, sizeof *self);
    self->dead_band_cm3s = dead_band_cm3s;
    self->n = n_cmd;
    memcpy(self->cmd_cm3s, cmd_cm3s, n_cmd * sizeof cmd_cm3s[0]);
    memcpy(self->flow_cm3s, flow_cm3s, n_cmd * sizeof flow_cm3s[0]);
    tank_error_clear(err);
    return PUMP_CURVE_OK;
}

double pump_curve_flow(const pump_curve_t *self, double cmd_cm3s)
{
    if (cmd_cm3s < self->dead_band_cm3s) {
        return 0.0;
    }
    if (!(cmd_cm3s > self->cmd_cm3s[0])) {
        return self->flow_cm3s[0];
    }
    for (size_t i = 1; i < self->n; ++i) {
        if (!(cmd_cm3s > self->cmd_cm3s[i])) {
            const double c0 = self->cmd_cm3s[i - 1];
            const double f0 = self->flow_cm3s[i - 1];
            /* The slope first: exactly 1 on the ideal curve, so that flow(c) is c bit for bit. */
            const double slope = (self->flow_cm3s[i] - f0) / (self->cmd_cm3s[i] - c0);
            return f0 + (cmd_cm3s - c0) * slope;
        }
    }
    return self->flow_cm3s[self->n - 1u];
}

double pump_curve_command(const pump_curve_t *self, double flow_cm3s)
{
    if (!(flow_cm3s > 0.0)) {
        return 0.0;
    }
    const double db = self->dead_band_cm3s;
    const double q_db = pump_curve_flow(self, db);
    if (flow_cm3s < q_db) {
        return flow_cm3s < 0.5 * q_db ? 0.0 : db;
    }
    if (!(flow_cm3s > self->flow_cm3s[0])) {
        return fmax(self->cmd_cm3s[0], db);
    }
    for (size_t i = 1; i < self->n; ++i) {
        if (!(flow_cm3s > self->flow_cm3s[i])) {
            /* flow_cm3s is above point i - 1's flow, so this segment rises. */
            const double c0 = self->cmd_cm3s[i - 1];
            const double f0 = self->flow_cm3s[i - 1];
            const double inv_slope = (self->cmd_cm3s[i] - c0) / (self->flow_cm3s[i] - f0);
            return fmax(c0 + (flow_cm3s - f0) * inv_slope, db);
        }
    }
    return self->cmd_cm3s[self->n - 1u];
}
