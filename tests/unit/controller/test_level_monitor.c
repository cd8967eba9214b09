/*
 * level_monitor's rate check at its threshold: a reading change equal to the bound (sum over the window of
 * each period's larger rate bound, times the period, plus rate_noise, in floating point as the check
 * computes it) is plausible and the next double above it is not, in both directions. The check decides
 * most periods on lower bounds of those sums (a running fixed-point sum); this pins that the shortcut never
 * changes a decision, where a sum with a different rounding would (summing the window oldest first fails
 * here). Low levels (a reading's ulp about the threshold's) and no noise allowance keep that visible.
 */
#include "level_monitor.h"

#include "../test_util.h"
#include "supervisor.h"

#define PERIOD_S 0.01
#define WINDOW_PERIODS 10u
#define A1_CM2 15.5
#define A3 1.6
#define A1 1.8
#define Q_MAX 300.0
#define UNC 0.25
#define DIST1 2.0
#define NOISE_CM 0.0
#define H1_CM 0.06
#define H2_CM 0.02

static level_monitor_config_t config(void)
{
    return (level_monitor_config_t){
        .period_s = PERIOD_S,
        .area1_cm2 = A1_CM2,
        .area2_cm2 = 15.5,
        .a1 = A1,
        .a2 = 1.7,
        .a3 = A3,
        .q_max_cm3s = Q_MAX,
        .pump_lag_s = 1.0,
        .uncertainty = UNC,
        .disturbance1_cm3s = DIST1,
        .disturbance2_cm3s = 2.0,
        .rate = true,
        .rate_window_s = PERIOD_S * WINDOW_PERIODS,
        .rate_noise_cm = NOISE_CM,
        .frozen_time_s = 1.0,
        .frozen_flow_cm3s = 10.0,
        .consistency_time_s = 1.0,
        .residual_tau_s = 1.0,
        .residual_time_s = 1.0,
    };
}

/* Readings of LEVEL1 (LEVEL2 stays at H2_CM): HISTORY_PERIODS of them, the last one tested. */
#define HISTORY_PERIODS (3u * WINDOW_PERIODS)

/* The bits of the period of the last reading h1[HISTORY_PERIODS - 1]; the earlier ones must be plausible. */
static uint32_t last_bits(const double *h1)
{
    static level_monitor_t m;
    const level_monitor_config_t cfg = config();
    assert_int_equal(level_monitor_init(&m, &cfg, NULL), LEVEL_MONITOR_OK);
    level_monitor_input_t in = {.level_cm = {H1_CM, H2_CM}, .usable = {true, true}, .q_cmd_cm3s = 0.0};
    uint32_t bits = 0;
    for (unsigned k = 0; k < HISTORY_PERIODS; k++) {
        in.level_cm[0] = h1[k];
        bits = level_monitor_step(&m, &in);
        if (k + 1u < HISTORY_PERIODS) {
            assert_int_equal(bits, 0u);
        }
    }
    assert_int_equal(bits & ~CTRL_FAULT_LEVEL1_IMPLAUSIBLE, 0u);
    if (bits != 0u) {
        assert_int_equal(level_monitor_why(&m, 1), LEVEL_MONITOR_CHECK_RATE);
    }
    return bits;
}

/* Tank 1's bounds with H2 < H1 and the pump off (q_fb 0), as the monitor computes them: the rise bound is
 * the inflated q_max and disturbance over the shrunk area at every reading; the fall bound the inflated
 * outflows at the reading h and the disturbance over the shrunk area. */
static double rise_bound(double h)
{
    (void)h;
    return ((1.0 + UNC) * Q_MAX + DIST1) / ((1.0 - UNC) * A1_CM2);
}

static double fall_bound(double h)
{
    return ((1.0 + UNC) * (A1 * sqrt(h) + A3 * sqrt(h - H2_CM)) + DIST1) / ((1.0 - UNC) * A1_CM2);
}

/* The threshold as the check computes it: from the newest period back, the larger bound of each period's
 * two ends, summed in that order, times the period, plus the noise allowance. */
static double threshold(const double *h1, double (*bound)(double))
{
    double sum = 0.0;
    for (unsigned k = 0; k < WINDOW_PERIODS; k++) {
        const unsigned now = HISTORY_PERIODS - 1u - k;
        sum += fmax(bound(h1[now]), bound(h1[now - 1u]));
    }
    return sum * PERIOD_S + NOISE_CM;
}

/* Readings around H1_CM that wobble by up to 20 um (distinct bounds, so the order of the sum matters), the
 * one a window before the last exactly H1_CM. */
static void wobble(double *h1, unsigned seed)
{
    for (unsigned k = 0; k < HISTORY_PERIODS; k++) {
        h1[k] = H1_CM + 0.002 * sin(0.7 * (double)(k * (seed + 1u)) + (double)seed);
    }
    h1[HISTORY_PERIODS - 1u - WINDOW_PERIODS] = H1_CM;
}

/* threshold() with the last reading replaced by h. */
static double threshold_at(const double *h1, double h, double (*bound)(double))
{
    double with[HISTORY_PERIODS];
    for (unsigned k = 0; k < HISTORY_PERIODS; k++) {
        with[k] = h1[k];
    }
    with[HISTORY_PERIODS - 1u] = h;
    return threshold(with, bound);
}

/* The last reading set to the first double whose change from H1_CM in the direction dir (1 rise, -1 fall)
 * exceeds the threshold (which depends on that reading through its bound), and to the double before it:
 * LEVEL1_IMPLAUSIBLE exactly for the first. */
static void check_threshold(unsigned seed, double dir, double (*bound)(double))
{
    double h1[HISTORY_PERIODS];
    wobble(h1, seed);
    double t = threshold_at(h1, H1_CM, bound);
    for (int it = 0; it < 3; it++) {
        t = threshold_at(h1, H1_CM + dir * t, bound);
    }
    double h = H1_CM + dir * t;
    for (int it = 0; it < 1000 && dir * (h - H1_CM) > threshold_at(h1, h, bound); it++) {
        h = nextafter(h, H1_CM);
    }
    for (int it = 0; it < 1000 && !(dir * (h - H1_CM) > threshold_at(h1, h, bound)); it++) {
        h = nextafter(h, dir * (double)INFINITY);
    }
    const double at = nextafter(h, H1_CM);
    assert_true(dir * (h - H1_CM) > threshold_at(h1, h, bound));
    assert_true(dir * (at - H1_CM) <= threshold_at(h1, at, bound));
    double *last = &h1[HISTORY_PERIODS - 1u];
    *last = at;
    assert_int_equal(last_bits(h1), 0u);
    *last = h;
    assert_int_equal(last_bits(h1), CTRL_FAULT_LEVEL1_IMPLAUSIBLE);
    /* Well inside and well beyond: the shortcut's cases. */
    *last = H1_CM + dir * 0.5 * t;
    assert_int_equal(last_bits(h1), 0u);
    *last = H1_CM + dir * 2.0 * t;
    assert_int_equal(last_bits(h1), CTRL_FAULT_LEVEL1_IMPLAUSIBLE);
}

static void test_rise_threshold_is_exact(void **state)
{
    (void)state;
    for (unsigned seed = 0; seed < 8u; seed++) {
        check_threshold(seed, 1.0, rise_bound);
    }
}

static void test_fall_threshold_is_exact(void **state)
{
    (void)state;
    for (unsigned seed = 0; seed < 32u; seed++) {
        check_threshold(seed, -1.0, fall_bound);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rise_threshold_is_exact),
        cmocka_unit_test(test_fall_threshold_is_exact),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
