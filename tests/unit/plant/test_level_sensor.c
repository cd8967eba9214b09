/* Error models, scheduling and injected faults of level_sensor. */
#include "test_util.h"

#include <string.h>

#include "level_sensor.h"

#define STEP_US 10000u

static level_sensor_config_t ideal_config(void)
{
    level_sensor_config_t cfg = {
        .step_s = 0.01,
        .rate_hz = 100.0,
        .noise_std_cm = 0.0,
        .quant_cm = 0.0,
        .offset_cm = 0.0,
        .gain = 1.0,
        .delay_s = 0.0,
        .range_min_cm = 0.0,
        .range_max_cm = 40.0,
        .spike_probability = 0.0,
        .seed = 1,
    };
    return cfg;
}

/* A sensor holds its whole delay line (64 KiB): static storage keeps it off the test's stack. */
static level_sensor_t sensor_a;
static level_sensor_t sensor_b;

static void test_config_errors(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.step_s = 0.0;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_STEP);
    cfg = ideal_config();
    cfg.rate_hz = 101.0;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_RATE);
    cfg.rate_hz = 0.0;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_RATE);
    cfg = ideal_config();
    cfg.noise_std_cm = -0.1;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_NOISE);
    cfg = ideal_config();
    cfg.quant_cm = NAN;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_QUANT);
    cfg = ideal_config();
    cfg.gain = 0.0;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_GAIN);
    cfg = ideal_config();
    cfg.offset_cm = INFINITY;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_OFFSET);
    cfg = ideal_config();
    cfg.delay_s = 0.01 * (double)LEVEL_SENSOR_HISTORY_LEN;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_DELAY);
    cfg = ideal_config();
    cfg.range_max_cm = 0.0;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_RANGE);
    cfg = ideal_config();
    cfg.spike_probability = 1.5;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_ERR_SPIKE);
    cfg = ideal_config();
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, (level_sensor_fault_t)42, 0), LEVEL_SENSOR_ERR_FAULT);
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, NAN), LEVEL_SENSOR_ERR_FAULT);
    assert_string_equal(level_sensor_strerror(LEVEL_SENSOR_ERR_RATE),
                        "sensor rate must be in (0, plant sample rate] Hz");
    assert_string_equal(level_sensor_fault_name(LEVEL_SENSOR_FAULT_WRONG_COUNTER), "wrong_counter");
    assert_null(level_sensor_fault_name((level_sensor_fault_t)99));
}

static void test_noise_statistics_and_seed(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.noise_std_cm = 0.5;
    cfg.seed = 42;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_init(&sensor_b, &cfg), LEVEL_SENSOR_OK);
    const unsigned n = 40000;
    double sum = 0.0;
    double sum2 = 0.0;
    unsigned within1 = 0;
    for (unsigned k = 0; k < n; ++k) {
        level_sensor_sample_t a;
        level_sensor_sample_t b;
        level_sensor_step(&sensor_a, (uint64_t)k * STEP_US, 10.0, &a);
        level_sensor_step(&sensor_b, (uint64_t)k * STEP_US, 10.0, &b);
        assert_true(a.send);
        assert_memory_equal(&a.level_cm, &b.level_cm, sizeof(double)); /* same seed: bit-identical */
        const double e = a.level_cm - 10.0;
        sum += e;
        sum2 += e * e;
        within1 += fabs(e) <= 0.5;
    }
    const double mean = sum / (double)n;
    const double std = sqrt(sum2 / n - mean * mean);
    /* 4 sigma of the estimators: mean sigma = 0.5/sqrt(n) = 0.0025, std sigma ~ 0.5/sqrt(2n) = 0.0018. */
    assert_double_near(mean, 0.0, 0.01);
    assert_double_near(std, 0.5, 0.0071);
    /* Gaussian: 68.27 % within one sigma. */
    assert_double_near((double)within1 / n, 0.6827, 0.01);

    cfg.seed = 43;
    assert_int_equal(level_sensor_init(&sensor_b, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t first_b;
    level_sensor_step(&sensor_b, 0, 10.0, &first_b);
    cfg.seed = 42;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t first_a;
    level_sensor_step(&sensor_a, 0, 10.0, &first_a);
    assert_true(fabs(first_a.level_cm - first_b.level_cm) > 0.0);
}

static void test_quantisation(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.quant_cm = 0.05;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    for (unsigned k = 0; k < 500; ++k) {
        const double h = 3.0 + 0.0137 * k;
        level_sensor_sample_t s;
        level_sensor_step(&sensor_a, (uint64_t)k * STEP_US, h, &s);
        assert_true(s.send);
        const double steps = s.level_cm / 0.05;
        assert_double_near(steps, round(steps), 1e-9);
        assert_true(fabs(s.level_cm - h) <= 0.025 + 1e-12);
    }
}

static void test_offset_and_gain(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.offset_cm = 0.3;
    cfg.gain = 1.02;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    for (unsigned k = 0; k < 100; ++k) {
        const double h = 0.25 * k;
        level_sensor_sample_t s;
        level_sensor_step(&sensor_a, (uint64_t)k * STEP_US, h, &s);
        assert_double_near(s.level_cm, 1.02 * h + 0.3, 1e-12);
        assert_false(s.under_range || s.over_range);
    }
}

static void test_range_clamp(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.offset_cm = -1.0;
    cfg.range_max_cm = 30.0;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    level_sensor_step(&sensor_a, 0, 0.5, &s);
    assert_double_near(s.level_cm, 0.0, 0.0);
    assert_true(s.under_range);
    assert_false(s.over_range);
    level_sensor_step(&sensor_a, STEP_US, 35.0, &s);
    assert_double_near(s.level_cm, 30.0, 0.0);
    assert_false(s.under_range);
    assert_true(s.over_range);
    level_sensor_step(&sensor_a, 2 * STEP_US, 11.0, &s);
    assert_double_near(s.level_cm, 10.0, 1e-12);
    assert_false(s.under_range || s.over_range);
}

static void test_delay_exact(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.delay_s = 0.05; /* 5 plant samples */
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    for (unsigned k = 0; k < 50; ++k) {
        level_sensor_sample_t s;
        level_sensor_step(&sensor_a, (uint64_t)k * STEP_US, 1.0 + 0.1 * k, &s);
        /* Before 5 samples exist the first level stands in for the older ones. */
        const double expected = 1.0 + 0.1 * (k >= 5 ? k - 5 : 0);
        assert_double_near(s.level_cm, expected, 1e-12);
    }
    cfg.delay_s = 0.025; /* 2.5 samples: linear interpolation between the plant samples */
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    for (unsigned k = 0; k < 20; ++k) {
        level_sensor_sample_t s;
        level_sensor_step(&sensor_a, (uint64_t)k * STEP_US, 0.1 * k, &s);
        if (k >= 3) {
            assert_double_near(s.level_cm, 0.1 * (k - 2.5), 1e-12);
        }
    }
}

static unsigned count_sends(double rate_hz, unsigned steps, unsigned *first_gap)
{
    level_sensor_config_t cfg = ideal_config();
    cfg.rate_hz = rate_hz;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    unsigned sends = 0;
    unsigned last = 0;
    *first_gap = 0;
    for (unsigned k = 0; k < steps; ++k) {
        level_sensor_sample_t s;
        level_sensor_step(&sensor_a, (uint64_t)k * STEP_US, 5.0, &s);
        if (s.send) {
            if (sends == 1) {
                *first_gap = k - last;
            }
            last = k;
            ++sends;
        }
    }
    return sends;
}

static void test_rate_scheduling(void **state)
{
    (void)state;
    unsigned gap = 0;
    assert_int_equal(count_sends(100.0, 100, &gap), 100);
    assert_int_equal(gap, 1);
    assert_int_equal(count_sends(20.0, 100, &gap), 20);
    assert_int_equal(gap, 5);
    /* 30 Hz does not divide 100 Hz: still 30 samples per second, at the first plant step after each due time.
     */
    assert_int_equal(count_sends(30.0, 100, &gap), 30);
    assert_int_equal(gap, 4);
    assert_int_equal(count_sends(1.0, 1000, &gap), 10);
    assert_int_equal(gap, 100);
}

static void test_fault_stuck(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    level_sensor_step(&sensor_a, 0, 7.25, &s);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_STUCK, STEP_US), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_fault(&sensor_a), LEVEL_SENSOR_FAULT_STUCK);
    for (unsigned k = 1; k < 20; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 7.25 + k, &s);
        assert_true(s.send);
        assert_double_near(s.level_cm, 7.25, 0.0);
    }
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_NONE, 20 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 20 * STEP_US, 9.0, &s);
    assert_double_near(s.level_cm, 9.0, 0.0);
}

static void test_fault_dropout(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_DROPOUT, 0), LEVEL_SENSOR_OK);
    for (unsigned k = 0; k < 10; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 5.0, &s);
        assert_false(s.send);
    }
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_NONE, 10 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 10 * STEP_US, 5.0, &s);
    assert_true(s.send);
}

static void test_fault_spike(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, 4.0), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_SPIKE, 0), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    /* Probability 0: exactly one spike, on the first sample of the fault. */
    for (unsigned k = 0; k < 100; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 5.0, &s);
        assert_double_near(s.level_cm, k == 0 ? 9.0 : 5.0, 1e-12);
    }
    cfg.spike_probability = 0.1;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, -2.0), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_SPIKE, 0), LEVEL_SENSOR_OK);
    unsigned spikes = 0;
    const unsigned n = 20000;
    for (unsigned k = 0; k < n; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 5.0, &s);
        if (fabs(s.level_cm - 5.0) > 0.0) {
            assert_double_near(s.level_cm, 3.0, 1e-12);
            ++spikes;
        }
    }
    /* Binomial(n, 0.1): sigma = 42; allow 5 sigma. */
    assert_in_range(spikes, 2000 - 210, 2000 + 210);
}

static void test_fault_drift(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    for (unsigned k = 0; k < 100; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 5.0, &s);
    }
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, 0.2), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_DRIFT, 100 * STEP_US),
                     LEVEL_SENSOR_OK);
    for (unsigned k = 100; k < 600; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 5.0, &s);
        assert_double_near(s.level_cm, 5.0 + 0.2 * (k - 100) * 0.01, 1e-9);
    }
}

static void test_fault_bad_crc_and_counter(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    level_sensor_step(&sensor_a, 0, 5.0, &s);
    assert_false(s.corrupt_crc);
    assert_int_equal(s.counter, LEVEL_SENSOR_COUNTER_NORMAL);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_BAD_CRC, STEP_US), LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, STEP_US, 5.0, &s);
    assert_true(s.send);
    assert_true(s.corrupt_crc);
    assert_double_near(s.level_cm, 5.0, 0.0);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_WRONG_COUNTER, 2 * STEP_US),
                     LEVEL_SENSOR_OK);
    const level_sensor_counter_t expected[] = {LEVEL_SENSOR_COUNTER_REPEAT, LEVEL_SENSOR_COUNTER_JUMP_AHEAD,
                                               LEVEL_SENSOR_COUNTER_REPEAT, LEVEL_SENSOR_COUNTER_JUMP_AHEAD};
    for (unsigned k = 0; k < 4; ++k) {
        level_sensor_step(&sensor_a, (2 + k) * STEP_US, 5.0, &s);
        assert_true(s.send);
        assert_false(s.corrupt_crc);
        assert_int_equal(s.counter, expected[k]);
    }
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_NONE, 6 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 6 * STEP_US, 5.0, &s);
    assert_int_equal(s.counter, LEVEL_SENSOR_COUNTER_NORMAL);
}

/* Fail low / high: the loop's end of span with the range bit, whatever the level; not self-reported. */
static void test_fault_fail_low_and_high(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.range_min_cm = 0.0;
    cfg.range_max_cm = 40.0;
    cfg.noise_std_cm = 0.05;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    level_sensor_step(&sensor_a, 0, 12.0, &s);
    assert_false(s.under_range);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_FAIL_LOW, STEP_US),
                     LEVEL_SENSOR_OK);
    for (unsigned k = 1; k < 20; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 12.0 + k, &s);
        assert_true(s.send);
        assert_true(s.under_range);
        assert_false(s.over_range);
        assert_double_near(s.level_cm, 0.0, 0.0);
    }
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_FAIL_HIGH, 20 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 20 * STEP_US, 12.0, &s);
    assert_true(s.over_range);
    assert_double_near(s.level_cm, 40.0, 0.0);
    assert_false(level_sensor_reported(LEVEL_SENSOR_FAULT_FAIL_LOW));
    assert_false(level_sensor_reported(LEVEL_SENSOR_FAULT_FAIL_HIGH));
    assert_false(level_sensor_reported(LEVEL_SENSOR_FAULT_DROPOUT));
    assert_true(level_sensor_reported(LEVEL_SENSOR_FAULT_NOISE));
    assert_string_equal(level_sensor_fault_name(LEVEL_SENSOR_FAULT_FAIL_LOW), "fail_low");
    assert_string_equal(level_sensor_fault_name(LEVEL_SENSOR_FAULT_GAIN), "gain");
}

/* Offset, gain and extra delay act on the reading exactly as stated; ending the fault restores it. */
static void test_fault_offset_gain_delay(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t s;
    /* A ramp: level = k * 0.01 cm at step k, so a delay of d s reads d cm low. */
    for (unsigned k = 0; k < 300; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 0.01 * k, &s);
    }
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, 1.5), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_OFFSET, 300 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 300 * STEP_US, 3.0, &s);
    assert_double_near(s.level_cm, 4.5, 1e-12);
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, 0.8), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_GAIN, 301 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 301 * STEP_US, 3.01, &s);
    assert_double_near(s.level_cm, 0.8 * 3.01, 1e-12);
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, 1.0), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_DELAY, 302 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 302 * STEP_US, 3.02, &s);
    assert_double_near(s.level_cm, 2.02, 1e-9);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_NONE, 303 * STEP_US),
                     LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, 303 * STEP_US, 3.03, &s);
    assert_double_near(s.level_cm, 3.03, 1e-12);
}

/* A noise burst has the standard deviation asked for, and leaves the nominal noise sequence alone. */
static void test_fault_noise_burst(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config();
    cfg.noise_std_cm = 0.02;
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_init(&sensor_b, &cfg), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault_magnitude(&sensor_a, 0.5), LEVEL_SENSOR_OK);
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_NOISE, 0), LEVEL_SENSOR_OK);
    double sum = 0.0, sum2 = 0.0;
    const unsigned n = 4000;
    level_sensor_sample_t a, b;
    for (unsigned k = 0; k < n; ++k) {
        level_sensor_step(&sensor_a, k * STEP_US, 20.0, &a);
        level_sensor_step(&sensor_b, k * STEP_US, 20.0, &b);
        const double burst = a.level_cm - b.level_cm; /* the same nominal noise in both */
        sum += burst;
        sum2 += burst * burst;
    }
    const double mean = sum / (double)n;
    const double sd = sqrt(sum2 / (double)n - mean * mean);
    assert_true(fabs(mean) < 0.05);
    assert_true(sd > 0.46 && sd < 0.54);
}

/* NAMUR NE 43: the loop current of a reading over the span, its saturation, and the failure currents. */
static void test_ne43_loop_current(void **state)
{
    (void)state;
    level_sensor_config_t cfg = ideal_config(); /* span 0 .. 40 cm */
    assert_int_equal(level_sensor_init(&sensor_a, &cfg), LEVEL_SENSOR_OK);
    level_sensor_sample_t out;
    const struct {
        double level_cm, ma;
        bool under, over;
    } cases[] = {{0.0, 4.0, false, false},  {10.0, 8.0, false, false}, {40.0, 20.0, false, false},
                 {-0.2, 3.92, true, false}, {-5.0, 3.8, true, false},  {41.0, 20.4, false, true},
                 {45.0, 20.5, false, true}};
    uint64_t t = 0;
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++, t += STEP_US) {
        level_sensor_step(&sensor_a, t, cases[i].level_cm, &out);
        assert_true(out.send);
        assert_double_near(out.current_ma, cases[i].ma, 1e-9);
        assert_int_equal(out.under_range, cases[i].under);
        assert_int_equal(out.over_range, cases[i].over);
    }
    const struct {
        level_sensor_fault_t fault;
        double ma;
        double level_cm;
    } failures[] = {{LEVEL_SENSOR_FAULT_FAIL_LOW, LEVEL_SENSOR_NE43_FAIL_LOW_MA, 0.0},
                    {LEVEL_SENSOR_FAULT_FAIL_HIGH, LEVEL_SENSOR_NE43_FAIL_HIGH_MA, 40.0},
                    {LEVEL_SENSOR_FAULT_WIRE_BREAK, 0.0, 0.0}};
    for (size_t i = 0; i < sizeof failures / sizeof failures[0]; i++, t += STEP_US) {
        assert_int_equal(level_sensor_set_fault(&sensor_a, failures[i].fault, t), LEVEL_SENSOR_OK);
        level_sensor_step(&sensor_a, t, 20.0, &out);
        assert_double_near(out.current_ma, failures[i].ma, 1e-12);
        assert_double_near(out.level_cm, failures[i].level_cm, 1e-12);
        /* NE 43: outside 3.6 .. 21 mA is a failed transmitter. */
        assert_true(out.current_ma < 3.6 || out.current_ma > 21.0);
    }
    assert_false(level_sensor_reported(LEVEL_SENSOR_FAULT_WIRE_BREAK));
    assert_string_equal(level_sensor_fault_name(LEVEL_SENSOR_FAULT_WIRE_BREAK), "wire_break");
    /* STUCK holds the current of the reading it holds. */
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_NONE, t), LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, t, 10.0, &out);
    t += STEP_US;
    assert_int_equal(level_sensor_set_fault(&sensor_a, LEVEL_SENSOR_FAULT_STUCK, t), LEVEL_SENSOR_OK);
    level_sensor_step(&sensor_a, t, 30.0, &out);
    assert_double_near(out.current_ma, 8.0, 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test(test_noise_statistics_and_seed),
        cmocka_unit_test(test_quantisation),
        cmocka_unit_test(test_offset_and_gain),
        cmocka_unit_test(test_range_clamp),
        cmocka_unit_test(test_delay_exact),
        cmocka_unit_test(test_rate_scheduling),
        cmocka_unit_test(test_fault_stuck),
        cmocka_unit_test(test_fault_dropout),
        cmocka_unit_test(test_fault_spike),
        cmocka_unit_test(test_fault_drift),
        cmocka_unit_test(test_fault_bad_crc_and_counter),
        cmocka_unit_test(test_fault_fail_low_and_high),
        cmocka_unit_test(test_ne43_loop_current),
        cmocka_unit_test(test_fault_offset_gain_delay),
        cmocka_unit_test(test_fault_noise_burst),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
