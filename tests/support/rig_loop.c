#include "rig_loop.h"

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>

#include "tank_analysis.h"

/* The nodes' heartbeat period, as the node firmware sends it. */
#define HEARTBEAT_US 100000u

static controller_status_t rec_pump_cmd(void *user, double flow, bool enable, bool safe_mode)
{
    rig_loop_bus_t *b = user;
    (void)safe_mode;
    b->flow = flow;
    b->enable = enable;
    return CONTROLLER_OK;
}

static controller_status_t rec_sync(void *user, uint8_t counter)
{
    ((rig_loop_bus_t *)user)->sync_counter = counter;
    return CONTROLLER_OK;
}

static controller_status_t rec_status(void *user, uint8_t state, uint8_t algorithm, double setpoint,
                                      uint32_t faults)
{
    (void)algorithm;
    (void)setpoint;
    (void)faults;
    ((rig_loop_bus_t *)user)->state = state;
    return CONTROLLER_OK;
}

static controller_status_t rec_emcy(void *user, uint16_t code, uint8_t severity, uint32_t info)
{
    (void)user;
    (void)code;
    (void)severity;
    (void)info;
    return CONTROLLER_OK;
}

static controller_status_t rec_heartbeat(void *user, uint8_t nmt, bool fault)
{
    (void)user;
    (void)nmt;
    (void)fault;
    return CONTROLLER_OK;
}

controller_bus_t rig_loop_bus(rig_loop_bus_t *rec)
{
    return (controller_bus_t){.send_pump_cmd = rec_pump_cmd,
                              .send_sync = rec_sync,
                              .send_status = rec_status,
                              .send_emcy = rec_emcy,
                              .send_heartbeat = rec_heartbeat,
                              .user = rec};
}

void rig_loop_set(controller_config_t *cfg, const char *assignment)
{
    tank_error_t err;
    if (tank_config_set(controller_config_schema(), cfg, assignment, &err) != TANK_CONFIG_OK) {
        fail_msg("--set %s: %s", assignment, err.message);
    }
}

static void steady_state(const tank_model_config_t *pc, double h2_cm, double *h1_cm, double *qp_cm3s)
{
    if (tank_analysis_steady_state(pc, h2_cm, h1_cm, qp_cm3s) != TANK_MODEL_OK) {
        fail_msg("no steady state at H2 = %.17g cm", h2_cm);
    }
}

static double factor(double f)
{
    return f > 0.0 ? f : 1.0;
}

rig_loop_t *rig_loop_new(const rig_loop_config_t *c, double h2_cm, const char *const *sets)
{
    rig_loop_t *l = calloc(1, sizeof *l);
    assert_non_null(l);
    tank_error_t err;
    if (controller_config_defaults(&l->cfg, &err) != TANK_CONFIG_OK) {
        fail_msg("controller_config_defaults: %s", err.message);
    }
    char kv[64];
    (void)snprintf(kv, sizeof kv, "setpoint.h2=%.17g", h2_cm);
    rig_loop_set(&l->cfg, kv);
    for (size_t i = 0; sets != NULL && sets[i] != NULL; i++) {
        rig_loop_set(&l->cfg, sets[i]);
    }
    const char *fis_path =
        l->cfg.fuzzy.rule_base == CONTROLLER_RULE_BASE_IMPROVED ? c->improved_fis_path : c->fis_path;
    if (fis_path == NULL) {
        fail_msg("rig_loop_new: no FIS path for the configured rule base");
    }
    if (fis_load_file(fis_path, &l->fis, &err) != FIS_OK) {
        fail_msg("%s: %s", fis_path, err.message);
    }

    tank_model_config_t *pc = &l->plant_cfg;
    tank_model_default_config(pc);
    const rig_loop_plant_factors_t *f = &c->off;
    pc->a1 *= factor(f->a1);
    pc->a2 *= factor(f->a2);
    pc->a3 *= factor(f->a3);
    pc->area1_cm2 *= factor(f->area1);
    pc->area2_cm2 *= factor(f->area2);
    pc->tc_s *= factor(f->tc);
    l->pump_gain = factor(f->pump_gain);
    /* The drive's 0 .. q_max maps to 0 .. gain q_max of delivered flow. */
    pc->qmax_cm3s *= l->pump_gain;
    double h1 = 0.0;
    double qp = 0.0;
    if (c->kind == RIG_LOOP_LINEAR) {
        if (c->lin_op == RIG_LOOP_OP_AT_H2) {
            /* The nonlinear rig's steady state is the operating point and so the linear plant's own. */
            steady_state(pc, h2_cm, &h1, &qp);
            pc->linear.h1op_cm = h1;
            pc->linear.h2op_cm = h2_cm;
            pc->linear.qop_cm3s = qp;
        }
        pc->kind = TANK_MODEL_LINEAR_PAPER;
        pc->linear.num_cm_s_cm3 = c->lin_num_cm_s_cm3;
    }
    if (c->kind != RIG_LOOP_LINEAR || c->lin_op != RIG_LOOP_OP_AT_H2) {
        steady_state(pc, h2_cm, &h1, &qp);
    }
    pc->h1_init_cm = h1;
    pc->h2_init_cm = h2_cm;
    pc->qp_init_cm3s = qp;
    if (tank_model_init(&l->plant, pc, &err) != TANK_MODEL_OK) {
        fail_msg("tank_model_init: %s", err.message);
    }
    l->plant_up = true;

    const controller_bus_t bus = rig_loop_bus(&l->bus);
    if (controller_init(&l->ctrl, &l->cfg, &l->fis, &bus, &err) != CONTROLLER_OK) {
        fail_msg("controller_init: %s", err.message);
    }
    return l;
}

void rig_loop_free(rig_loop_t *l)
{
    if (l != NULL && l->plant_up) {
        tank_model_destroy(&l->plant);
    }
    free(l);
}

void rig_loop_heartbeats(rig_loop_t *l, uint64_t t_us)
{
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_PUMP, 5, false, t_us);
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL1, 5, false, t_us);
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL2, 5, false, t_us);
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_SWITCH, 5, false, t_us);
}

static tank_model_state_t plant_state(const rig_loop_t *l)
{
    tank_model_state_t st;
    assert_int_equal(tank_model_state(&l->plant, &st), TANK_MODEL_OK);
    return st;
}

static void nodes_report(rig_loop_t *l)
{
    const tank_model_state_t st = plant_state(l);
    if (l->now_us % HEARTBEAT_US == 0) {
        rig_loop_heartbeats(l, l->now_us);
    }
    /* The independent high-high switches stay healthy: these loops test control, not overfill. */
    (void)supervisor_on_level_switch(&l->ctrl.sup, SUPERVISOR_SWITCH_HEALTHY, SUPERVISOR_SWITCH_HEALTHY,
                                     false, E2E_OK, l->now_us);
    const double truth[2] = {st.h1_cm, st.h2_cm};
    for (int tank = 1; tank <= 2; tank++) {
        uint8_t flags = 0;
        const double y = l->sensor != NULL
                             ? l->sensor(l->sensor_user, tank, truth[tank - 1], l->now_us, &flags)
                             : truth[tank - 1];
        l->reading_cm[tank - 1] = y;
        controller_on_level(&l->ctrl, tank, y, flags, E2E_OK, l->now_us);
    }
    controller_on_pump_fb(&l->ctrl, st.qp_cm3s / l->pump_gain, 1, 0, l->bus.sync_counter, E2E_OK, l->now_us);
}

tank_model_state_t rig_loop_period(rig_loop_t *l)
{
    assert_int_equal(controller_step(&l->ctrl, l->now_us), CONTROLLER_OK);
    const double u = l->bus.enable ? l->bus.flow : 0.0;
    tank_error_t err;
    if (tank_model_set_inputs(&l->plant, u * l->pump_gain, l->qd1_cm3s, l->qd2_cm3s, &err) != TANK_MODEL_OK ||
        tank_model_advance(&l->plant, RIG_LOOP_PERIOD_S, &err) != TANK_MODEL_OK) {
        fail_msg("plant: %s", err.message);
    }
    l->now_us += RIG_LOOP_PERIOD_US;
    nodes_report(l);
    return plant_state(l);
}

void rig_loop_start(rig_loop_t *l)
{
    rig_loop_heartbeats(l, l->now_us);
    nodes_report(l);
    for (int i = 0; i < 10 && l->bus.state != SUPERVISOR_RUN; i++) {
        (void)rig_loop_period(l);
    }
    assert_int_equal(l->bus.state, SUPERVISOR_RUN);
}
