/* bus_budget: frame bits with worst-case stuffing, load and the shortest period within a limit. */
#include "test_util.h"

#include <string.h>

#include "bus_budget.h"

static void frame_bits_match_the_standard_formula(void **state)
{
    (void)state;
    /* 47 + 8n bits, plus floor((34 + 8n - 1) / 4) stuff bits at worst (docs/controller.md's figures). */
    assert_int_equal(bus_budget_frame_bits(8, false), 111);
    assert_int_equal(bus_budget_frame_bits(8, true), 135);
    assert_int_equal(bus_budget_frame_bits(4, true), 95);
    assert_int_equal(bus_budget_frame_bits(3, true), 85);
    assert_int_equal(bus_budget_frame_bits(1, false), 55);
    assert_int_equal(bus_budget_frame_bits(1, true), 65);
    assert_int_equal(bus_budget_frame_bits(0, true), 55);
}

static void load_scales_the_period_frames_only(void **state)
{
    (void)state;
    const bus_budget_frame_t frames[] = {
        {.name = "A", .dlc = 8, .cycle_ms = 10, .per_period = true},
        {.name = "HB", .dlc = 1, .cycle_ms = 100, .per_period = false},
        {.name = "EV", .dlc = 8, .cycle_ms = 0, .per_period = false},
    };
    bus_budget_row_t rows[3];
    bus_budget_total_t total;
    assert_int_equal(bus_budget_compute(frames, 3, 0.01, 500000.0, rows, &total, NULL), BUS_BUDGET_OK);
    assert_double_near(rows[0].bps_worst, 13500.0, 1e-9);
    assert_double_near(rows[1].bps_worst, 650.0, 1e-9);
    assert_double_near(rows[2].bps_worst, 0.0, 1e-12);
    assert_double_near(total.bps_worst, 14150.0, 1e-9);
    assert_double_near(total.load_worst, 14150.0 / 500000.0, 1e-12);
    assert_double_near(total.bps_nominal, 11100.0 + 550.0, 1e-9);
    /* Twice the period: the period frame halves, the heartbeat stays. */
    assert_int_equal(bus_budget_compute(frames, 3, 0.02, 500000.0, rows, &total, NULL), BUS_BUDGET_OK);
    assert_double_near(total.bps_worst, 6750.0 + 650.0, 1e-9);
}

static void min_period_inverts_the_load(void **state)
{
    (void)state;
    const bus_budget_frame_t frames[] = {
        {.name = "A", .dlc = 8, .cycle_ms = 10, .per_period = true},
        {.name = "HB", .dlc = 1, .cycle_ms = 100, .per_period = false},
    };
    double s = 0.0;
    assert_int_equal(bus_budget_min_period(frames, 2, 250000.0, 0.10, &s, NULL), BUS_BUDGET_OK);
    /* 135 / S + 650 = 25000 */
    assert_double_near(s, 135.0 / 24350.0, 1e-12);
    bus_budget_total_t total;
    assert_int_equal(bus_budget_compute(frames, 2, s, 250000.0, NULL, &total, NULL), BUS_BUDGET_OK);
    assert_double_near(total.load_worst, 0.10, 1e-12);
    /* The heartbeat alone above the limit: no period helps. */
    tank_error_t err;
    assert_int_equal(bus_budget_min_period(frames, 2, 5000.0, 0.10, &s, &err), BUS_BUDGET_ERR_UNREACHABLE);
    assert_non_null(strstr(err.message, "do not scale"));
}

static void bad_input_is_refused_with_a_reason(void **state)
{
    (void)state;
    const bus_budget_frame_t bad[] = {{.name = "FD", .dlc = 12, .cycle_ms = 10}};
    bus_budget_total_t total;
    tank_error_t err;
    assert_int_equal(bus_budget_compute(bad, 1, 0.01, 500000.0, NULL, &total, &err), BUS_BUDGET_ERR_FRAME);
    assert_non_null(strstr(err.message, "FD"));
    const bus_budget_frame_t ok[] = {{.name = "A", .dlc = 1, .cycle_ms = 10}};
    assert_int_equal(bus_budget_compute(ok, 1, 0.0, 500000.0, NULL, &total, &err), BUS_BUDGET_ERR_ARG);
    assert_int_equal(bus_budget_compute(ok, 1, 0.01, NAN, NULL, &total, &err), BUS_BUDGET_ERR_ARG);
    assert_int_equal(bus_budget_compute(NULL, 0, 0.01, 500000.0, NULL, &total, &err), BUS_BUDGET_ERR_ARG);
    double s;
    assert_int_equal(bus_budget_min_period(ok, 1, 500000.0, 1.5, &s, &err), BUS_BUDGET_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(frame_bits_match_the_standard_formula),
        cmocka_unit_test(load_scales_the_period_frames_only),
        cmocka_unit_test(min_period_inverts_the_load),
        cmocka_unit_test(bad_input_is_refused_with_a_reason),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
