/* The emulated high-high level switches: switch point, hysteresis, debounce, faults and the trip output. */
#include "test_util.h"

#include <string.h>

#include "level_switch.h"

#define STEP_US 10000u

static level_switch_config_t config(void)
{
    const level_switch_config_t c = {.trip_cm = {28.5, 27.0}, .hysteresis_cm = 0.5, .debounce_s = 0.02};
    return c;
}

static void init(level_switch_t *s)
{
    const level_switch_config_t c = config();
    assert_int_equal(level_switch_init(s, &c), LEVEL_SWITCH_OK);
}

/* Steps n plant periods from *t_us with constant true levels. */
static void hold(level_switch_t *s, uint64_t *t_us, unsigned n, double h1, double h2)
{
    const double h[2] = {h1, h2};
    for (unsigned k = 0; k < n; ++k) {
        level_switch_step(s, *t_us, h);
        *t_us += STEP_US;
    }
}

static void test_config_errors(void **state)
{
    (void)state;
    level_switch_t s;
    level_switch_config_t c = config();
    c.trip_cm[1] = 0.0;
    assert_int_equal(level_switch_init(&s, &c), LEVEL_SWITCH_ERR_TRIP);
    c = config();
    c.trip_cm[0] = NAN;
    assert_int_equal(level_switch_init(&s, &c), LEVEL_SWITCH_ERR_TRIP);
    c = config();
    c.hysteresis_cm = 27.0; /* not below trip2 */
    assert_int_equal(level_switch_init(&s, &c), LEVEL_SWITCH_ERR_HYSTERESIS);
    c = config();
    c.debounce_s = -0.01;
    assert_int_equal(level_switch_init(&s, &c), LEVEL_SWITCH_ERR_DEBOUNCE);
    assert_string_equal(level_switch_strerror(LEVEL_SWITCH_ERR_TRIP), "switch point must be in (0, 50] cm");
    init(&s);
    assert_int_equal(level_switch_set_fault(&s, 2, LEVEL_SWITCH_FAULT_NONE), LEVEL_SWITCH_ERR_FAULT);
    assert_int_equal(level_switch_set_fault(&s, 0, (level_switch_fault_t)9), LEVEL_SWITCH_ERR_FAULT);
}

/* Each tank's own switch point: tank 2 trips at 27 cm, tank 1 not below 28.5 cm. */
static void test_trip_point_per_tank(void **state)
{
    (void)state;
    level_switch_t s;
    init(&s);
    uint64_t t = 0;
    hold(&s, &t, 10, 28.49, 26.99);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
    assert_int_equal(level_switch_state(&s, 1), LEVEL_SWITCH_HEALTHY);
    assert_false(level_switch_trip_output(&s));
    hold(&s, &t, 10, 28.49, 27.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
    assert_int_equal(level_switch_state(&s, 1), LEVEL_SWITCH_TRIPPED);
    assert_true(level_switch_trip_output(&s));
    hold(&s, &t, 10, 28.5, 27.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
    assert_int_equal(s.trips[0], 1);
    assert_int_equal(s.trips[1], 1);
}

/* Debounce 20 ms: the level must be at/above the point at three instants 0, 10, 20 ms; a two-sample
 * splash does nothing; the same holds for the release. */
static void test_debounce(void **state)
{
    (void)state;
    level_switch_t s;
    init(&s);
    uint64_t t = 0;
    hold(&s, &t, 2, 29.0, 0.0);
    hold(&s, &t, 1, 28.0, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
    hold(&s, &t, 2, 29.0, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
    hold(&s, &t, 1, 29.0, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
    hold(&s, &t, 2, 20.0, 0.0);
    hold(&s, &t, 1, 29.0, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
    hold(&s, &t, 3, 20.0, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
    /* Debounce 0: the first sample at the point trips. */
    level_switch_config_t c = config();
    c.debounce_s = 0.0;
    assert_int_equal(level_switch_init(&s, &c), LEVEL_SWITCH_OK);
    t = 0;
    hold(&s, &t, 1, 28.5, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
}

/* Hysteresis 0.5 cm: tripped at 28.5 cm, the switch stays tripped down to 28.0 cm inclusive and
 * releases below; a NaN level changes nothing. */
static void test_hysteresis(void **state)
{
    (void)state;
    level_switch_t s;
    init(&s);
    uint64_t t = 0;
    hold(&s, &t, 3, 28.6, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
    hold(&s, &t, 10, 28.2, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
    hold(&s, &t, 10, 28.0, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
    hold(&s, &t, 10, NAN, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED);
    hold(&s, &t, 3, 27.99, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
    assert_false(level_switch_trip_output(&s));
    hold(&s, &t, 10, 28.4, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
}

/* Faults: stuck_healthy never trips (no trip output either), spurious_trip and wire_break open the loop at
 * any level; the level keeps being followed underneath; a dead node keeps its trip output. */
static void test_faults(void **state)
{
    (void)state;
    level_switch_t s;
    init(&s);
    uint64_t t = 0;
    assert_int_equal(level_switch_set_fault(&s, 0, LEVEL_SWITCH_FAULT_STUCK_HEALTHY), LEVEL_SWITCH_OK);
    hold(&s, &t, 10, 35.0, 0.0);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_HEALTHY);
    assert_false(level_switch_trip_output(&s));
    assert_int_equal(level_switch_set_fault(&s, 0, LEVEL_SWITCH_FAULT_NONE), LEVEL_SWITCH_OK);
    assert_int_equal(level_switch_state(&s, 0), LEVEL_SWITCH_TRIPPED); /* the float was up all along */

    init(&s);
    t = 0;
    assert_int_equal(level_switch_set_fault(&s, 1, LEVEL_SWITCH_FAULT_SPURIOUS_TRIP), LEVEL_SWITCH_OK);
    hold(&s, &t, 1, 5.0, 5.0);
    assert_int_equal(level_switch_state(&s, 1), LEVEL_SWITCH_TRIPPED);
    assert_true(level_switch_trip_output(&s));
    assert_int_equal(s.trips[1], 0); /* not a trip by the level */
    assert_int_equal(level_switch_set_fault(&s, 1, LEVEL_SWITCH_FAULT_WIRE_BREAK), LEVEL_SWITCH_OK);
    assert_int_equal(level_switch_state(&s, 1), LEVEL_SWITCH_FAULT);
    assert_true(level_switch_trip_output(&s));
    assert_int_equal(level_switch_set_fault(&s, 1, LEVEL_SWITCH_FAULT_NONE), LEVEL_SWITCH_OK);
    assert_false(level_switch_trip_output(&s));

    level_switch_set_dead(&s, true);
    assert_true(level_switch_dead(&s));
    hold(&s, &t, 3, 29.0, 5.0);
    assert_true(level_switch_trip_output(&s));
    assert_string_equal(level_switch_fault_name(LEVEL_SWITCH_FAULT_WIRE_BREAK), "wire_break");
    assert_null(level_switch_fault_name((level_switch_fault_t)9));
    assert_int_equal(level_switch_state(&s, 7), LEVEL_SWITCH_HEALTHY);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config_errors), cmocka_unit_test(test_trip_point_per_tank),
        cmocka_unit_test(test_debounce),      cmocka_unit_test(test_hysteresis),
        cmocka_unit_test(test_faults),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
