#include "controller.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

const char *controller_strerror(controller_status_t status)
{
    switch (status) {
    case CONTROLLER_OK:
        return "ok";
    case CONTROLLER_ERR_CONFIG:
        return "controller configuration refused";
    case CONTROLLER_ERR_SETPOINT:
        return "setpoint rejected";
    case CONTROLLER_ERR_ALGORITHM:
        return "unknown algorithm";
    case CONTROLLER_ERR_ALGORITHM_START:
        return "the algorithm could not start at the current output";
    case CONTROLLER_ERR_RESET:
        return "reset not accepted";
    case CONTROLLER_ERR_DROPPED:
        return "command frame dropped (E2E)";
    case CONTROLLER_ERR_COMMAND:
        return "not a controller command";
    case CONTROLLER_ERR_SEND:
        return "a frame could not be sent";
    case CONTROLLER_ERR_BUS:
        return "the bus is gone";
    case CONTROLLER_ERR_MODE:
        return "mode refused";
    case CONTROLLER_ERR_MANUAL_Q:
        return "manual flow refused";
    case CONTROLLER_ERR_OUTPUT:
        return "the pump command could not be encoded; pump-off sent instead";
    }
    return "unknown controller status";
}

/* What a command did, for the log. */
static void report(controller_report_t *done, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void report(controller_report_t *done, const char *fmt, ...)
{
    if (done == NULL) {
        return;
    }
    va_list ap;
    va_start(ap, fmt);
    /* vsnprintf truncates an overlong line; an encoding error leaves it empty. */
    if (vsnprintf(done->text, sizeof done->text, fmt, ap) < 0) {
        done->text[0] = '\0';
    }
    va_end(ap);
}

/* A refused command: no report, err says why. */
static controller_status_t refuse(controller_report_t *done, controller_status_t status)
{
    if (done != NULL) {
        done->text[0] = '\0';
    }
    return status;
}

static supervisor_config_t supervisor_config(const controller_config_t *cfg)
{
    const controller_supervisor_config_t *s = &cfg->supervisor;
    supervisor_config_t sc = {
        .level_timeout_us = (uint64_t)llround(s->level_timeout_s * 1e6),
        .switch_timeout_us = (uint64_t)llround(s->switch_timeout_s * 1e6),
        .pump_fb_timeout_us = (uint64_t)llround(cfg->pump.fb_timeout_s * 1e6),
        .heartbeat_timeout_us = (uint64_t)llround(s->heartbeat_timeout_s * 1e6),
        .e2e_error_limit = (uint32_t)s->e2e_error_limit,
        .e2e_error_budget = (uint32_t)s->e2e_error_budget,
        .e2e_leak_per_s = s->e2e_leak_per_s,
        .duplicate_limit = (uint32_t)s->duplicate_limit,
        .rate_window_us = (uint64_t)llround(s->rate_window_s * 1e6),
        .max_frames_per_period = s->max_frames,
        .high_high_cm = s->high_high_cm,
        .hh_hysteresis_cm = s->hh_hysteresis_cm,
        .hh_trip_us = (uint64_t)llround(s->hh_trip_s * 1e6),
        .hh_window_us = (uint64_t)llround(s->hh_window_s * 1e6),
        .hh_predict = s->hh_predict,
        .hh_uncertainty = cfg->plausibility.uncertainty,
        .area1_cm2 = cfg->plausibility.area1_cm2,
        .a1 = cfg->rig.a1,
        .a3 = cfg->rig.a3,
        .low_low1_cm = s->low_low1_cm,
        .fb_tolerance_cm3s = cfg->pump.fb_tolerance_cm3s,
        .fb_lag_uncertainty = cfg->pump.fb_lag_uncertainty,
        .fb_gain_uncertainty = cfg->pump.fb_gain_uncertainty,
        .fb_time_us = (uint64_t)llround(cfg->pump.fb_time_s * 1e6),
        .pump_lag_s = cfg->pump.lag_s,
        .period_s = cfg->time.period_s,
    };
    return sc;
}

static level_monitor_config_t monitor_config(const controller_config_t *cfg)
{
    const controller_plausibility_config_t *p = &cfg->plausibility;
    return (level_monitor_config_t){
        .period_s = cfg->time.period_s,
        .area1_cm2 = p->area1_cm2,
        .area2_cm2 = p->area2_cm2,
        .a1 = cfg->rig.a1,
        .a2 = cfg->rig.a2,
        .a3 = cfg->rig.a3,
        .q_max_cm3s = cfg->pump.q_max_cm3s,
        .pump_lag_s = cfg->pump.lag_s,
        .uncertainty = p->uncertainty,
        .disturbance1_cm3s = p->disturbance1_cm3s,
        .disturbance2_cm3s = p->disturbance2_cm3s,
        .rate = p->rate,
        .rate_window_s = p->rate_window_s,
        .rate_window2_s = p->rate_window2_s,
        .rate_window3_s = p->rate_window3_s,
        .rate_noise_cm = p->rate_noise_cm,
        .frozen = p->frozen,
        .frozen_time_s = p->frozen_time_s,
        .frozen_flow_cm3s = p->frozen_flow_cm3s,
        .consistency = p->consistency,
        .consistency_time_s = p->consistency_time_s,
        .residual = p->residual,
        .residual_tau_s = p->residual_tau_s,
        .residual_time_s = p->residual_time_s,
        .coupling_disturbance_cm3s = p->coupling_disturbance_cm3s,
    };
}

static pid_config_t pid_config(const controller_config_t *cfg)
{
    pid_config_t pc;
    pid_default_config(&pc);
    pc.form = PID_FORM_PARALLEL;
    pc.kp = cfg->pid.kp;
    pc.ki = cfg->pid.ki;
    pc.kd = cfg->pid.kd;
    pc.dt_s = cfg->time.period_s;
    pc.filter_tf_s = 0.0;
    pc.filter_n = cfg->pid.filter_n;
    pc.b = cfg->pid.b;
    pc.c = cfg->pid.c;
    pc.deriv = (pid_deriv_t)cfg->pid.deriv;
    pc.antiwindup = (pid_antiwindup_t)cfg->pid.antiwindup;
    pc.tt_auto = cfg->pid.tt_auto;
    pc.tt_s = cfg->pid.tt_s;
    pc.out_min = 0.0;
    pc.out_max = cfg->pump.q_max_cm3s;
    pc.integral_auto = true;
    return pc;
}

/* ---- scheduled PID and improved fuzzy PID: the [schedule] table ---- */

/* The table from [schedule] and the scheduled PID: the [pid] structure with derivative on the measurement,
 * setpoint weight schedule.b and the table's gains at the setpoint to start with. */
static controller_status_t scheduled_init(controller_t *self, const controller_config_t *cfg,
                                          tank_error_t *err)
{
    const controller_schedule_config_t *s = &cfg->schedule;
    tank_error_t why;
    if (gain_schedule_init(&self->schedule, s->h2_cm.v, s->h2_cm.n, s->kp.v, s->kp.n, s->ki.v, s->ki.n,
                           s->kd.v, s->kd.n, &why) != GAIN_SCHEDULE_OK) {
        tank_error_set(err, "[schedule]: %s", why.message);
        return CONTROLLER_ERR_CONFIG;
    }
    pid_config_t pc = pid_config(cfg);
    const pid_gains_t g = gain_schedule_lookup(&self->schedule, cfg->setpoint.h2_cm);
    pc.kp = g.kp;
    pc.ki = g.ki;
    pc.kd = g.kd;
    pc.b = s->b;
    pc.deriv = PID_DERIV_ON_MEASUREMENT;
    /* A bumpless retune every period (the velocity form) moves P + D changes into the integral, which may
     * then lie outside the output range (it is u - P - D): a window of the output range would clamp the
     * retune and jump the output. Windup is the anti-windup's job ([pid] antiwindup). */
    pc.integral_auto = false;
    pc.integral_min = -CONTROLLER_SCHEDULE_INTEGRAL_LIMIT;
    pc.integral_max = CONTROLLER_SCHEDULE_INTEGRAL_LIMIT;
    const pid_status_t ps = pid_init(&self->sched_pid, &pc);
    if (ps != PID_OK) {
        tank_error_set(err, "[schedule]: %s", pid_strerror(ps));
        return CONTROLLER_ERR_CONFIG;
    }
    return CONTROLLER_OK;
}

/* The improved rule base: the .fis gives factors on the [schedule] gains from normalised E and CE. */
static void improved_fuzzy_config(const controller_t *self, const controller_config_t *cfg,
                                  fuzzy_pid_config_t *fc)
{
    const pid_gains_t g = gain_schedule_lookup(&self->schedule, cfg->setpoint.h2_cm);
    fc->gains_mode = FUZZY_PID_GAINS_RELATIVE;
    fc->e_scale_min_cm = cfg->fuzzy.e_scale_min_cm;
    fc->ce_time_s = cfg->fuzzy.ce_time_s;
    fc->pid.b = cfg->fuzzy.b;
    /* Back-calculation (automatic Tt) rather than the paper rule base's clamping: the integral keeps
     * charging while the pump saturates on a large step, which the normalised schedule relies on
     * (docs/fuzzy_pid.md, "Improved"). */
    fc->pid.antiwindup = PID_AW_BACK_CALCULATION;
    fc->pid.tt_auto = true;
    /* Derivative filter Td/N as the [schedule] design has it (its Ms = 1.6 holds with that filter). */
    fc->pid.filter_tf_s = 0.0;
    fc->pid.filter_n = cfg->pid.filter_n;
    fc->pid.kp = g.kp;
    fc->pid.ki = g.ki;
    fc->pid.kd = g.kd;
}

static bool improved_fuzzy(const controller_t *self)
{
    return self->cfg.fuzzy.rule_base == CONTROLLER_RULE_BASE_IMPROVED;
}

/* The scheduled gains at the measured level y into algorithm a (scheduled PID: retuned bumplessly; improved
 * fuzzy PID: its base gains). Nothing for the other algorithms. */
static bool schedule_apply(controller_t *self, controller_algorithm_t a, double y, pid_retune_t retune)
{
    if (a == CONTROLLER_ALGORITHM_SCHEDULED_PID) {
        const pid_gains_t g = gain_schedule_lookup(&self->schedule, y);
        return pid_set_gains(&self->sched_pid, &g, retune) == PID_OK;
    }
    if (a == CONTROLLER_ALGORITHM_FUZZY && improved_fuzzy(self)) {
        const pid_gains_t g = gain_schedule_lookup(&self->schedule, y);
        return fuzzy_pid_set_base(&self->fuzzy, &g) == FUZZY_PID_OK;
    }
    return true;
}

/* ---- feedforward (control.feedforward) ---- */

/* The steady-state pump flow of setpoint r (limited to the pump), and algorithm a's output range shifted by
 * it so that its anti-windup sees the limits of the sum. */
static double feedforward_prepare(controller_t *self, controller_algorithm_t a, double r)
{
    const double qmax = self->cfg.pump.q_max_cm3s;
    const double ff = fmin(controller_config_steady_flow_cm3s(&self->cfg.rig, r), qmax);
    /* Finite limits with min < max (ff in [0, qmax], qmax >= 1): cannot fail. */
    if (a == CONTROLLER_ALGORITHM_FUZZY) {
        (void)fuzzy_pid_set_output_limits(&self->fuzzy, -ff, qmax - ff);
    } else if (a == CONTROLLER_ALGORITHM_SCHEDULED_PID) {
        (void)pid_set_output_limits(&self->sched_pid, -ff, qmax - ff);
    } else {
        (void)pid_set_output_limits(&self->pid, -ff, qmax - ff);
    }
    return ff;
}

controller_status_t controller_init(controller_t *self, const controller_config_t *cfg,
                                    const fuzzy_config_t *fis, const controller_bus_t *bus, tank_error_t *err)
{
    if (controller_config_check(cfg, err) != CONTROLLER_CONFIG_OK) {
        return CONTROLLER_ERR_CONFIG;
    }
    if (bus == NULL || bus->send_pump_cmd == NULL || bus->send_sync == NULL || bus->send_status == NULL ||
        bus->send_emcy == NULL || bus->send_heartbeat == NULL) {
        tank_error_set(err, "controller bus interface incomplete (every send function is required)");
        return CONTROLLER_ERR_CONFIG;
    }
    if (fis == NULL) {
        tank_error_set(err, "no fuzzy system loaded (fuzzy.fis)");
        return CONTROLLER_ERR_CONFIG;
    }
    memset(self, 0, sizeof *self);
    self->cfg = *cfg;
    self->bus = *bus;
    const supervisor_config_t sc = supervisor_config(cfg);
    const supervisor_status_t ss = supervisor_init(&self->sup, &sc);
    if (ss != SUPERVISOR_OK) {
        tank_error_set(err, "%s", supervisor_strerror(ss));
        return CONTROLLER_ERR_CONFIG;
    }
    const level_monitor_config_t mc = monitor_config(cfg);
    tank_error_t why;
    if (level_monitor_init(&self->monitor, &mc, &why) != LEVEL_MONITOR_OK) {
        tank_error_set(err, "[plausibility]: %s", why.message);
        return CONTROLLER_ERR_CONFIG;
    }
    if (controller_config_pump_curve(cfg, &self->curve, err) != PUMP_CURVE_OK) {
        return CONTROLLER_ERR_CONFIG;
    }
    self->reading_cm[0] = NAN;
    self->reading_cm[1] = NAN;
    const pid_config_t pc = pid_config(cfg);
    const pid_status_t ps = pid_init(&self->pid, &pc);
    if (ps != PID_OK) {
        tank_error_set(err, "[pid]: %s", pid_strerror(ps));
        return CONTROLLER_ERR_CONFIG;
    }
    if (scheduled_init(self, cfg, err) != CONTROLLER_OK) {
        return CONTROLLER_ERR_CONFIG;
    }
    fuzzy_pid_config_t fc;
    fuzzy_pid_default_config(&fc);
    fc.pid.dt_s = cfg->time.period_s;
    fc.pid.out_min = 0.0;
    fc.pid.out_max = cfg->pump.q_max_cm3s;
    fc.fis = fis;
    fc.ge = cfg->fuzzy.ge;
    fc.gce = cfg->fuzzy.gce;
    fc.ce_filter_tf_s = cfg->fuzzy.ce_filter_s;
    fc.ki_min = cfg->fuzzy.ki_min;
    if (cfg->fuzzy.rule_base == CONTROLLER_RULE_BASE_IMPROVED) {
        improved_fuzzy_config(self, cfg, &fc);
    }
    tank_error_t fe;
    if (fuzzy_pid_init(&self->fuzzy, &fc, &fe) != FUZZY_PID_OK) {
        tank_error_set(err, "[fuzzy]: %s", fe.message);
        return CONTROLLER_ERR_CONFIG;
    }
    self->algorithm = (controller_algorithm_t)cfg->control.algorithm;
    self->mode = (controller_mode_t)cfg->control.mode;
    self->manual_q = fmin(cfg->manual.q_cm3s, cfg->pump.q_max_cm3s);
    self->setpoint_cm = cfg->setpoint.h2_cm;
    self->telemetry.h1_cm = NAN;
    self->telemetry.h2_cm = NAN;
    self->telemetry.q_pump_fb_cm3s = NAN;
    tank_error_clear(err);
    return CONTROLLER_OK;
}

void controller_on_heartbeat(controller_t *self, supervisor_node_t node, uint8_t nmt_state, bool fault,
                             uint64_t now_us)
{
    supervisor_on_heartbeat(&self->sup, node, nmt_state, fault, now_us);
}

void controller_on_level(controller_t *self, int tank, double level_cm, uint8_t flags, e2e_verdict_t verdict,
                         uint64_t now_us)
{
    (void)supervisor_on_level(&self->sup, tank, level_cm, flags, verdict, now_us);
    /* The monitor sees every reading that passed E2E (or has none: UNPROTECTED), as received (the supervisor
     * keeps only the usable). */
    if ((tank == 1 || tank == 2) &&
        (verdict == E2E_OK || verdict == E2E_INITIAL || verdict == E2E_UNPROTECTED)) {
        self->reading_cm[tank - 1] = level_cm;
        self->reading_usable[tank - 1] =
            (flags & (SUPERVISOR_LEVEL_SENSOR_FAULT | SUPERVISOR_LEVEL_NOT_READY |
                      SUPERVISOR_LEVEL_UNDER_RANGE)) == 0 &&
            isfinite(level_cm);
    }
}

void controller_on_pump_fb(controller_t *self, double flow_cm3s, uint8_t state, uint8_t faults,
                           uint8_t sync_echo, e2e_verdict_t verdict, uint64_t now_us)
{
    if (supervisor_on_pump_fb(&self->sup, flow_cm3s, state, faults, verdict, now_us)) {
        self->sync_echo = sync_echo;
        self->have_echo = true;
    }
}

void controller_on_bad_frame(controller_t *self, supervisor_stream_t stream)
{
    supervisor_on_bad_frame(&self->sup, stream);
}

controller_status_t controller_request_setpoint(controller_t *self, double h2_cm, controller_report_t *done,
                                                tank_error_t *err)
{
    tank_error_t reason;
    if (controller_setpoint_check(&self->cfg, h2_cm, &reason) != CONTROLLER_CONFIG_OK) {
        self->setpoint_rejected = true;
        self->stats.setpoints_rejected++;
        tank_error_set(err, "setpoint rejected, keeping %.4g cm: %s", self->setpoint_cm, reason.message);
        return refuse(done, CONTROLLER_ERR_SETPOINT);
    }
    report(done, "setpoint %.4g cm -> %.4g cm", self->setpoint_cm, h2_cm);
    tank_error_clear(err);
    self->setpoint_cm = h2_cm;
    self->setpoint_rejected = false;
    self->stats.setpoints_accepted++;
    return CONTROLLER_OK;
}

static const char *algorithm_name(controller_algorithm_t a)
{
    switch (a) {
    case CONTROLLER_ALGORITHM_PID:
        return "pid";
    case CONTROLLER_ALGORITHM_FUZZY:
        return "fuzzy";
    case CONTROLLER_ALGORITHM_SCHEDULED_PID:
        return "scheduled_pid";
    }
    return "?";
}

/* Starts algorithm a so that its next update with (r, y) outputs u (bumpless start/switch); with the
 * feedforward on, the algorithm starts at u minus the feedforward of r. */
static bool algorithm_reset(controller_t *self, controller_algorithm_t a, double r, double y, double u)
{
    if (self->cfg.control.feedforward) {
        u -= feedforward_prepare(self, a, r);
    }
    if (!schedule_apply(self, a, y, PID_RETUNE_KEEP_INTEGRAL)) {
        return false;
    }
    if (a == CONTROLLER_ALGORITHM_FUZZY) {
        return fuzzy_pid_reset(&self->fuzzy, r, y, u) == FUZZY_PID_OK;
    }
    if (a == CONTROLLER_ALGORITHM_SCHEDULED_PID) {
        return pid_reset(&self->sched_pid, r, y, u) == PID_OK;
    }
    return pid_reset(&self->pid, r, y, u) == PID_OK;
}

controller_status_t controller_request_algorithm(controller_t *self, int algorithm, controller_report_t *done,
                                                 tank_error_t *err)
{
    if (algorithm != CONTROLLER_ALGORITHM_PID && algorithm != CONTROLLER_ALGORITHM_FUZZY &&
        algorithm != CONTROLLER_ALGORITHM_SCHEDULED_PID) {
        tank_error_set(err, "unknown algorithm %d; allowed: 0 (pid), 1 (fuzzy), 2 (scheduled_pid)",
                       algorithm);
        return refuse(done, CONTROLLER_ERR_ALGORITHM);
    }
    const controller_algorithm_t next = (controller_algorithm_t)algorithm;
    tank_error_clear(err);
    if (next == self->algorithm) {
        report(done, "algorithm %s already active", algorithm_name(next));
        return CONTROLLER_OK;
    }
    if (supervisor_state(&self->sup) == SUPERVISOR_RUN) {
        const double y = supervisor_level_cm(&self->sup, 2);
        if (!algorithm_reset(self, next, self->setpoint_cm, y, self->u_applied)) {
            supervisor_trip(&self->sup, CTRL_FAULT_ALGORITHM);
            tank_error_set(err, "algorithm %s could not start at the current output: ALGORITHM fault",
                           algorithm_name(next));
            return refuse(done, CONTROLLER_ERR_ALGORITHM_START);
        }
    }
    report(done, "algorithm %s -> %s (bumpless, from %.4g cm^3/s)", algorithm_name(self->algorithm),
           algorithm_name(next), self->u_applied);
    self->algorithm = next;
    self->stats.algorithm_switches++;
    return CONTROLLER_OK;
}

controller_status_t controller_request_reset(controller_t *self, uint64_t now_us, controller_report_t *done,
                                             tank_error_t *err)
{
    const uint32_t cause = self->sup.safe_cause; /* cleared by an accepted reset */
    if (supervisor_request_reset(&self->sup, now_us, err) != SUPERVISOR_OK) {
        return refuse(done, CONTROLLER_ERR_RESET);
    }
    char names[256];
    report(done, "reset accepted: SAFE (cause %s) -> WAIT_FOR_NODES",
           supervisor_fault_names(cause, names, sizeof names));
    return CONTROLLER_OK;
}

controller_status_t controller_command(controller_t *self, const controller_command_t *cmd, uint64_t now_us,
                                       controller_report_t *done, tank_error_t *err)
{
    switch (cmd->kind) {
    case CONTROLLER_CMD_SETPOINT:
        return controller_request_setpoint(self, cmd->setpoint_cm, done, err);
    case CONTROLLER_CMD_RESET:
        return controller_request_reset(self, now_us, done, err);
    case CONTROLLER_CMD_ALGORITHM:
        return controller_request_algorithm(self, cmd->algorithm, done, err);
    case CONTROLLER_CMD_MODE:
        return controller_request_mode(self, cmd->mode, done, err);
    case CONTROLLER_CMD_MANUAL_Q:
        return controller_request_manual_flow(self, cmd->flow_cm3s, done, err);
    }
    tank_error_set(err, "unknown command kind %d", (int)cmd->kind);
    return refuse(done, CONTROLLER_ERR_COMMAND);
}

controller_status_t controller_on_command_frame(controller_t *self, const controller_command_t *cmd,
                                                e2e_verdict_t verdict, uint64_t now_us,
                                                controller_report_t *done, tank_error_t *err)
{
    if (verdict != E2E_INITIAL && verdict != E2E_OK && verdict != E2E_WRONG_SEQUENCE) {
        tank_error_set(err, "dropped: E2E %s", e2e_verdict_name(verdict));
        return refuse(done, CONTROLLER_ERR_DROPPED);
    }
    return controller_command(self, cmd, now_us, done, err);
}

controller_status_t controller_apply_event(controller_t *self, const tank_config_event_t *event,
                                           uint64_t now_us, controller_report_t *done, tank_error_t *err)
{
    controller_command_t cmd = {.kind = CONTROLLER_CMD_SETPOINT};
    if (tank_config_key_is(event->key, "setpoint", "h2")) {
        cmd.setpoint_cm = event->value.d;
        return controller_command(self, &cmd, now_us, done, err);
    }
    if (tank_config_key_is(event->key, "control", "algorithm")) {
        cmd = (controller_command_t){.kind = CONTROLLER_CMD_ALGORITHM, .algorithm = event->value.e};
        return controller_command(self, &cmd, now_us, done, err);
    }
    if (tank_config_key_is(event->key, "control", "mode")) {
        cmd = (controller_command_t){.kind = CONTROLLER_CMD_MODE, .mode = event->value.e};
        return controller_command(self, &cmd, now_us, done, err);
    }
    if (tank_config_key_is(event->key, "manual", "q")) {
        cmd = (controller_command_t){.kind = CONTROLLER_CMD_MANUAL_Q, .flow_cm3s = event->value.d};
        return controller_command(self, &cmd, now_us, done, err);
    }
    if (tank_config_key_is(event->key, "supervisor", "reset")) {
        if (!event->value.b) {
            report(done, "supervisor.reset 0: nothing to do");
            tank_error_clear(err);
            return CONTROLLER_OK;
        }
        cmd.kind = CONTROLLER_CMD_RESET;
        return controller_command(self, &cmd, now_us, done, err);
    }
    tank_error_set(err, "[%s] %s is not a controller run-time key", event->key->section, event->key->key);
    return refuse(done, CONTROLLER_ERR_COMMAND);
}

/* ---- manual mode and relay autotuning (docs/autotune.md) ---- */

static const char *mode_name(controller_mode_t m)
{
    switch (m) {
    case CONTROLLER_MODE_AUTO:
        return "auto";
    case CONTROLLER_MODE_MANUAL:
        return "manual";
    case CONTROLLER_MODE_AUTOTUNE:
        return "autotune";
    }
    return "?";
}

/* Starts a relay test around the setpoint with the bias bias_cm3s; false (err says why) if it cannot. */
static bool tune_start(controller_t *self, double bias_cm3s, tank_error_t *err)
{
    const controller_autotune_config_t *a = &self->cfg.autotune;
    relay_tune_config_t rc;
    relay_tune_default_config(&rc);
    rc.dt_s = self->cfg.time.period_s;
    rc.y0_cm = self->setpoint_cm;
    rc.bias_cm3s = bias_cm3s;
    rc.d_cm3s = a->d_cm3s;
    rc.hysteresis_cm = a->hysteresis_cm;
    rc.out_min_cm3s = 0.0;
    rc.out_max_cm3s = self->cfg.pump.q_max_cm3s;
    rc.level_min_cm = a->level_min_cm;
    rc.level_max_cm = a->level_max_cm;
    rc.amplitude_max_cm = a->amplitude_max_cm;
    rc.cycles = (int)a->cycles;
    rc.tolerance = a->tolerance;
    rc.timeout_s = a->timeout_s;
    rc.adapt_bias = true;
    rc.gain_from_bias = a->gain == CONTROLLER_AUTOTUNE_GAIN_BIAS;
    rc.process_gain = a->process_gain;
    rc.simc_tau_c_factor = a->tau_c_factor;
    if (relay_tune_init(&self->tune, &rc, err) != RELAY_TUNE_OK) {
        return false;
    }
    self->tune_running = true;
    tank_error_clear(&self->tune_why);
    return true;
}

/* A test ended (result or not): count it for the log; without a result keep why. */
static void tune_ended(controller_t *self, const char *why)
{
    self->tune_running = false;
    self->tune_ends++;
    if (why != NULL) {
        tank_error_set(&self->tune_why, "%s", why);
    }
}

/* Hands over after the test: the PID with the rule's gains (after = pid and a result), else manual mode at
 * the bias. */
static void tune_hand_over(controller_t *self, double r, double y)
{
    const double bias = relay_tune_result(&self->tune)->bias_cm3s;
    relay_tune_gains_t g;
    if (self->cfg.autotune.after == CONTROLLER_AUTOTUNE_AFTER_PID &&
        relay_tune_phase(&self->tune) == RELAY_TUNE_DONE &&
        relay_tune_gains(&self->tune, (relay_tune_rule_t)self->cfg.autotune.rule, &g) == RELAY_TUNE_OK) {
        const pid_gains_t pg = {.kp = g.kp, .ki = g.ki, .kd = g.kd};
        /* algorithm_reset: with control.feedforward the PID starts at the bias minus the feedforward. */
        if (pid_set_gains(&self->pid, &pg, PID_RETUNE_KEEP_INTEGRAL) == PID_OK &&
            algorithm_reset(self, CONTROLLER_ALGORITHM_PID, r, y, bias)) {
            self->algorithm = CONTROLLER_ALGORITHM_PID;
            self->mode = CONTROLLER_MODE_AUTO;
            return;
        }
    }
    self->manual_q = bias;
    self->mode = CONTROLLER_MODE_MANUAL;
}

/* The supervisor took the pump (interlock, SAFE): a running test ends without a result and manual mode
 * holds its bias once the pump is back. */
static void tune_interrupt(controller_t *self, const char *cause)
{
    if (!self->tune_running) {
        return;
    }
    (void)relay_tune_stop(&self->tune);
    tune_ended(self, cause);
    self->manual_q = relay_tune_result(&self->tune)->bias_cm3s;
    self->mode = CONTROLLER_MODE_MANUAL;
}

/* Entering RUN at the start flow u0: a run in autotune mode starts its test there. */
static void mode_enter_run(controller_t *self, double u0)
{
    if (self->mode != CONTROLLER_MODE_AUTOTUNE) {
        return;
    }
    tank_error_t why;
    if (!tune_start(self, u0, &why)) {
        tune_ended(self, why.message);
        self->manual_q = u0;
        self->mode = CONTROLLER_MODE_MANUAL;
    }
}

/* Output of manual or autotune mode; false on an error of the test (ALGORITHM fault). */
static bool mode_update(controller_t *self, double r, double y, double *u)
{
    controller_telemetry_t *t = &self->telemetry;
    t->gains = pid_get_gains(&self->pid);
    memset(&t->terms, 0, sizeof t->terms);
    if (self->mode == CONTROLLER_MODE_MANUAL) {
        *u = fmin(fmax(self->manual_q, 0.0), self->cfg.pump.q_max_cm3s);
        t->terms.output = *u;
        t->terms.unlimited = self->manual_q;
        return true;
    }
    tank_error_t why;
    const relay_tune_status_t st = relay_tune_update(&self->tune, y, u, &why);
    t->terms.output = *u;
    t->terms.unlimited = *u;
    if (st == RELAY_TUNE_ERR_INPUT || st == RELAY_TUNE_ERR_NULL) {
        return false;
    }
    if (relay_tune_phase(&self->tune) != RELAY_TUNE_RUNNING) {
        tune_ended(self, st == RELAY_TUNE_OK ? NULL : why.message);
        tune_hand_over(self, r, y);
    }
    return true;
}

controller_status_t controller_request_mode(controller_t *self, int mode, controller_report_t *done,
                                            tank_error_t *err)
{
    if (mode != CONTROLLER_MODE_AUTO && mode != CONTROLLER_MODE_MANUAL && mode != CONTROLLER_MODE_AUTOTUNE) {
        tank_error_set(err, "unknown mode %d; allowed: 0 (auto), 1 (manual), 2 (autotune)", mode);
        return refuse(done, CONTROLLER_ERR_MODE);
    }
    const controller_mode_t next = (controller_mode_t)mode;
    if (next == self->mode) {
        tank_error_clear(err);
        report(done, "mode %s already active", mode_name(next));
        return CONTROLLER_OK;
    }
    const bool run = supervisor_state(&self->sup) == SUPERVISOR_RUN;
    const double y = supervisor_level_cm(&self->sup, 2);
    if (next == CONTROLLER_MODE_AUTOTUNE && run) {
        tank_error_t why;
        if (!tune_start(self, self->u_applied, &why)) {
            tank_error_set(err, "mode autotune refused, keeping %s: %s", mode_name(self->mode), why.message);
            return refuse(done, CONTROLLER_ERR_MODE);
        }
    }
    if (next == CONTROLLER_MODE_AUTO && run &&
        !algorithm_reset(self, self->algorithm, self->setpoint_cm, y, self->u_applied)) {
        supervisor_trip(&self->sup, CTRL_FAULT_ALGORITHM);
        tank_error_set(err, "algorithm %s could not start at the current output: ALGORITHM fault",
                       algorithm_name(self->algorithm));
        return refuse(done, CONTROLLER_ERR_ALGORITHM_START);
    }
    if (self->mode == CONTROLLER_MODE_AUTOTUNE && self->tune_running) {
        (void)relay_tune_stop(&self->tune);
        tune_ended(self, "stopped by a mode change");
    }
    if (next == CONTROLLER_MODE_MANUAL && run) {
        self->manual_q = self->u_applied;
    }
    tank_error_clear(err);
    report(done, "mode %s -> %s (bumpless, from %.4g cm^3/s)", mode_name(self->mode), mode_name(next),
           self->u_applied);
    self->mode = next;
    return CONTROLLER_OK;
}

controller_status_t controller_request_manual_flow(controller_t *self, double flow_cm3s,
                                                   controller_report_t *done, tank_error_t *err)
{
    if (!(isfinite(flow_cm3s) && flow_cm3s >= 0.0 && flow_cm3s <= self->cfg.pump.q_max_cm3s)) {
        tank_error_set(err,
                       "manual flow %.4g cm^3/s refused, keeping %.4g: allowed 0 .. %.4g cm^3/s (pump.q_max)",
                       flow_cm3s, self->manual_q, self->cfg.pump.q_max_cm3s);
        return refuse(done, CONTROLLER_ERR_MANUAL_Q);
    }
    report(done, "manual flow %.4g -> %.4g cm^3/s%s", self->manual_q, flow_cm3s,
           self->mode == CONTROLLER_MODE_MANUAL ? "" : " (kept: not in manual mode)");
    self->manual_q = flow_cm3s;
    tank_error_clear(err);
    return CONTROLLER_OK;
}

void controller_note_stall(controller_t *self)
{
    supervisor_trip(&self->sup, CTRL_FAULT_STALL);
}

void controller_note_lockstep_timeout(controller_t *self)
{
    self->stats.lockstep_timeouts++;
    supervisor_warn(&self->sup, CTRL_FAULT_LOCKSTEP_TIMEOUT);
}

/* Counts a frame the bus did not take; *step becomes CONTROLLER_ERR_BUS once the bus said it is gone. */
static void sent(controller_t *self, controller_status_t rc, controller_status_t *step)
{
    if (rc != CONTROLLER_OK) {
        self->tx_error = true;
        self->stats.tx_errors++;
    }
    if (rc == CONTROLLER_ERR_BUS) {
        *step = CONTROLLER_ERR_BUS;
    }
}

/* The active algorithm's output with the feedforward of r added: the algorithm's range is shifted by it
 * (feedforward_prepare), so the sum stays in 0 .. q_max; the clamp only removes round-off. */
static bool algorithm_update_ff(controller_t *self, double r, double y, double *u);

/* Output of the active algorithm for (r, y); false on an algorithm error. */
static bool algorithm_update(controller_t *self, double r, double y, double *u)
{
    controller_telemetry_t *t = &self->telemetry;
    if (self->algorithm == CONTROLLER_ALGORITHM_SCHEDULED_PID) {
        if (!schedule_apply(self, self->algorithm, y, PID_RETUNE_BUMPLESS) ||
            pid_update(&self->sched_pid, r, y, u) != PID_OK) {
            return false;
        }
        t->gains = pid_get_gains(&self->sched_pid);
        t->terms = pid_last_terms(&self->sched_pid);
        return true;
    }
    if (self->algorithm == CONTROLLER_ALGORITHM_FUZZY) {
        if (!schedule_apply(self, self->algorithm, y, PID_RETUNE_BUMPLESS)) {
            return false;
        }
        fuzzy_pid_info_t info;
        if (fuzzy_pid_update(&self->fuzzy, r, y, u, &info) != FUZZY_PID_OK) {
            return false;
        }
        t->gains = info.gains;
        t->terms = info.terms;
        return true;
    }
    if (pid_update(&self->pid, r, y, u) != PID_OK) {
        return false;
    }
    t->gains = pid_get_gains(&self->pid);
    t->terms = pid_last_terms(&self->pid);
    return true;
}

static bool algorithm_update_ff(controller_t *self, double r, double y, double *u)
{
    const double ff = feedforward_prepare(self, self->algorithm, r);
    double u_fb = 0.0;
    if (!algorithm_update(self, r, y, &u_fb)) {
        return false;
    }
    *u = fmin(fmax(ff + u_fb, 0.0), self->cfg.pump.q_max_cm3s);
    return true;
}

static void algorithm_track(controller_t *self, double u)
{
    if (self->cfg.control.feedforward) {
        u -= feedforward_prepare(self, self->algorithm, self->setpoint_cm);
    }
    /* Tracking a finite value in range cannot fail. */
    if (self->algorithm == CONTROLLER_ALGORITHM_FUZZY) {
        (void)fuzzy_pid_track(&self->fuzzy, u);
    } else if (self->algorithm == CONTROLLER_ALGORITHM_SCHEDULED_PID) {
        (void)pid_track(&self->sched_pid, u);
    } else {
        (void)pid_track(&self->pid, u);
    }
}

/* The level monitor on this period's readings and last period's command: in RUN its findings trip (latched
 * until a reset, so a reading that comes and goes still ends in SAFE); outside RUN it starts again, so that a
 * reset or a start never meets a residual of the time before. */
static void monitor_step(controller_t *self)
{
    if (supervisor_state(&self->sup) != SUPERVISOR_RUN) {
        level_monitor_restart(&self->monitor);
        return;
    }
    const level_monitor_input_t in = {
        .level_cm = {self->reading_cm[0], self->reading_cm[1]},
        .usable = {self->reading_usable[0], self->reading_usable[1]},
        .q_cmd_cm3s = self->q_expected,
        .q_fb_cm3s = self->sup.pump_fb_cm3s,
    };
    const uint32_t bits = level_monitor_step(&self->monitor, &in);
    if (bits != 0) {
        supervisor_trip(&self->sup, bits);
    }
}

controller_status_t controller_step(controller_t *self, uint64_t now_us)
{
    controller_status_t result = CONTROLLER_OK;
    if (self->setpoint_rejected) {
        supervisor_warn(&self->sup, CTRL_FAULT_SETPOINT_REJECTED);
    }
    if (self->tx_error) {
        supervisor_warn(&self->sup, CTRL_FAULT_TX_ERROR);
        self->tx_error = false;
    }
    monitor_step(self);
    supervisor_output_t out;
    supervisor_step(&self->sup, now_us, &out);
    const double r = self->setpoint_cm;
    const double y = supervisor_level_cm(&self->sup, 2);
    if (out.entered_run) {
        const double u0 =
            self->cfg.control.start == CONTROLLER_START_STEADY
                ? fmin(controller_config_steady_flow_cm3s(&self->cfg.rig, y), self->cfg.pump.q_max_cm3s)
                : 0.0;
        if (!algorithm_reset(self, self->algorithm, r, y, u0)) {
            supervisor_trip(&self->sup, CTRL_FAULT_ALGORITHM);
        }
        mode_enter_run(self, u0);
    }
    double u = 0.0;
    bool enable = false;
    if (out.pump_allowed) {
        const bool ok = self->mode != CONTROLLER_MODE_AUTO ? mode_update(self, r, y, &u)
                        : self->cfg.control.feedforward    ? algorithm_update_ff(self, r, y, &u)
                                                           : algorithm_update(self, r, y, &u);
        if (ok) {
            enable = true;
        } else {
            /* Shown at once; the supervisor goes to SAFE at the next step. */
            supervisor_trip(&self->sup, CTRL_FAULT_ALGORITHM);
            out.fault_bits |= CTRL_FAULT_ALGORITHM;
            u = 0.0;
        }
    } else if (out.state == SUPERVISOR_RUN) {
        /* High-high interlock: pump off, the algorithm follows the applied 0 (no windup). */
        algorithm_track(self, 0.0);
        tune_interrupt(self, "relay test ended by the high-high interlock (pump forced off)");
    } else {
        tune_interrupt(self, "relay test ended: the supervisor left RUN");
    }
    /* The algorithms clamp with comparisons a NaN passes: nothing but a finite flow in range goes out. */
    if (!(isfinite(u) && u >= 0.0 && u <= self->cfg.pump.q_max_cm3s)) {
        supervisor_trip(&self->sup, CTRL_FAULT_OUTPUT_INVALID);
        out.fault_bits |= CTRL_FAULT_OUTPUT_INVALID;
        u = 0.0;
        enable = false;
    }
    self->u_applied = u;
    /* The algorithm's flow is what the drive must deliver: its command comes from the inverse pump curve,
     * and the checks expect what the curve delivers for that command (identical without a curve). */
    const double cmd = pump_curve_command(&self->curve, u);
    self->q_expected = pump_curve_flow(&self->curve, cmd);
    supervisor_commanded(&self->sup, self->q_expected);
    const bool safe_mode = out.state == SUPERVISOR_SAFE;
    const controller_status_t pump_sent = self->bus.send_pump_cmd(self->bus.user, cmd, enable, safe_mode);
    if (pump_sent == CONTROLLER_ERR_OUTPUT) {
        /* The bus sent pump-off instead of a command it could not encode. */
        supervisor_trip(&self->sup, CTRL_FAULT_OUTPUT_INVALID);
        out.fault_bits |= CTRL_FAULT_OUTPUT_INVALID;
        self->u_applied = 0.0;
        self->q_expected = 0.0;
        u = 0.0;
        enable = false;
    }
    sent(self, pump_sent == CONTROLLER_ERR_OUTPUT ? CONTROLLER_OK : pump_sent, &result);
    if (out.emcy.pending) {
        sent(self, self->bus.send_emcy(self->bus.user, out.emcy.code, out.emcy.severity, out.emcy.info),
             &result);
    }
    sent(self,
         self->bus.send_status(self->bus.user, (uint8_t)out.state, (uint8_t)self->algorithm, r,
                               out.fault_bits),
         &result);
    if (now_us >= self->next_heartbeat_us) {
        sent(self, self->bus.send_heartbeat(self->bus.user, CONTROLLER_NMT_OPERATIONAL, safe_mode), &result);
        while (self->next_heartbeat_us <= now_us) {
            self->next_heartbeat_us += CONTROLLER_HEARTBEAT_US;
        }
    }
    const uint8_t counter = (uint8_t)(self->cycle & 0xFFu);
    self->have_sync = true;
    self->sync_sent = counter;
    /* Only a PUMP_FB received after this SYNC answers it: an old echo matches the 8-bit counter again 256
     * periods later. */
    self->have_echo = false;
    sent(self, self->bus.send_sync(self->bus.user, counter), &result);

    controller_telemetry_t *t = &self->telemetry;
    t->t_us = now_us;
    t->cycle = self->cycle;
    t->setpoint_cm = r;
    t->h1_cm = supervisor_level_cm(&self->sup, 1);
    t->h2_cm = y;
    t->error_cm = r - y;
    t->q_cmd_cm3s = u;
    t->q_pump_fb_cm3s = self->sup.pump_fb_cm3s;
    if (!enable) {
        t->gains = self->algorithm == CONTROLLER_ALGORITHM_FUZZY           ? self->fuzzy.last.gains
                   : self->algorithm == CONTROLLER_ALGORITHM_SCHEDULED_PID ? pid_get_gains(&self->sched_pid)
                                                                           : pid_get_gains(&self->pid);
        memset(&t->terms, 0, sizeof t->terms);
    }
    t->state = out.state;
    t->algorithm = self->algorithm;
    t->pump_enable = enable;
    t->fault_bits = out.fault_bits;
    t->safe_cause = out.safe_cause;
    t->fuzzy_no_rule = self->fuzzy.stats.no_rule_active;
    t->mode = self->mode;
    t->tune_phase = relay_tune_phase(&self->tune);
    t->tune_ends = self->tune_ends;
    self->cycle++;
    return result;
}

controller_status_t controller_shutdown(controller_t *self)
{
    self->u_applied = 0.0;
    self->q_expected = 0.0;
    return self->bus.send_pump_cmd(self->bus.user, 0.0, false, true);
}

bool controller_lockstep_done(const controller_t *self)
{
    return self->have_sync && self->have_echo && self->sync_echo == self->sync_sent;
}
