#include "level_sensor.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

static const double level_sensor_two_pi = 6.283185307179586476925286766559;

/* splitmix64 spreads one user seed over the 256-bit xoshiro state (the seeding xoshiro's authors advise). */
static uint64_t level_sensor_splitmix(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static void level_sensor_rng_seed(level_sensor_rng_t *rng, uint64_t seed)
{
    for (size_t i = 0; i < 4; ++i) {
        rng->s[i] = level_sensor_splitmix(&seed);
    }
}

static uint64_t level_sensor_rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

static uint64_t level_sensor_rng_next(level_sensor_rng_t *rng)
{
    uint64_t *s = rng->s;
    const uint64_t result = level_sensor_rotl(s[1] * 5u, 7) * 9u;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = level_sensor_rotl(s[3], 45);
    return result;
}

/* Uniform in [0, 1) with 53 random bits. */
static double level_sensor_uniform(level_sensor_rng_t *rng)
{
    return (double)(level_sensor_rng_next(rng) >> 11) * 0x1.0p-53;
}

/* Box-Muller on one stream; the second normal of each pair waits in *spare. */
static double level_sensor_normal(level_sensor_rng_t *rng, bool *have_spare, double *spare)
{
    if (*have_spare) {
        *have_spare = false;
        return *spare;
    }
    /* 1 - u is in (0, 1], so the logarithm is finite. */
    const double u1 = 1.0 - level_sensor_uniform(rng);
    const double u2 = level_sensor_uniform(rng);
    const double r = sqrt(-2.0 * log(u1));
    *spare = r * sin(level_sensor_two_pi * u2);
    *have_spare = true;
    return r * cos(level_sensor_two_pi * u2);
}

static double level_sensor_gaussian(level_sensor_t *self)
{
    return level_sensor_normal(&self->noise_rng, &self->have_spare, &self->spare);
}

level_sensor_status_t level_sensor_init(level_sensor_t *self, const level_sensor_config_t *cfg)
{
    memset(self, 0, sizeof(*self));
    if (!(cfg->step_s > 0.0 && cfg->step_s <= 1.0)) {
        return LEVEL_SENSOR_ERR_STEP;
    }
    if (!(cfg->rate_hz > 0.0 && cfg->rate_hz * cfg->step_s <= 1.0 + 1e-9)) {
        return LEVEL_SENSOR_ERR_RATE;
    }
    if (!(cfg->noise_std_cm >= 0.0 && isfinite(cfg->noise_std_cm))) {
        return LEVEL_SENSOR_ERR_NOISE;
    }
    if (!(cfg->quant_cm >= 0.0 && isfinite(cfg->quant_cm))) {
        return LEVEL_SENSOR_ERR_QUANT;
    }
    if (!(cfg->gain > 0.0 && isfinite(cfg->gain))) {
        return LEVEL_SENSOR_ERR_GAIN;
    }
    if (!isfinite(cfg->offset_cm)) {
        return LEVEL_SENSOR_ERR_OFFSET;
    }
    if (!(cfg->delay_s >= 0.0 && cfg->delay_s / cfg->step_s <= (double)(LEVEL_SENSOR_HISTORY_LEN - 2u))) {
        return LEVEL_SENSOR_ERR_DELAY;
    }
    if (!(isfinite(cfg->range_min_cm) && isfinite(cfg->range_max_cm) &&
          cfg->range_min_cm < cfg->range_max_cm)) {
        return LEVEL_SENSOR_ERR_RANGE;
    }
    if (!(cfg->spike_probability >= 0.0 && cfg->spike_probability <= 1.0)) {
        return LEVEL_SENSOR_ERR_SPIKE;
    }
    self->cfg = *cfg;
    self->period_us = (uint64_t)llround(1e6 / cfg->rate_hz);
    self->delay_steps = cfg->delay_s / cfg->step_s;
    /* Two independent streams: the noise sequence does not depend on whether spikes are being drawn. */
    level_sensor_rng_seed(&self->noise_rng, cfg->seed);
    level_sensor_rng_seed(&self->spike_rng, cfg->seed ^ 0x5DEECE66DA3B1F27ull);
    level_sensor_rng_seed(&self->burst_rng, cfg->seed ^ 0x2545F4914F6CDD1Dull);
    return LEVEL_SENSOR_OK;
}

level_sensor_status_t level_sensor_set_fault(level_sensor_t *self, level_sensor_fault_t fault,
                                             uint64_t now_us)
{
    switch (fault) {
    case LEVEL_SENSOR_FAULT_NONE:
    case LEVEL_SENSOR_FAULT_STUCK:
    case LEVEL_SENSOR_FAULT_DROPOUT:
    case LEVEL_SENSOR_FAULT_SPIKE:
    case LEVEL_SENSOR_FAULT_DRIFT:
    case LEVEL_SENSOR_FAULT_BAD_CRC:
    case LEVEL_SENSOR_FAULT_WRONG_COUNTER:
    case LEVEL_SENSOR_FAULT_FAIL_LOW:
    case LEVEL_SENSOR_FAULT_FAIL_HIGH:
    case LEVEL_SENSOR_FAULT_NOISE:
    case LEVEL_SENSOR_FAULT_DELAY:
    case LEVEL_SENSOR_FAULT_OFFSET:
    case LEVEL_SENSOR_FAULT_GAIN:
    case LEVEL_SENSOR_FAULT_WIRE_BREAK:
        break;
    default:
        return LEVEL_SENSOR_ERR_FAULT;
    }
    if (fault == self->fault) {
        return LEVEL_SENSOR_OK;
    }
    self->fault = fault;
    self->fault_start_us = now_us;
    self->spike_pending = (fault == LEVEL_SENSOR_FAULT_SPIKE);
    self->counter_jump_next = false;
    return LEVEL_SENSOR_OK;
}

level_sensor_status_t level_sensor_set_fault_magnitude(level_sensor_t *self, double magnitude)
{
    if (!isfinite(magnitude)) {
        return LEVEL_SENSOR_ERR_FAULT;
    }
    self->fault_magnitude = magnitude;
    return LEVEL_SENSOR_OK;
}

level_sensor_fault_t level_sensor_fault(const level_sensor_t *self)
{
    return self->fault;
}

bool level_sensor_reported(level_sensor_fault_t fault)
{
    return fault != LEVEL_SENSOR_FAULT_NONE && fault != LEVEL_SENSOR_FAULT_DROPOUT &&
           fault != LEVEL_SENSOR_FAULT_FAIL_LOW && fault != LEVEL_SENSOR_FAULT_FAIL_HIGH &&
           fault != LEVEL_SENSOR_FAULT_WIRE_BREAK;
}

static double level_sensor_history_at(const level_sensor_t *self, uint32_t back)
{
    /* Before the history is long enough the oldest level stands in (the delay line starts full of it). */
    if (back >= self->filled) {
        back = self->filled - 1u;
    }
    return self->history[(self->head + LEVEL_SENSOR_HISTORY_LEN - back) % LEVEL_SENSOR_HISTORY_LEN];
}

/* The true level delay_steps plant samples ago (at most the history's length). */
static double level_sensor_delayed(const level_sensor_t *self, double delay_steps)
{
    const double longest = (double)(LEVEL_SENSOR_HISTORY_LEN - 2u);
    if (delay_steps > longest) {
        delay_steps = longest;
    }
    const double whole = floor(delay_steps);
    const double frac = delay_steps - whole;
    const uint32_t back = (uint32_t)whole;
    const double newer = level_sensor_history_at(self, back);
    if (frac <= 0.0) { /* frac is in [0, 1): a whole number of steps needs no interpolation */
        return newer;
    }
    const double older = level_sensor_history_at(self, back + 1u);
    return newer + frac * (older - newer);
}

void level_sensor_step(level_sensor_t *self, uint64_t now_us, double true_level_cm,
                       level_sensor_sample_t *out)
{
    memset(out, 0, sizeof(*out));
    self->head = (self->head + 1u) % LEVEL_SENSOR_HISTORY_LEN;
    self->history[self->head] = true_level_cm;
    if (self->filled < LEVEL_SENSOR_HISTORY_LEN) {
        ++self->filled;
    }
    if (now_us < self->next_due_us) {
        return;
    }
    while (self->next_due_us <= now_us) {
        self->next_due_us += self->period_us;
    }

    const level_sensor_config_t *cfg = &self->cfg;
    double delay_steps = self->delay_steps;
    double gain = cfg->gain;
    if (self->fault == LEVEL_SENSOR_FAULT_DELAY && self->fault_magnitude > 0.0) {
        delay_steps += self->fault_magnitude / cfg->step_s;
    } else if (self->fault == LEVEL_SENSOR_FAULT_GAIN) {
        gain *= self->fault_magnitude;
    }
    double y = gain * level_sensor_delayed(self, delay_steps) + cfg->offset_cm +
               cfg->noise_std_cm * level_sensor_gaussian(self);
    /* The spike stream is advanced on every sample so spikes stay where they were if faults are reordered. */
    const double spike_draw = level_sensor_uniform(&self->spike_rng);
    double failure_ma = -1.0; /* >= 0: the loop carries this failure current instead of the level's */

    switch (self->fault) {
    case LEVEL_SENSOR_FAULT_DROPOUT:
        return;
    case LEVEL_SENSOR_FAULT_STUCK:
        if (self->have_last) {
            out->send = true;
            out->level_cm = self->last_level_cm;
            out->current_ma = self->last_current_ma;
            ++self->samples;
            return;
        }
        break;
    case LEVEL_SENSOR_FAULT_SPIKE:
        if (self->spike_pending || spike_draw < cfg->spike_probability) {
            y += self->fault_magnitude;
            self->spike_pending = false;
        }
        break;
    case LEVEL_SENSOR_FAULT_DRIFT:
        y += self->fault_magnitude * (double)(now_us - self->fault_start_us) * 1e-6;
        break;
    case LEVEL_SENSOR_FAULT_BAD_CRC:
        out->corrupt_crc = true;
        break;
    case LEVEL_SENSOR_FAULT_WRONG_COUNTER:
        out->counter =
            self->counter_jump_next ? LEVEL_SENSOR_COUNTER_JUMP_AHEAD : LEVEL_SENSOR_COUNTER_REPEAT;
        self->counter_jump_next = !self->counter_jump_next;
        break;
    case LEVEL_SENSOR_FAULT_NOISE:
        y += self->fault_magnitude *
             level_sensor_normal(&self->burst_rng, &self->burst_have_spare, &self->burst_spare);
        break;
    case LEVEL_SENSOR_FAULT_OFFSET:
        y += self->fault_magnitude;
        break;
    case LEVEL_SENSOR_FAULT_FAIL_LOW:
    case LEVEL_SENSOR_FAULT_WIRE_BREAK:
        /* Below the span: the clamp below sets under_range. */
        y = cfg->range_min_cm - 1.0;
        failure_ma = self->fault == LEVEL_SENSOR_FAULT_WIRE_BREAK ? 0.0 : LEVEL_SENSOR_NE43_FAIL_LOW_MA;
        break;
    case LEVEL_SENSOR_FAULT_FAIL_HIGH:
        y = cfg->range_max_cm + 1.0;
        failure_ma = LEVEL_SENSOR_NE43_FAIL_HIGH_MA;
        break;
    case LEVEL_SENSOR_FAULT_DELAY:
    case LEVEL_SENSOR_FAULT_GAIN:
    case LEVEL_SENSOR_FAULT_NONE:
        break;
    }

    if (cfg->quant_cm > 0.0) {
        y = cfg->quant_cm * round(y / cfg->quant_cm);
    }
    if (failure_ma >= 0.0) {
        out->current_ma = failure_ma;
    } else {
        const double ma = 4.0 + 16.0 * (y - cfg->range_min_cm) / (cfg->range_max_cm - cfg->range_min_cm);
        out->current_ma = fmin(fmax(ma, LEVEL_SENSOR_NE43_SAT_LOW_MA), LEVEL_SENSOR_NE43_SAT_HIGH_MA);
    }
    self->last_current_ma = out->current_ma;
    if (y < cfg->range_min_cm) {
        y = cfg->range_min_cm;
        out->under_range = true;
    } else if (y > cfg->range_max_cm) {
        y = cfg->range_max_cm;
        out->over_range = true;
    }
    out->send = true;
    out->level_cm = y;
    self->last_level_cm = y;
    self->have_last = true;
    ++self->samples;
}

const char *level_sensor_fault_name(level_sensor_fault_t fault)
{
    switch (fault) {
    case LEVEL_SENSOR_FAULT_NONE:
        return "none";
    case LEVEL_SENSOR_FAULT_STUCK:
        return "stuck";
    case LEVEL_SENSOR_FAULT_DROPOUT:
        return "dropout";
    case LEVEL_SENSOR_FAULT_SPIKE:
        return "spike";
    case LEVEL_SENSOR_FAULT_DRIFT:
        return "drift";
    case LEVEL_SENSOR_FAULT_BAD_CRC:
        return "bad_crc";
    case LEVEL_SENSOR_FAULT_WRONG_COUNTER:
        return "wrong_counter";
    case LEVEL_SENSOR_FAULT_FAIL_LOW:
        return "fail_low";
    case LEVEL_SENSOR_FAULT_FAIL_HIGH:
        return "fail_high";
    case LEVEL_SENSOR_FAULT_NOISE:
        return "noise";
    case LEVEL_SENSOR_FAULT_DELAY:
        return "delay";
    case LEVEL_SENSOR_FAULT_OFFSET:
        return "offset";
    case LEVEL_SENSOR_FAULT_GAIN:
        return "gain";
    case LEVEL_SENSOR_FAULT_WIRE_BREAK:
        return "wire_break";
    }
    return NULL;
}

const char *level_sensor_strerror(level_sensor_status_t status)
{
    switch (status) {
    case LEVEL_SENSOR_OK:
        return "ok";
    case LEVEL_SENSOR_ERR_STEP:
        return "plant sample period must be in (0, 1] s";
    case LEVEL_SENSOR_ERR_RATE:
        return "sensor rate must be in (0, plant sample rate] Hz";
    case LEVEL_SENSOR_ERR_NOISE:
        return "noise standard deviation must be >= 0 cm";
    case LEVEL_SENSOR_ERR_QUANT:
        return "quantisation step must be >= 0 cm";
    case LEVEL_SENSOR_ERR_GAIN:
        return "gain must be > 0";
    case LEVEL_SENSOR_ERR_OFFSET:
        return "offset must be finite";
    case LEVEL_SENSOR_ERR_DELAY:
        return "delay must be >= 0 s and shorter than 8190 plant sample periods";
    case LEVEL_SENSOR_ERR_RANGE:
        return "measuring range minimum must be below its maximum";
    case LEVEL_SENSOR_ERR_SPIKE:
        return "spike probability must be in [0, 1]";
    case LEVEL_SENSOR_ERR_FAULT:
        return "unknown fault or non-finite fault magnitude";
    }
    return "unknown level_sensor status";
}
