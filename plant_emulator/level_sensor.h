/*
 * level_sensor: error model of one emulated level sensor node (LEVEL1 or LEVEL2).
 *
 * The plant calls level_sensor_step() once per plant sample period with the true level. The sensor keeps a
 * history of true levels (transport delay), samples at its own rate, and turns the delayed level into a
 * reading:
 *
 *     x     = h_true(t - delay)                        (linear interpolation between plant samples)
 *     y     = gain * x + offset_cm + n,   n ~ N(0, noise_std_cm^2)   (seeded PRNG inside the struct)
 *     y    += fault contribution                       (drift, spike; stuck replaces y, see below)
 *     y     = quant_cm * round(y / quant_cm)           (when quant_cm > 0)
 *     y     = clamp(y, range_min_cm, range_max_cm)     (under_range / over_range set when it had to clamp)
 *
 * Scheduling: a sample is due at plant time k * round(1e6 / rate_hz) us (k = 0, 1, ...). It is taken at the
 * first plant step whose time is >= the due time, so a rate that does not divide the plant rate jitters by
 * at most one plant period, and the rate may not exceed the plant rate (checked by level_sensor_init).
 *
 * Injected faults (level_sensor_set_fault):
 *   STUCK          every sample repeats the last reading produced before the fault started.
 *   DROPOUT        no sample is sent (the node falls silent; docs/plant.md).
 *   SPIKE          the first sample after the fault starts, and then each later sample with probability
 *                  spike_probability, gets fault_magnitude cm added.
 *   DRIFT          fault_magnitude cm/s * (t - t_fault_start) is added.
 *   BAD_CRC        readings are normal; every frame must be sent with a corrupted CRC byte.
 *   WRONG_COUNTER  readings are normal; the alive counter alternates between a repeat of the previous
 *                  counter and a jump (skipping LEVEL_SENSOR_COUNTER_JUMP - 1 values).
 *   FAIL_LOW       the transmitter signals a failure low (NAMUR NE 43: LEVEL_SENSOR_NE43_FAIL_LOW_MA): the
 *                  reading is range_min_cm with under_range set.
 *   FAIL_HIGH      the transmitter signals a failure high (LEVEL_SENSOR_NE43_FAIL_HIGH_MA, or a loop shorted
 *                  to the supply): the reading is range_max_cm with over_range set.
 *   WIRE_BREAK     the loop is open: 0 mA; the reading is that of FAIL_LOW.
 *   NOISE          extra Gaussian noise of standard deviation fault_magnitude cm (a noise burst; its own
 *                  PRNG stream, so the nominal noise sequence does not depend on it).
 *   DELAY          fault_magnitude s of extra transport delay (negative counts as 0; limited by the
 *                  history like delay_s).
 *   OFFSET         fault_magnitude cm is added (an offset error appearing at run time).
 *   GAIN           the level term is multiplied by fault_magnitude (0.8: the sensor reads 20 % low).
 *
 * The 4-20 mA loop (NAMUR NE 43): every sample also gives the loop current, current_ma = 4 + 16 (y -
 * range_min) / (range_max - range_min) of the reading y before the clamp, held to the transmitter's
 * saturation LEVEL_SENSOR_NE43_SAT_LOW_MA .. LEVEL_SENSOR_NE43_SAT_HIGH_MA (3.8 .. 20.5 mA: below 4 / above
 * 20 mA the level is out of the span); FAIL_LOW, FAIL_HIGH and WIRE_BREAK give the failure currents (< 3.6, >
 * 21 mA). So under_range is "below 4 mA" and over_range "above 20 mA" of the same current; the cm reading
 * itself is what it always was (the native LEVEL frame carries cm, a CiA 401 module the current as a raw
 * value). FAIL_LOW, FAIL_HIGH and WIRE_BREAK are failures of the loop, not of the sensor's electronics:
 * level_sensor_reported() says which faults a self-diagnosing sensor can announce. The sensor only flags what
 * the node must do to the frame (corrupt_crc, counter); the node applies it.
 *
 * Pure and deterministic: no allocation, no I/O, no global state. Two sensors with the same configuration
 * and seed fed the same levels produce bit-identical readings. The caller owns every level_sensor_t.
 */
#ifndef TANK_LEVEL_SENSOR_H
#define TANK_LEVEL_SENSOR_H

#include <stdbool.h>
#include <stdint.h>

/* Plant samples of true level kept for the transport delay: delay_s / step_s must stay below this - 1. */
#define LEVEL_SENSOR_HISTORY_LEN 8192u
/* Counter increment of a WRONG_COUNTER jump (1 would be a normal frame). */
#define LEVEL_SENSOR_COUNTER_JUMP 3u

typedef enum {
    LEVEL_SENSOR_FAULT_NONE = 0,
    LEVEL_SENSOR_FAULT_STUCK = 1,
    LEVEL_SENSOR_FAULT_DROPOUT = 2,
    LEVEL_SENSOR_FAULT_SPIKE = 3,
    LEVEL_SENSOR_FAULT_DRIFT = 4,
    LEVEL_SENSOR_FAULT_BAD_CRC = 5,
    LEVEL_SENSOR_FAULT_WRONG_COUNTER = 6,
    LEVEL_SENSOR_FAULT_FAIL_LOW = 7,
    LEVEL_SENSOR_FAULT_FAIL_HIGH = 8,
    LEVEL_SENSOR_FAULT_NOISE = 9,
    LEVEL_SENSOR_FAULT_DELAY = 10,
    LEVEL_SENSOR_FAULT_OFFSET = 11,
    LEVEL_SENSOR_FAULT_GAIN = 12,
    LEVEL_SENSOR_FAULT_WIRE_BREAK = 13,
} level_sensor_fault_t;

/* NAMUR NE 43 loop currents, mA. */
#define LEVEL_SENSOR_NE43_SAT_LOW_MA                                                                         \
    3.8                                    /* lowest current of a working transmitter (level below the span) \
                                            */
#define LEVEL_SENSOR_NE43_SAT_HIGH_MA 20.5 /* highest (level above the span) */
#define LEVEL_SENSOR_NE43_FAIL_LOW_MA 3.5  /* failure signal low (NE 43: <= 3.6 mA) */
#define LEVEL_SENSOR_NE43_FAIL_HIGH_MA 21.5 /* failure signal high (NE 43: >= 21 mA) */

/* What the node does to the alive counter of this sample's frame. */
typedef enum {
    LEVEL_SENSOR_COUNTER_NORMAL = 0,     /* advance by one, as rig_encode does */
    LEVEL_SENSOR_COUNTER_REPEAT = 1,     /* send the previous frame's counter again */
    LEVEL_SENSOR_COUNTER_JUMP_AHEAD = 2, /* advance by LEVEL_SENSOR_COUNTER_JUMP */
} level_sensor_counter_t;

typedef enum {
    LEVEL_SENSOR_OK = 0,
    LEVEL_SENSOR_ERR_STEP,   /* step_s not in (0, 1] s */
    LEVEL_SENSOR_ERR_RATE,   /* rate_hz not in (0, 1/step_s] */
    LEVEL_SENSOR_ERR_NOISE,  /* noise_std_cm < 0 or not finite */
    LEVEL_SENSOR_ERR_QUANT,  /* quant_cm < 0 or not finite */
    LEVEL_SENSOR_ERR_GAIN,   /* gain <= 0 or not finite */
    LEVEL_SENSOR_ERR_OFFSET, /* offset_cm not finite */
    LEVEL_SENSOR_ERR_DELAY,  /* delay_s < 0 or longer than the history holds */
    LEVEL_SENSOR_ERR_RANGE,  /* range_min_cm >= range_max_cm or not finite */
    LEVEL_SENSOR_ERR_SPIKE,  /* spike_probability not in [0, 1] */
    LEVEL_SENSOR_ERR_FAULT,  /* unknown fault code or non-finite magnitude */
} level_sensor_status_t;

typedef struct {
    double step_s;       /* plant sample period at which level_sensor_step is called, (0, 1] s */
    double rate_hz;      /* sample rate, (0, 1/step_s] Hz */
    double noise_std_cm; /* standard deviation of the additive Gaussian noise, >= 0 cm */
    double quant_cm;     /* quantisation step, >= 0 cm (0: none) */
    double offset_cm;    /* additive offset error, cm */
    double gain;         /* gain error factor, > 0 (1: ideal) */
    double delay_s;      /* transport delay, [0, (LEVEL_SENSOR_HISTORY_LEN - 2) * step_s] s */
    double range_min_cm; /* measuring range; readings are clamped to it, cm */
    double range_max_cm;
    double spike_probability; /* per-sample probability of a spike after the first one, [0, 1] */
    uint64_t seed;            /* PRNG seed (any value) */
} level_sensor_config_t;

/* One plant step's output. */
typedef struct {
    bool send;                      /* true: a LEVEL frame is due now */
    double level_cm;                /* reading (meaningful when send) */
    bool under_range;               /* the reading was clamped up to range_min_cm */
    bool over_range;                /* the reading was clamped down to range_max_cm */
    bool corrupt_crc;               /* the node must corrupt the frame's CRC after encoding */
    level_sensor_counter_t counter; /* what the node does to the alive counter */
    double current_ma;              /* the 4-20 mA loop current of this reading (NAMUR NE 43) */
} level_sensor_sample_t;

/* xoshiro256** state: small, fast and with a well-known, seed-reproducible sequence. */
typedef struct {
    uint64_t s[4];
} level_sensor_rng_t;

typedef struct {
    level_sensor_config_t cfg;
    uint64_t period_us; /* sample period */
    uint64_t next_due_us;
    double delay_steps;                       /* delay in plant samples */
    double history[LEVEL_SENSOR_HISTORY_LEN]; /* ring of true levels, one per plant step */
    uint32_t head;                            /* index of the newest entry */
    uint32_t filled;                          /* entries written, saturates at LEVEL_SENSOR_HISTORY_LEN */
    level_sensor_rng_t noise_rng;
    level_sensor_rng_t spike_rng;
    level_sensor_rng_t burst_rng; /* NOISE fault only */
    bool burst_have_spare;
    double burst_spare;
    bool have_spare; /* Box-Muller yields two normals; the second is kept for the next sample */
    double spare;
    level_sensor_fault_t fault;
    double fault_magnitude; /* cm (spike, noise, offset), cm/s (drift), s (delay) or a factor (gain) */
    uint64_t fault_start_us;
    bool spike_pending;     /* the first sample of a SPIKE fault always spikes */
    bool counter_jump_next; /* WRONG_COUNTER alternates repeat / jump */
    bool have_last;
    double last_level_cm;   /* last reading produced (what STUCK holds) */
    double last_current_ma; /* its loop current */
    uint64_t samples;       /* readings produced (including stuck ones), excluding dropouts */
} level_sensor_t;

/* Validates cfg (see level_sensor_status_t) and resets the sensor: no fault, magnitude 0, history empty.
 * On an error the sensor is unusable. */
level_sensor_status_t level_sensor_init(level_sensor_t *self, const level_sensor_config_t *cfg);

/* Starts (or changes to) a fault at plant time now_us; LEVEL_SENSOR_FAULT_NONE ends it. Setting the
 * fault already active keeps its start time. Returns LEVEL_SENSOR_ERR_FAULT for an unknown code. */
level_sensor_status_t level_sensor_set_fault(level_sensor_t *self, level_sensor_fault_t fault,
                                             uint64_t now_us);

/* Fault magnitude: cm for SPIKE, NOISE (standard deviation) and OFFSET, cm/s for DRIFT, s for DELAY, a
 * factor for GAIN (ignored by the others). Takes effect at the next sample. */
level_sensor_status_t level_sensor_set_fault_magnitude(level_sensor_t *self, double magnitude);

level_sensor_fault_t level_sensor_fault(const level_sensor_t *self);

/* True for the faults a self-diagnosing sensor announces (every one except DROPOUT, FAIL_LOW, FAIL_HIGH
 * and WIRE_BREAK: a silent node and a broken loop are only seen from outside). */
bool level_sensor_reported(level_sensor_fault_t fault);

/* Records true_level_cm at plant time now_us and fills *out. Must be called once per plant step, at
 * now_us = k * step_s (the delay is counted in calls). */
void level_sensor_step(level_sensor_t *self, uint64_t now_us, double true_level_cm,
                       level_sensor_sample_t *out);

/* Readable name of a fault ("none", "stuck", ...), NULL for an unknown code. */
const char *level_sensor_fault_name(level_sensor_fault_t fault);

const char *level_sensor_strerror(level_sensor_status_t status);

#endif
