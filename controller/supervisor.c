#include "supervisor.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* The name of every CTRL_FAULT_* bit (its name in controller_status_t.lcm without FAULT_). */
#define FAULT_NAME(name)                                                                                     \
    {                                                                                                        \
        CTRL_FAULT_##name, #name                                                                             \
    }
static const struct {
    uint32_t bit;
    const char *name;
} fault_names[] = {
    FAULT_NAME(LEVEL1_TIMEOUT),
    FAULT_NAME(LEVEL2_TIMEOUT),
    FAULT_NAME(PUMP_FB_TIMEOUT),
    FAULT_NAME(E2E_LEVEL1),
    FAULT_NAME(E2E_LEVEL2),
    FAULT_NAME(E2E_PUMP_FB),
    FAULT_NAME(HB_PUMP),
    FAULT_NAME(HB_LEVEL1),
    FAULT_NAME(HB_LEVEL2),
    FAULT_NAME(PUMP_FEEDBACK),
    FAULT_NAME(PUMP_FAULT),
    FAULT_NAME(SENSOR1_FAULT),
    FAULT_NAME(SENSOR2_FAULT),
    FAULT_NAME(HIGH_HIGH_PERSIST),
    FAULT_NAME(ALGORITHM),
    FAULT_NAME(HIGH_HIGH),
    FAULT_NAME(LOW_LOW1),
    FAULT_NAME(SETPOINT_REJECTED),
    FAULT_NAME(NODE_FLAG),
    FAULT_NAME(E2E_ERRORS),
    FAULT_NAME(LOCKSTEP_TIMEOUT),
    FAULT_NAME(TX_ERROR),
    FAULT_NAME(STALL),
    FAULT_NAME(OUTPUT_INVALID),
    FAULT_NAME(LEVEL1_IMPLAUSIBLE),
    FAULT_NAME(LEVEL2_IMPLAUSIBLE),
    FAULT_NAME(MODEL_RESIDUAL),
    FAULT_NAME(DUPLICATE_NODE),
    FAULT_NAME(REMOTE_REFUSED),
    FAULT_NAME(HH_SWITCH),
    FAULT_NAME(BUS_ERROR),
};
#undef FAULT_NAME

static const char *fault_name(uint32_t bit)
{
    for (size_t i = 0; i < sizeof fault_names / sizeof fault_names[0]; ++i) {
        if (fault_names[i].bit == bit) {
            return fault_names[i].name;
        }
    }
    return "UNKNOWN";
}

static bool positive(double x)
{
    return isfinite(x) && x > 0.0;
}

supervisor_status_t supervisor_init(supervisor_t *self, const supervisor_config_t *cfg)
{
    if (cfg->e2e_error_budget == 0 || !isfinite(cfg->e2e_leak_per_s) || cfg->e2e_leak_per_s < 0.0 ||
        cfg->duplicate_limit == 0 || cfg->rate_window_us == 0 || !positive(cfg->max_frames_per_period)) {
        return SUPERVISOR_ERR_CONFIG;
    }
    if (cfg->level_timeout_us == 0 || cfg->switch_timeout_us == 0 || cfg->pump_fb_timeout_us == 0 ||
        cfg->heartbeat_timeout_us == 0 || cfg->e2e_error_limit == 0 || !positive(cfg->high_high_cm) ||
        !isfinite(cfg->hh_hysteresis_cm) || cfg->hh_hysteresis_cm < 0.0 ||
        cfg->hh_hysteresis_cm >= cfg->high_high_cm || !isfinite(cfg->low_low1_cm) || cfg->low_low1_cm < 0.0 ||
        !positive(cfg->fb_tolerance_cm3s) || !isfinite(cfg->pump_lag_s) || cfg->pump_lag_s < 0.0 ||
        !positive(cfg->period_s) || cfg->hh_window_us == 0 || cfg->hh_window_us < cfg->hh_trip_us ||
        !isfinite(cfg->fb_lag_uncertainty) || cfg->fb_lag_uncertainty < 0.0 ||
        !isfinite(cfg->fb_gain_uncertainty) || cfg->fb_gain_uncertainty < 0.0 ||
        cfg->fb_gain_uncertainty >= 0.9 || cfg->fb_lag_uncertainty >= 0.9 ||
        (cfg->hh_predict && (!positive(cfg->area1_cm2) || !isfinite(cfg->a1) || cfg->a1 < 0.0 ||
                             !isfinite(cfg->a3) || cfg->a3 < 0.0 || !isfinite(cfg->hh_uncertainty) ||
                             cfg->hh_uncertainty < 0.0 || cfg->hh_uncertainty >= 0.9))) {
        return SUPERVISOR_ERR_CONFIG;
    }
    memset(self, 0, sizeof *self);
    self->cfg = *cfg;
    self->state = SUPERVISOR_INIT;
    self->level_cm[0] = NAN;
    self->level_cm[1] = NAN;
    self->pump_fb_cm3s = NAN;
    return SUPERVISOR_OK;
}

void supervisor_on_heartbeat(supervisor_t *self, supervisor_node_t node, uint8_t nmt_state, bool fault_flag,
                             uint64_t now_us)
{
    if ((unsigned)node >= SUPERVISOR_NODE_COUNT) {
        return;
    }
    supervisor_node_state_t *n = &self->nodes[node];
    n->seen = true;
    n->last_us = now_us;
    n->nmt_state = nmt_state;
    n->fault_flag = fault_flag;
}

void supervisor_on_node_info(supervisor_t *self, supervisor_node_t node, bool compatible)
{
    if ((unsigned)node < SUPERVISOR_NODE_COUNT) {
        self->nodes[node].foreign = !compatible;
    }
}

/* Applies the verdict rules to one stream; returns true if the data may be used. */
static bool stream_verdict(supervisor_t *self, supervisor_stream_t stream, e2e_verdict_t verdict)
{
    supervisor_stream_state_t *s = &self->streams[stream];
    switch (verdict) {
    case E2E_INITIAL:
    case E2E_OK:
    case E2E_UNPROTECTED: /* no E2E on this stream (a CiA 401 module): only timeouts and plausibility guard it
                           */
        s->consecutive_errors = 0;
        s->period_frames++;
        return true;
    case E2E_REPEATED:
    case E2E_WRONG_SEQUENCE:
    case E2E_CRC_ERROR:
        if (verdict != E2E_CRC_ERROR) {
            /* A good CRC: some sender made this frame, so it counts for the duplicate and rate checks. */
            s->period_frames++;
            s->period_seq_error = true;
        }
        s->consecutive_errors++;
        s->error_level += 1.0;
        s->error_this_period = true;
        self->stats.e2e_errors[stream]++;
        return false;
    case E2E_NONE:
    case E2E_TIMEOUT:
    case E2E_VERDICT_COUNT:
        return false;
    }
    return false;
}

void supervisor_on_bad_frame(supervisor_t *self, supervisor_stream_t stream)
{
    if ((unsigned)stream < SUPERVISOR_STREAM_COUNT) {
        (void)stream_verdict(self, stream, E2E_CRC_ERROR);
    }
}

bool supervisor_on_level(supervisor_t *self, int tank, double level_cm, uint8_t flags, e2e_verdict_t verdict,
                         uint64_t now_us)
{
    if (tank != 1 && tank != 2) {
        return false;
    }
    const supervisor_stream_t stream = tank == 1 ? SUPERVISOR_STREAM_LEVEL1 : SUPERVISOR_STREAM_LEVEL2;
    if (!stream_verdict(self, stream, verdict)) {
        return false;
    }
    self->level_flags[tank - 1] = flags;
    if ((flags &
         (SUPERVISOR_LEVEL_SENSOR_FAULT | SUPERVISOR_LEVEL_NOT_READY | SUPERVISOR_LEVEL_UNDER_RANGE)) != 0 ||
        !isfinite(level_cm)) {
        return false;
    }
    self->level_cm[tank - 1] = level_cm;
    self->streams[stream].have_valid = true;
    self->streams[stream].last_valid_us = now_us;
    return true;
}

bool supervisor_on_level_switch(supervisor_t *self, uint8_t tank1, uint8_t tank2, bool not_ready,
                                e2e_verdict_t verdict, uint64_t now_us)
{
    if (!stream_verdict(self, SUPERVISOR_STREAM_SWITCH, verdict) || not_ready) {
        return false;
    }
    self->switch_state[0] = tank1;
    self->switch_state[1] = tank2;
    self->streams[SUPERVISOR_STREAM_SWITCH].have_valid = true;
    self->streams[SUPERVISOR_STREAM_SWITCH].last_valid_us = now_us;
    return true;
}

/* A switch that is not HEALTHY (tripped, in fault, or a state the decoder would have refused). */
static bool switch_not_healthy(const supervisor_t *self)
{
    return self->streams[SUPERVISOR_STREAM_SWITCH].have_valid &&
           (self->switch_state[0] != SUPERVISOR_SWITCH_HEALTHY ||
            self->switch_state[1] != SUPERVISOR_SWITCH_HEALTHY);
}

static bool drive_interlocked(const supervisor_t *self)
{
    return self->streams[SUPERVISOR_STREAM_PUMP_FB].have_valid &&
           self->pump_state == SUPERVISOR_PUMP_STATE_INTERLOCK;
}

bool supervisor_on_pump_fb(supervisor_t *self, double flow_cm3s, uint8_t state, uint8_t faults,
                           e2e_verdict_t verdict, uint64_t now_us)
{
    if (!stream_verdict(self, SUPERVISOR_STREAM_PUMP_FB, verdict) || !isfinite(flow_cm3s)) {
        return false;
    }
    supervisor_stream_state_t *s = &self->streams[SUPERVISOR_STREAM_PUMP_FB];
    s->have_valid = true;
    s->last_valid_us = now_us;
    self->fb_due = false;
    self->pump_fb_cm3s = flow_cm3s;
    self->pump_state = state;
    self->pump_faults = faults;
    if (!self->have_lagged) {
        /* The drive may already deliver flow when supervision starts: follow it from there. */
        self->q_lagged_cm3s = flow_cm3s;
        self->q_fast_cm3s = flow_cm3s;
        self->q_slow_cm3s = flow_cm3s;
        self->have_lagged = true;
    }
    /* A drive that delivers (1 -+ fb_gain_uncertainty) times its command is off-nominal, not faulty. */
    const double g = self->cfg.fb_gain_uncertainty;
    const double lo = (1.0 - g) * fmin(self->q_fast_cm3s, self->q_slow_cm3s) - self->cfg.fb_tolerance_cm3s;
    const double hi = (1.0 + g) * fmax(self->q_fast_cm3s, self->q_slow_cm3s) + self->cfg.fb_tolerance_cm3s;
    if (flow_cm3s < lo || flow_cm3s > hi) {
        if (!self->mismatch) {
            self->mismatch = true;
            self->mismatch_since_us = now_us;
        }
    } else {
        self->mismatch = false;
    }
    return true;
}

void supervisor_commanded(supervisor_t *self, double q_cmd_cm3s)
{
    if (!self->have_lagged || !isfinite(q_cmd_cm3s)) {
        return;
    }
    /* Backward Euler of Tc dq/dt = q_cmd - q (the pump model, eq. (25)): stable for every period. */
    const double h = self->cfg.period_s;
    const double tc = self->cfg.pump_lag_s;
    const double du = self->cfg.fb_lag_uncertainty;
    self->q_lagged_cm3s += h / (tc + h) * (q_cmd_cm3s - self->q_lagged_cm3s);
    self->q_fast_cm3s += h / (tc * (1.0 - du) + h) * (q_cmd_cm3s - self->q_fast_cm3s);
    self->q_slow_cm3s += h / (tc * (1.0 + du) + h) * (q_cmd_cm3s - self->q_slow_cm3s);
}

void supervisor_trip(supervisor_t *self, uint32_t fault_bit)
{
    self->forced |= fault_bit & CTRL_FAULT_TRIP_MASK;
}

void supervisor_warn(supervisor_t *self, uint32_t warning_bits)
{
    self->warnings |= warning_bits & ~CTRL_FAULT_TRIP_MASK;
}

static bool expired(bool have, uint64_t last_us, uint64_t timeout_us, uint64_t now_us)
{
    return !have || (now_us > last_us && now_us - last_us > timeout_us);
}

static uint64_t hh_slot_us(const supervisor_t *self)
{
    const uint64_t slot = self->cfg.hh_window_us / SUPERVISOR_HH_SLOTS;
    return slot > 0 ? slot : 1;
}

/* Interlock time within the window ending at now_us (slots whose number is within the last window). */
static uint64_t hh_active_in_window(const supervisor_t *self, uint64_t now_us)
{
    const uint64_t current = now_us / hh_slot_us(self);
    uint64_t sum = 0;
    for (unsigned i = 0; i < SUPERVISOR_HH_SLOTS; i++) {
        if (self->hh_slot_index[i] + SUPERVISOR_HH_SLOTS > current && self->hh_slot_index[i] <= current) {
            sum += self->hh_active_us[i];
        }
    }
    return sum;
}

/* Books the time since the last step to the slot of now_us when the interlock held over it. */
static void hh_account(supervisor_t *self, uint64_t now_us)
{
    if (self->hh_have_last && self->interlock && now_us > self->hh_last_us) {
        const uint64_t current = now_us / hh_slot_us(self);
        const unsigned k = (unsigned)(current % SUPERVISOR_HH_SLOTS);
        if (self->hh_slot_index[k] != current) {
            self->hh_slot_index[k] = current;
            self->hh_active_us[k] = 0;
        }
        self->hh_active_us[k] += now_us - self->hh_last_us;
    }
    self->hh_last_us = now_us;
    self->hh_have_last = true;
}

uint32_t supervisor_conditions(const supervisor_t *self, uint64_t now_us)
{
    const supervisor_config_t *c = &self->cfg;
    static const uint32_t timeout_bits[SUPERVISOR_STREAM_COUNT] = {
        CTRL_FAULT_LEVEL1_TIMEOUT, CTRL_FAULT_LEVEL2_TIMEOUT, CTRL_FAULT_PUMP_FB_TIMEOUT,
        CTRL_FAULT_HH_SWITCH};
    static const uint32_t e2e_bits[SUPERVISOR_STREAM_COUNT] = {CTRL_FAULT_E2E_LEVEL1, CTRL_FAULT_E2E_LEVEL2,
                                                               CTRL_FAULT_E2E_PUMP_FB, CTRL_FAULT_HH_SWITCH};
    static const uint32_t hb_bits[SUPERVISOR_NODE_COUNT] = {CTRL_FAULT_HB_PUMP, CTRL_FAULT_HB_LEVEL1,
                                                            CTRL_FAULT_HB_LEVEL2, CTRL_FAULT_HH_SWITCH};
    uint32_t bits = self->forced;
    for (int i = 0; i < SUPERVISOR_STREAM_COUNT; i++) {
        const supervisor_stream_state_t *s = &self->streams[i];
        const bool stale =
            i == SUPERVISOR_STREAM_PUMP_FB
                ? !s->have_valid ||
                      (self->fb_due && expired(true, self->fb_due_since_us, c->pump_fb_timeout_us, now_us))
                : expired(s->have_valid, s->last_valid_us,
                          i == SUPERVISOR_STREAM_SWITCH ? c->switch_timeout_us : c->level_timeout_us, now_us);
        if (stale) {
            bits |= timeout_bits[i];
        }
        if (s->consecutive_errors >= c->e2e_error_limit || s->error_level >= (double)c->e2e_error_budget) {
            bits |= e2e_bits[i];
        }
        if (s->duplicate_level >= (double)c->duplicate_limit || s->rate_high) {
            bits |= CTRL_FAULT_DUPLICATE_NODE;
        }
    }
    for (int i = 0; i < SUPERVISOR_NODE_COUNT; i++) {
        const supervisor_node_state_t *n = &self->nodes[i];
        if (expired(n->seen, n->last_us, c->heartbeat_timeout_us, now_us) ||
            n->nmt_state != SUPERVISOR_NMT_OPERATIONAL || n->foreign) {
            bits |= hb_bits[i];
        } else if (n->fault_flag) {
            bits |= CTRL_FAULT_NODE_FLAG;
        }
    }
    if ((self->level_flags[0] & SUPERVISOR_LEVEL_SENSOR_FAULT) != 0) {
        bits |= CTRL_FAULT_SENSOR1_FAULT;
    }
    if ((self->level_flags[1] & SUPERVISOR_LEVEL_SENSOR_FAULT) != 0) {
        bits |= CTRL_FAULT_SENSOR2_FAULT;
    }
    /* Clamped to 0: a broken wire reads like an empty tank, so the reading is refused and the sensor is
     * implausible (a real empty tank reads 0 without the flag). */
    if ((self->level_flags[0] & SUPERVISOR_LEVEL_UNDER_RANGE) != 0) {
        bits |= CTRL_FAULT_LEVEL1_IMPLAUSIBLE;
    }
    if ((self->level_flags[1] & SUPERVISOR_LEVEL_UNDER_RANGE) != 0) {
        bits |= CTRL_FAULT_LEVEL2_IMPLAUSIBLE;
    }
    if (switch_not_healthy(self) || drive_interlocked(self)) {
        bits |= CTRL_FAULT_HH_SWITCH;
    }
    if (self->streams[SUPERVISOR_STREAM_PUMP_FB].have_valid &&
        (self->pump_faults != 0 || self->pump_state == SUPERVISOR_PUMP_STATE_FAULT)) {
        bits |= CTRL_FAULT_PUMP_FAULT;
    }
    if (self->mismatch && now_us >= self->mismatch_since_us &&
        now_us - self->mismatch_since_us >= c->fb_time_us) {
        bits |= CTRL_FAULT_PUMP_FEEDBACK;
    }
    if (self->interlock) {
        bits |= CTRL_FAULT_HIGH_HIGH;
        if (c->hh_trip_us == 0) {
            bits |= CTRL_FAULT_HIGH_HIGH_PERSIST;
        }
    }
    if (c->hh_trip_us > 0 && hh_active_in_window(self, now_us) >= c->hh_trip_us) {
        bits |= CTRL_FAULT_HIGH_HIGH_PERSIST;
    }
    if (isfinite(self->level_cm[0]) && self->level_cm[0] < c->low_low1_cm) {
        bits |= CTRL_FAULT_LOW_LOW1;
    }
    return bits;
}

static bool level_high(const supervisor_t *self, int i, double limit_cm)
{
    return (isfinite(self->level_cm[i]) && self->level_cm[i] >= limit_cm) ||
           (self->level_flags[i] & SUPERVISOR_LEVEL_OVER_RANGE) != 0;
}

static double sqrt_pos(double x)
{
    return x > 0.0 ? sqrt(x) : 0.0;
}

/* How far H1 can still rise on the flow in the pump lag once the command is cut (cm, >= 0; 0 without a
 * prediction or a tank-1 reading). */
double supervisor_hh_rise_cm(const supervisor_t *self)
{
    const supervisor_config_t *c = &self->cfg;
    const double h1 = self->level_cm[0];
    if (!c->hh_predict || !isfinite(h1) || !self->have_lagged) {
        return 0.0;
    }
    const double q =
        isfinite(self->pump_fb_cm3s) ? fmax(self->q_lagged_cm3s, self->pump_fb_cm3s) : self->q_lagged_cm3s;
    const double h2 = isfinite(self->level_cm[1]) ? self->level_cm[1] : 0.0;
    const double u = c->hh_uncertainty;
    /* Flow and outflow nominal: at rest (q = outflow) the prediction is 0 and the interlock level is
     * high_high as before; the margin is on the time the lagged flow lasts and the area it fills. */
    const double q0 = q;
    const double out = c->a1 * sqrt_pos(h1) + c->a3 * sqrt_pos(h1 - h2);
    if (!(q0 > out)) {
        return 0.0;
    }
    /* With the command cut at q0 the flow decays as q0 exp(-t / Tc) and fills until it meets the outflow
     * (held at its present value: it only grows as the level rises) after Tc ln(q0 / out): the volume
     * Tc (q0 - out - out ln(q0 / out)). */
    const double volume = (1.0 + u) * c->pump_lag_s * (q0 - out - (out > 0.0 ? out * log(q0 / out) : 0.0));
    return volume / ((1.0 - u) * c->area1_cm2);
}

static void update_interlock(supervisor_t *self, uint64_t now_us)
{
    const double hh = self->cfg.high_high_cm;
    const double release = hh - self->cfg.hh_hysteresis_cm;
    const double rise = supervisor_hh_rise_cm(self);
    /* The period that just ended counts with the interlock state it had. */
    hh_account(self, now_us);
    if (!self->interlock) {
        if (level_high(self, 0, hh - rise) || level_high(self, 1, hh)) {
            self->interlock = true;
        }
    } else if (!level_high(self, 0, release - rise) && !level_high(self, 1, release)) {
        self->interlock = false;
    }
}

/* HH_SWITCH: a tripped switch (or the drive's interlock) is a high-high level, a switch fault a sensor fault,
 * a silent node a heartbeat timeout, anything else (stale or corrupted LEVEL_SWITCH frames) an E2E failure.
 */
static uint16_t switch_emcy_code(const supervisor_t *self, uint64_t now_us)
{
    if (switch_not_healthy(self)) {
        const bool tripped = self->switch_state[0] == SUPERVISOR_SWITCH_TRIPPED ||
                             self->switch_state[1] == SUPERVISOR_SWITCH_TRIPPED;
        return tripped ? SUPERVISOR_EMCY_LEVEL_HIGH_HIGH : SUPERVISOR_EMCY_SENSOR;
    }
    if (drive_interlocked(self)) {
        return SUPERVISOR_EMCY_LEVEL_HIGH_HIGH;
    }
    const supervisor_node_state_t *n = &self->nodes[SUPERVISOR_NODE_SWITCH];
    if (expired(n->seen, n->last_us, self->cfg.heartbeat_timeout_us, now_us) ||
        n->nmt_state != SUPERVISOR_NMT_OPERATIONAL || n->foreign) {
        return SUPERVISOR_EMCY_HEARTBEAT_TIMEOUT;
    }
    return SUPERVISOR_EMCY_E2E_FAILURE;
}

static uint16_t emcy_code(const supervisor_t *self, uint32_t cause, uint64_t now_us)
{
    if ((cause & CTRL_FAULT_HH_SWITCH) != 0) {
        return switch_emcy_code(self, now_us);
    }
    if ((cause & (CTRL_FAULT_HB_PUMP | CTRL_FAULT_HB_LEVEL1 | CTRL_FAULT_HB_LEVEL2)) != 0) {
        return SUPERVISOR_EMCY_HEARTBEAT_TIMEOUT;
    }
    if ((cause & (CTRL_FAULT_PUMP_FEEDBACK | CTRL_FAULT_PUMP_FAULT)) != 0) {
        return SUPERVISOR_EMCY_HARDWARE;
    }
    if ((cause & (CTRL_FAULT_SENSOR1_FAULT | CTRL_FAULT_SENSOR2_FAULT)) != 0) {
        return SUPERVISOR_EMCY_SENSOR;
    }
    if ((cause & CTRL_FAULT_HIGH_HIGH_PERSIST) != 0) {
        return SUPERVISOR_EMCY_LEVEL_HIGH_HIGH;
    }
    if ((cause & (CTRL_FAULT_ALGORITHM | CTRL_FAULT_STALL | CTRL_FAULT_OUTPUT_INVALID)) != 0) {
        return SUPERVISOR_EMCY_SOFTWARE;
    }
    if ((cause &
         (CTRL_FAULT_LEVEL1_IMPLAUSIBLE | CTRL_FAULT_LEVEL2_IMPLAUSIBLE | CTRL_FAULT_MODEL_RESIDUAL)) != 0) {
        return SUPERVISOR_EMCY_SENSOR;
    }
    /* Timeouts and E2E errors of the level and feedback streams. */
    return SUPERVISOR_EMCY_E2E_FAILURE;
}

/* The frames of the period just ended: two sources on one ID, and the stream's rate over the window. */
static void count_stream_frames(supervisor_t *self, uint64_t now_us)
{
    const supervisor_config_t *c = &self->cfg;
    if (!self->stepped) {
        self->window_start_us = now_us;
    }
    const bool window_done =
        now_us > self->window_start_us && now_us - self->window_start_us >= c->rate_window_us;
    /* Frames allowed in the window: its length in periods times the allowed frames per period. */
    const double allowed =
        window_done ? (double)(now_us - self->window_start_us) * 1e-6 / c->period_s * c->max_frames_per_period
                    : 0.0;
    for (int i = 0; i < SUPERVISOR_STREAM_COUNT; i++) {
        supervisor_stream_state_t *s = &self->streams[i];
        if (s->period_frames >= 2 && s->period_seq_error) {
            s->duplicate_level += 1.0;
        }
        s->window_frames += s->period_frames;
        s->period_frames = 0;
        s->period_seq_error = false;
        if (window_done) {
            s->rate_high = (double)s->window_frames > allowed;
            s->window_frames = 0;
        }
    }
    if (window_done) {
        self->window_start_us = now_us;
    }
}

/* Drains the E2E and duplicate buckets by the controller time since the previous step. After the
 * conditions were evaluated, so errors of the period just ended count in full. */
static void leak_buckets(supervisor_t *self, uint64_t now_us)
{
    const double dt_s =
        self->stepped && now_us > self->last_step_us ? (double)(now_us - self->last_step_us) * 1e-6 : 0.0;
    const double leak = self->cfg.e2e_leak_per_s * dt_s;
    for (int i = 0; i < SUPERVISOR_STREAM_COUNT; i++) {
        supervisor_stream_state_t *s = &self->streams[i];
        s->error_level = fmax(s->error_level - leak, 0.0);
        s->duplicate_level = fmax(s->duplicate_level - leak, 0.0);
    }
    self->stepped = true;
    self->last_step_us = now_us;
}

void supervisor_step(supervisor_t *self, uint64_t now_us, supervisor_output_t *out)
{
    self->stats.steps++;
    count_stream_frames(self, now_us);
    update_interlock(self, now_us);
    uint32_t bits = supervisor_conditions(self, now_us) | self->warnings;
    for (int i = 0; i < SUPERVISOR_STREAM_COUNT; i++) {
        if (self->streams[i].error_this_period) {
            bits |= CTRL_FAULT_E2E_ERRORS;
            self->streams[i].error_this_period = false;
        }
    }
    self->warnings = 0;
    const uint32_t trips = bits & CTRL_FAULT_TRIP_MASK;
    out->entered_run = false;
    out->entered_safe = false;
    switch (self->state) {
    case SUPERVISOR_INIT:
        self->state = SUPERVISOR_WAIT_FOR_NODES;
        break;
    case SUPERVISOR_WAIT_FOR_NODES:
        if (trips == 0) {
            self->state = SUPERVISOR_RUN;
            out->entered_run = true;
        }
        break;
    case SUPERVISOR_RUN:
        if (trips != 0) {
            self->state = SUPERVISOR_SAFE;
            /* A forced trip (STALL, OUTPUT_INVALID, a plausibility verdict...) is a diagnosis; the timeouts
             * that often appear with it (frames queued during a stall) are its symptoms. */
            const uint32_t forced = trips & self->forced;
            const uint32_t pick = forced != 0 ? forced : trips;
            self->safe_cause = pick & (~pick + 1u); /* lowest set bit */
            self->stats.safe_entries++;
            out->entered_safe = true;
            self->emcy.pending = true;
            self->emcy.code = emcy_code(self, self->safe_cause, now_us);
            self->emcy.severity = SUPERVISOR_EMCY_SEVERITY_CRITICAL;
            self->emcy.info = self->safe_cause;
        }
        break;
    case SUPERVISOR_SAFE:
        break;
    }
    out->state = self->state;
    out->interlock = self->interlock;
    out->pump_allowed = self->state == SUPERVISOR_RUN && !self->interlock;
    out->safe_cause = self->state == SUPERVISOR_SAFE ? self->safe_cause : 0;
    out->fault_bits = bits | out->safe_cause;
    out->emcy = self->emcy;
    self->emcy.pending = false;
    leak_buckets(self, now_us);
    /* This period's SYNC goes out after the step: from now on an answer is due. */
    if (!self->fb_due) {
        self->fb_due = true;
        self->fb_due_since_us = now_us;
    }
}

const char *supervisor_fault_names(uint32_t bits, char *buf, size_t size)
{
    if (size == 0) {
        return buf;
    }
    buf[0] = '\0';
    size_t used = 0;
    for (unsigned i = 0; i < 32; i++) {
        if ((bits & (1u << i)) == 0) {
            continue;
        }
        const char *name = fault_name(1u << i);
        const int n = snprintf(buf + used, size - used, "%s%s", used > 0 ? ", " : "", name);
        if (n < 0 || (size_t)n >= size - used) {
            break;
        }
        used += (size_t)n;
    }
    return buf;
}

const char *supervisor_state_name(supervisor_state_t state)
{
    switch (state) {
    case SUPERVISOR_INIT:
        return "INIT";
    case SUPERVISOR_WAIT_FOR_NODES:
        return "WAIT_FOR_NODES";
    case SUPERVISOR_RUN:
        return "RUN";
    case SUPERVISOR_SAFE:
        return "SAFE";
    }
    return "INVALID";
}

supervisor_status_t supervisor_request_reset(supervisor_t *self, uint64_t now_us, tank_error_t *err)
{
    char names[256];
    if (self->state != SUPERVISOR_SAFE) {
        tank_error_set(err, "reset ignored: the controller is in %s, not SAFE",
                       supervisor_state_name(self->state));
        self->stats.resets_refused++;
        return SUPERVISOR_ERR_NOT_SAFE;
    }
    /* Forced trips (algorithm errors) are events, not conditions: a reset clears them. */
    const uint32_t persisting = (supervisor_conditions(self, now_us) & ~self->forced) & CTRL_FAULT_TRIP_MASK;
    if (persisting != 0) {
        char cause[64];
        tank_error_set(err, "reset refused: faults persist: %s (SAFE cause: %s)",
                       supervisor_fault_names(persisting, names, sizeof names),
                       supervisor_fault_names(self->safe_cause, cause, sizeof cause));
        self->stats.resets_refused++;
        return SUPERVISOR_ERR_FAULTS_PERSIST;
    }
    tank_error_clear(err);
    self->state = SUPERVISOR_WAIT_FOR_NODES;
    self->safe_cause = 0;
    self->forced = 0;
    self->emcy.pending = true;
    self->emcy.code = SUPERVISOR_EMCY_NO_ERROR;
    self->emcy.severity = SUPERVISOR_EMCY_SEVERITY_INFO;
    self->emcy.info = 0;
    self->stats.resets_accepted++;
    return SUPERVISOR_OK;
}

const char *supervisor_strerror(supervisor_status_t status)
{
    switch (status) {
    case SUPERVISOR_OK:
        return "ok";
    case SUPERVISOR_ERR_CONFIG:
        return "supervisor configuration rejected (timeouts, levels, tolerances)";
    case SUPERVISOR_ERR_NOT_SAFE:
        return "reset ignored: not in SAFE";
    case SUPERVISOR_ERR_FAULTS_PERSIST:
        return "reset refused: faults persist";
    }
    return "unknown supervisor status";
}

double supervisor_level_cm(const supervisor_t *self, int tank)
{
    return tank == 1 || tank == 2 ? self->level_cm[tank - 1] : (double)NAN;
}
