#include "level_monitor.h"

#include <math.h>
#include <string.h>

#include "supervisor.h"

/* Half the LEVELx frame resolution (0.001 cm): a reading within it of the last is "the same value". */
#define FROZEN_BAND_CM 0.0005
/* Regularisation head of r(x) near 0 (as the plant model does, larger: the observer's explicit Euler must
 * stay stable at a 10 ms sub-step with r's slope bounded by 1.5 / sqrt(H_EPS)). */
#define H_EPS_CM 0.01
/* Longest explicit Euler sub-step of the observer. */
#define SUBSTEP_S 0.01

static bool finite_in(double x, double lo, double hi)
{
    return isfinite(x) && x >= lo && x <= hi;
}

/* A rate window: one period .. LEVEL_MONITOR_HISTORY - 1 periods (or 0 when it may be unused). */
static bool window_ok(const level_monitor_config_t *cfg, double w_s, bool may_be_off)
{
    if (may_be_off && isfinite(w_s) && !(fabs(w_s) > 0.0)) {
        return true;
    }
    return finite_in(w_s, cfg->period_s, cfg->period_s * (double)(LEVEL_MONITOR_HISTORY - 1u) + 1e-9);
}

level_monitor_status_t level_monitor_init(level_monitor_t *self, const level_monitor_config_t *cfg,
                                          tank_error_t *err)
{
    const struct {
        const char *name;
        bool ok;
        const char *range;
    } checks[] = {
        {"period", finite_in(cfg->period_s, 1e-6, 10.0) && cfg->period_s > 0.0, "> 0 s"},
        {"area1", finite_in(cfg->area1_cm2, 1e-6, 1e9), "> 0 cm^2"},
        {"area2", finite_in(cfg->area2_cm2, 1e-6, 1e9), "> 0 cm^2"},
        {"a1", finite_in(cfg->a1, 0.0, 1e6), ">= 0"},
        {"a2", finite_in(cfg->a2, 0.0, 1e6), ">= 0"},
        {"a3", finite_in(cfg->a3, 0.0, 1e6), ">= 0"},
        {"q_max", finite_in(cfg->q_max_cm3s, 1e-6, 1e9), "> 0 cm^3/s"},
        {"pump_lag", finite_in(cfg->pump_lag_s, 0.0, 1e6), ">= 0 s"},
        {"uncertainty", finite_in(cfg->uncertainty, 0.0, 0.9) && cfg->uncertainty < 0.9, "0 .. < 0.9"},
        {"disturbance1", finite_in(cfg->disturbance1_cm3s, 0.0, 1e9), ">= 0 cm^3/s"},
        {"disturbance2", finite_in(cfg->disturbance2_cm3s, 0.0, 1e9), ">= 0 cm^3/s"},
        {"rate_window", window_ok(cfg, cfg->rate_window_s, false), "one period .. 511 periods"},
        {"rate_window2", window_ok(cfg, cfg->rate_window2_s, true), "0 or one period .. 511 periods"},
        {"rate_window3", window_ok(cfg, cfg->rate_window3_s, true), "0 or one period .. 511 periods"},
        {"rate_noise", finite_in(cfg->rate_noise_cm, 0.0, 1e3), ">= 0 cm"},
        {"frozen_time", finite_in(cfg->frozen_time_s, 1e-6, 1e6), "> 0 s"},
        {"frozen_flow", finite_in(cfg->frozen_flow_cm3s, 1e-6, 1e9), "> 0 cm^3/s"},
        {"consistency_time", finite_in(cfg->consistency_time_s, 1e-6, 1e6), "> 0 s"},
        {"coupling_disturbance", finite_in(cfg->coupling_disturbance_cm3s, 0.0, 1e9), ">= 0 cm^3/s"},
        {"residual_tau", finite_in(cfg->residual_tau_s, 1e-3, 1e6), ">= 0.001 s"},
        {"residual_time", finite_in(cfg->residual_time_s, 0.0, 1e6), ">= 0 s"},
    };
    for (size_t i = 0; i < sizeof checks / sizeof checks[0]; i++) {
        if (!checks[i].ok) {
            tank_error_set(err, "level monitor: %s out of range; allowed: %s", checks[i].name,
                           checks[i].range);
            return LEVEL_MONITOR_ERR_CONFIG;
        }
    }
    memset(self, 0, sizeof *self);
    self->cfg = *cfg;
    const double windows[LEVEL_MONITOR_RATE_WINDOWS] = {cfg->rate_window_s, cfg->rate_window2_s,
                                                        cfg->rate_window3_s};
    for (int w = 0; w < LEVEL_MONITOR_RATE_WINDOWS; w++) {
        const double n = round(windows[w] / cfg->period_s);
        self->rate_n[w] = windows[w] <= 0.0                          ? 0u
                          : n < 1.0                                  ? 1u
                          : n > (double)(LEVEL_MONITOR_HISTORY - 1u) ? LEVEL_MONITOR_HISTORY - 1u
                                                                     : (unsigned)n;
    }
    tank_error_clear(err);
    return LEVEL_MONITOR_OK;
}

void level_monitor_restart(level_monitor_t *self)
{
    self->started = false;
}

/* sign(x) sqrt(|x|), C1-regularised below H_EPS_CM like the plant model's r(). */
static double r(double x)
{
    const double ax = fabs(x);
    if (ax >= H_EPS_CM) {
        return x > 0.0 ? sqrt(ax) : -sqrt(ax);
    }
    return x * (3.0 * H_EPS_CM - ax) / (2.0 * H_EPS_CM * sqrt(H_EPS_CM));
}

static double pos(double x)
{
    return x > 0.0 ? x : 0.0;
}

static void start(level_monitor_t *self, const level_monitor_input_t *in)
{
    const double h1 = in->level_cm[0];
    const double h2 = in->level_cm[1];
    self->started = true;
    self->periods = 0;
    self->hist_len = 0;
    self->hist_head = 0;
    self->q_hat = isfinite(in->q_fb_cm3s) ? in->q_fb_cm3s : in->q_cmd_cm3s;
    self->q_hat_rate = 0.0;
    const double h[2] = {h1, h2};
    for (int i = 0; i < 2; i++) {
        self->frozen_ref_cm[i] = h[i];
        self->frozen_excited[i] = false;
        self->cons_on[i] = false;
        self->why[i] = LEVEL_MONITOR_CHECK_NONE;
        self->d_max_cm3s[i] = 0.0;
        self->obs[i] = (level_monitor_observer_t){.h_cm = h[i]};
    }
    self->frozen_ref_q[0] = self->q_hat;
    self->frozen_ref_q[1] = self->cfg.a3 * r(h1 - h2);
    /* F starts at the balance of the start state (no transient yet). */
    self->obs[0].bound_f = fabs(self->q_hat) + self->cfg.a1 * fabs(r(h1)) + self->cfg.a3 * fabs(r(h1 - h2));
    self->obs[1].bound_f = self->cfg.a3 * fabs(r(h1 - h2)) + self->cfg.a2 * fabs(r(h2));
    self->coupling_f = self->cfg.a3 * fabs(r(h1 - h2));
    self->coupling_over = 0;
    self->coupling_max_cm3s = 0.0;
}

/* The largest rise and fall rates (cm/s, fall >= 0) of tank i (0, 1) the tank equations allow at the
 * readings h1, h2 and the pump feedback q_fb: a rise at most the largest inflow (tank 1: q_max) and the
 * disturbance; a fall at most the outflows and the disturbance less what must still flow in (tank 1: the
 * measured pump flow and any flow back from tank 2; tank 2: the flow from tank 1); outflows and rise inflows
 * inflated, fall inflows shrunk, the area shrunk by the uncertainty. */
static void rate_bounds(const level_monitor_config_t *c, int i, double h1, double h2, double q_fb,
                        double *rise_cm_s, double *fall_cm_s)
{
    const double up = 1.0 + c->uncertainty;
    const double down = 1.0 - c->uncertainty;
    if (i == 0) {
        *rise_cm_s = up * (c->q_max_cm3s + c->a3 * r(pos(h2 - h1))) + c->disturbance1_cm3s;
        *fall_cm_s = pos(up * (c->a1 * r(pos(h1)) + c->a3 * r(pos(h1 - h2))) + c->disturbance1_cm3s -
                         down * (pos(q_fb) + c->a3 * r(pos(h2 - h1))));
    } else {
        *rise_cm_s = up * c->a3 * r(pos(h1 - h2)) + c->disturbance2_cm3s;
        *fall_cm_s = pos(up * (c->a2 * r(pos(h2)) + c->a3 * r(pos(h2 - h1))) + c->disturbance2_cm3s -
                         down * c->a3 * r(pos(h1 - h2)));
    }
    const double area = down * (i == 0 ? c->area1_cm2 : c->area2_cm2);
    *rise_cm_s /= area;
    *fall_cm_s /= area;
}

/* Fixed point of the running bound sums: 2^-32 cm/s. A period's bound is clamped to BOUND_FIX_MAX_CM_S
 * first, so LEVEL_MONITOR_HISTORY of them stay below 2^61. */
#define BOUND_FIX_SCALE 4294967296.0
#define BOUND_FIX_MAX_CM_S 1048576.0

/* floor(x 2^32) of a bound x >= 0 (clamped; NaN counts as 0): at most x, so the sums are lower bounds. */
static uint64_t bound_fix(double x)
{
    if (!(x > 0.0)) {
        return 0u;
    }
    return (uint64_t)((x < BOUND_FIX_MAX_CM_S ? x : BOUND_FIX_MAX_CM_S) * BOUND_FIX_SCALE);
}

static void history_push(level_monitor_t *self, double h1, double h2, double q_fb)
{
    const unsigned before = self->hist_head;
    const unsigned k = (before + 1u) % LEVEL_MONITOR_HISTORY;
    self->hist_head = k;
    self->hist[0][k] = h1;
    self->hist[1][k] = h2;
    for (int i = 0; i < 2; i++) {
        rate_bounds(&self->cfg, i, h1, h2, q_fb, &self->rise[i][k], &self->fall[i][k]);
        /* The entry after a restart pairs with a stale `before`: no window that needs its history reaches
         * that pair (rate_implausible wants n + 1 readings), nor the stale sum below it. */
        self->bound_sum[i][0][k] =
            self->bound_sum[i][0][before] + bound_fix(fmax(self->rise[i][k], self->rise[i][before]));
        self->bound_sum[i][1][k] =
            self->bound_sum[i][1][before] + bound_fix(fmax(self->fall[i][k], self->fall[i][before]));
    }
    if (self->hist_len < LEVEL_MONITOR_HISTORY) {
        self->hist_len++;
    }
}

/* A lower bound of the floating-point sum over the window's n periods of the bound `which` (0 rise, 1 fall)
 * of tank i: the fixed-point sum is at most the exact sum, and the floating-point sum of n <= 511
 * non-negative terms is within (n - 1) 2^-53 < 1e-13 of it relatively; 1e-12 covers that and the two
 * roundings here. */
static double bound_sum_below(const level_monitor_t *self, int i, int which, unsigned then)
{
    const uint64_t fix = self->bound_sum[i][which][self->hist_head] - self->bound_sum[i][which][then];
    return (double)fix / BOUND_FIX_SCALE * (1.0 - 1e-12);
}

/* Rate check of tank i (0, 1) over a window of n periods: the reading n periods ago against now, against
 * the sum over the window's periods of the larger of the bounds at each period's two ends. */
static bool rate_implausible(const level_monitor_t *self, int i, unsigned n)
{
    const level_monitor_config_t *c = &self->cfg;
    if (n == 0 || self->hist_len < n + 1u) {
        return false;
    }
    const unsigned then = (self->hist_head + LEVEL_MONITOR_HISTORY - n) % LEVEL_MONITOR_HISTORY;
    const double change = self->hist[i][self->hist_head] - self->hist[i][then];
    /* A reading well inside the bounds (every period of a healthy run) is decided on the lower bounds of
     * the sums: x * period + noise is non-decreasing in x, so a change within it is within the exact sum's
     * too. Only a change near or beyond them pays for the exact sums, whose result is the check's. */
    if (change <= bound_sum_below(self, i, 0, then) * c->period_s + c->rate_noise_cm &&
        -change <= bound_sum_below(self, i, 1, then) * c->period_s + c->rate_noise_cm) {
        return false;
    }
    double rise = 0.0;
    double fall = 0.0;
    for (unsigned k = 0; k < n; k++) {
        const unsigned now = (self->hist_head + LEVEL_MONITOR_HISTORY - k) % LEVEL_MONITOR_HISTORY;
        const unsigned before = (now + LEVEL_MONITOR_HISTORY - 1u) % LEVEL_MONITOR_HISTORY;
        rise += fmax(self->rise[i][now], self->rise[i][before]);
        fall += fmax(self->fall[i][now], self->fall[i][before]);
    }
    return change > rise * c->period_s + c->rate_noise_cm || -change > fall * c->period_s + c->rate_noise_cm;
}

/* Frozen check of tank i with the inflow q_in into it now. */
static bool frozen_implausible(level_monitor_t *self, int i, double h, double q_in)
{
    const level_monitor_config_t *c = &self->cfg;
    if (fabs(h - self->frozen_ref_cm[i]) > FROZEN_BAND_CM) {
        self->frozen_ref_cm[i] = h;
        self->frozen_ref_q[i] = q_in;
        self->frozen_excited[i] = false;
        return false;
    }
    if (!self->frozen_excited[i] && fabs(q_in - self->frozen_ref_q[i]) >= c->frozen_flow_cm3s) {
        self->frozen_excited[i] = true;
        self->frozen_excited_period[i] = self->periods;
    }
    return self->frozen_excited[i] &&
           (double)(self->periods - self->frozen_excited_period[i]) * c->period_s >= c->frozen_time_s;
}

/* Consistency of tank i: inflow_excess > 0 means more flows in than the tank can drain at its reading. */
static bool consistency_implausible(level_monitor_t *self, int i, double h, double inflow_excess)
{
    const level_monitor_config_t *c = &self->cfg;
    if (!(inflow_excess > 0.0) || (self->cons_on[i] && h - self->cons_ref_cm[i] > c->rate_noise_cm)) {
        /* The reading rises (as it must) or the condition is gone: start again from here. */
        self->cons_on[i] = inflow_excess > 0.0;
        self->cons_since[i] = self->periods;
        self->cons_ref_cm[i] = h;
        return false;
    }
    if (!self->cons_on[i]) {
        self->cons_on[i] = true;
        self->cons_since[i] = self->periods;
        self->cons_ref_cm[i] = h;
    }
    return (double)(self->periods - self->cons_since[i]) * c->period_s >= c->consistency_time_s;
}

/* One period of both observers with the readings h1, h2 and the command u; true when a residual is
 * beyond its bound for residual_time. */
static bool residual_step(level_monitor_t *self, double h1, double h2, double u)
{
    const level_monitor_config_t *c = &self->cfg;
    const double w = 1.0 / c->residual_tau_s;
    const int n = (int)ceil(c->period_s / SUBSTEP_S - 1e-9);
    const double dt = c->period_s / (double)(n < 1 ? 1 : n);
    const double a_lp = c->period_s / (c->residual_tau_s + c->period_s);
    const double area[2] = {c->area1_cm2, c->area2_cm2};
    const double meas[2] = {h1, h2};
    const double q_before = self->q_hat;
    for (int s = 0; s < (n < 1 ? 1 : n); s++) {
        /* Backward Euler of Tc dq/dt = u - q, as the supervisor's lag (stable for every step). */
        self->q_hat += dt / (c->pump_lag_s + dt) * (u - self->q_hat);
        level_monitor_observer_t *o1 = &self->obs[0];
        level_monitor_observer_t *o2 = &self->obs[1];
        const double f1 = self->q_hat - c->a1 * r(o1->h_cm) - c->a3 * r(o1->h_cm - h2);
        const double f2 = c->a3 * r(h1 - o2->h_cm) - c->a2 * r(o2->h_cm);
        const double f[2] = {f1, f2};
        level_monitor_observer_t *o[2] = {o1, o2};
        for (int i = 0; i < 2; i++) {
            const double e = meas[i] - o[i]->h_cm;
            o[i]->dh_cm_s = (f[i] + o[i]->d_cm3s) / area[i] + 2.0 * w * e;
            o[i]->h_cm += dt * o[i]->dh_cm_s;
            o[i]->d_cm3s += dt * area[i] * w * w * e;
        }
    }
    self->q_hat_rate = (self->q_hat - q_before) / c->period_s;
    const level_monitor_observer_t *o1 = &self->obs[0];
    const level_monitor_observer_t *o2 = &self->obs[1];
    const double terms[2] = {
        fabs(self->q_hat) + c->a1 * fabs(r(o1->h_cm)) + c->a3 * fabs(r(o1->h_cm - h2)) +
            area[0] * fabs(o1->dh_cm_s) + c->pump_lag_s * fabs(self->q_hat_rate),
        c->a3 * fabs(r(h1 - o2->h_cm)) + c->a2 * fabs(r(o2->h_cm)) + area[1] * fabs(o2->dh_cm_s),
    };
    const double dist[2] = {c->disturbance1_cm3s, c->disturbance2_cm3s};
    /* Coupling: both tanks agree that the model's flow tank 1 -> tank 2 is too large (tank 1 seems to gain,
     * tank 2 to lose, what the connection should carry): the reading of H1 - H2 is too large. A disturbance
     * or a wrong coefficient of one tank moves only its own d_i, so only a3's error bounds it. */
    const double coupling = fmin(o1->d_cm3s, -o2->d_cm3s);
    self->coupling_f += a_lp * (c->a3 * fabs(r(h1 - h2)) - self->coupling_f);
    /* The observer needs about 2 tau to settle after a restart. */
    const bool settled = (double)self->periods * c->period_s >= 2.0 * c->residual_tau_s;
    bool trip = false;
    for (int i = 0; i < 2; i++) {
        level_monitor_observer_t *oi = &self->obs[i];
        oi->bound_f += a_lp * (terms[i] - oi->bound_f);
        const double bound = dist[i] + c->uncertainty * oi->bound_f;
        self->d_max_cm3s[i] = fmax(self->d_max_cm3s[i], fabs(oi->d_cm3s));
        if (settled && fabs(oi->d_cm3s) > bound) {
            oi->over++;
        } else {
            oi->over = 0;
        }
        if (oi->over > 0 && (double)(oi->over - 1u) * c->period_s >= c->residual_time_s) {
            trip = true;
        }
    }
    if (settled && coupling > c->coupling_disturbance_cm3s + c->uncertainty * self->coupling_f) {
        self->coupling_over++;
    } else {
        self->coupling_over = 0;
    }
    self->coupling_max_cm3s = fmax(self->coupling_max_cm3s, coupling);
    return trip || (self->coupling_over > 0 &&
                    (double)(self->coupling_over - 1u) * c->period_s >= c->residual_time_s);
}

static void blame(level_monitor_t *self, int i, level_monitor_check_t check, uint32_t *bits)
{
    static const uint32_t bit[2] = {CTRL_FAULT_LEVEL1_IMPLAUSIBLE, CTRL_FAULT_LEVEL2_IMPLAUSIBLE};
    *bits |= bit[i];
    if (self->why[i] == LEVEL_MONITOR_CHECK_NONE) {
        self->why[i] = check;
    }
}

uint32_t level_monitor_step(level_monitor_t *self, const level_monitor_input_t *in)
{
    const level_monitor_config_t *c = &self->cfg;
    const double h1 = in->level_cm[0];
    const double h2 = in->level_cm[1];
    if (!in->usable[0] || !in->usable[1] || !isfinite(h1) || !isfinite(h2) || !isfinite(in->q_cmd_cm3s)) {
        /* Without both readings nothing can be compared: the supervisor's own checks act; start again. */
        self->started = false;
        return 0;
    }
    if (!self->started) {
        start(self, in);
    }
    self->periods++;
    uint32_t bits = 0;
    history_push(self, h1, h2, isfinite(in->q_fb_cm3s) ? in->q_fb_cm3s : 0.0);
    const double h[2] = {h1, h2};
    const double q_in[2] = {self->q_hat, c->a3 * r(h1 - h2)};
    const double up = 1.0 + c->uncertainty;
    const double down = 1.0 - c->uncertainty;
    const double q_fb = isfinite(in->q_fb_cm3s) ? in->q_fb_cm3s : 0.0;
    const double excess[2] = {
        down * q_fb - c->disturbance1_cm3s - up * (c->a1 + c->a3) * r(pos(h1)),
        down * c->a3 * r(pos(h1 - h2)) - c->disturbance2_cm3s - up * c->a2 * r(pos(h2)),
    };
    for (int i = 0; i < 2; i++) {
        for (int w = 0; w < LEVEL_MONITOR_RATE_WINDOWS && c->rate; w++) {
            if (rate_implausible(self, i, self->rate_n[w])) {
                blame(self, i, LEVEL_MONITOR_CHECK_RATE, &bits);
                break;
            }
        }
        if (c->frozen && frozen_implausible(self, i, h[i], q_in[i])) {
            blame(self, i, LEVEL_MONITOR_CHECK_FROZEN, &bits);
        }
        if (c->consistency && consistency_implausible(self, i, h[i], excess[i])) {
            blame(self, i, LEVEL_MONITOR_CHECK_CONSISTENCY, &bits);
        }
    }
    if (residual_step(self, h1, h2, in->q_cmd_cm3s) && c->residual) {
        bits |= CTRL_FAULT_MODEL_RESIDUAL;
    }
    return bits;
}

level_monitor_check_t level_monitor_why(const level_monitor_t *self, int tank)
{
    return tank == 1 || tank == 2 ? self->why[tank - 1] : LEVEL_MONITOR_CHECK_NONE;
}

const char *level_monitor_check_name(level_monitor_check_t check)
{
    switch (check) {
    case LEVEL_MONITOR_CHECK_NONE:
        return "none";
    case LEVEL_MONITOR_CHECK_RATE:
        return "rate";
    case LEVEL_MONITOR_CHECK_FROZEN:
        return "frozen";
    case LEVEL_MONITOR_CHECK_CONSISTENCY:
        return "consistency";
    case LEVEL_MONITOR_CHECK_RESIDUAL:
        return "residual";
    }
    return "unknown";
}
