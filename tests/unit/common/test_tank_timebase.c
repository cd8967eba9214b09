/* CMocka tests of tank_timebase with a fake clock: lockstep times are exact integer products, realtime and
 * scaled pacing (jitter, overruns, the process time reached), argument checks. */
#include "tank_timebase.h"

#include "../test_util.h"

#include <math.h>

typedef struct {
    uint64_t now_us;
    unsigned reads;
} fake_clock_t;

static uint64_t fake_now(void *user)
{
    fake_clock_t *c = user;
    c->reads++;
    return c->now_us;
}

static tank_clock_t clock_of(fake_clock_t *c)
{
    return (tank_clock_t){.now_us = fake_now, .user = c};
}

static void test_rejects_bad_arguments(void **state)
{
    (void)state;
    tank_timebase_t tb;
    fake_clock_t c = {0};
    const tank_clock_t none = {0};
    assert_int_equal(tank_timebase_init(&tb, (tank_timebase_mode_t)7, 10000, 1.0, clock_of(&c)),
                     TANK_TIMEBASE_ERR_MODE);
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_LOCKSTEP, 0, 1.0, none), TANK_TIMEBASE_ERR_PERIOD);
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_SCALED, 10000, 0.0, clock_of(&c)),
                     TANK_TIMEBASE_ERR_SCALE);
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_SCALED, 10000, NAN, clock_of(&c)),
                     TANK_TIMEBASE_ERR_SCALE);
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_REALTIME, 10000, 1.0, none),
                     TANK_TIMEBASE_ERR_CLOCK);
    assert_string_equal(tank_timebase_strerror(TANK_TIMEBASE_ERR_CLOCK), "realtime and scaled need a clock");
    /* The scale of a mode that is not scaled is ignored, whatever it is. */
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_REALTIME, 10000, -3.0, clock_of(&c)),
                     TANK_TIMEBASE_OK);
    assert_double_near(tb.scale, 1.0, 0.0);
}

static void test_lockstep_is_integer_and_reads_no_clock(void **state)
{
    (void)state;
    tank_timebase_t tb;
    const tank_clock_t none = {0};
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_LOCKSTEP, 10000, 5.0, none), TANK_TIMEBASE_OK);
    tank_timebase_start(&tb);
    assert_int_equal(tank_timebase_lockstep_us(&tb), 0);
    tank_timebase_tick_t tick;
    assert_false(tank_timebase_tick(&tb, &tick));
    uint64_t t = 0;
    for (unsigned i = 0; i < 100000u; i++) {
        t = tank_timebase_advance(&tb);
    }
    /* 100000 periods of 10 ms: exactly 1000 s, no accumulated rounding. */
    assert_int_equal(t, 1000000000u);
    assert_int_equal(tank_timebase_periods(&tb), 100000u);
    assert_int_equal(tank_timebase_lockstep_us(&tb), 1000000000u);
    assert_int_equal(tank_timebase_overruns(&tb), 0);
}

static void test_realtime_pacing(void **state)
{
    (void)state;
    fake_clock_t c = {.now_us = 5000000};
    tank_timebase_t tb;
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_REALTIME, 10000, 1.0, clock_of(&c)),
                     TANK_TIMEBASE_OK);
    assert_int_equal(c.reads, 0);
    tank_timebase_start(&tb);
    assert_int_equal(c.reads, 1);
    assert_int_equal(tank_timebase_next_deadline_us(&tb), 5010000);
    tank_timebase_tick_t tick;
    c.now_us = 5009999;
    assert_false(tank_timebase_tick(&tb, &tick));
    assert_int_equal(tank_timebase_now_us(&tb), 9999);
    c.now_us = 5010250;
    assert_true(tank_timebase_tick(&tb, &tick));
    assert_int_equal(tick.late_us, 250);
    assert_int_equal(tick.missed, 0);
    assert_int_equal(tick.time_us, 10000);
    /* 3.2 periods late: an overrun, three periods missed, time jumps to the last deadline reached. */
    c.now_us = 5052000;
    assert_true(tank_timebase_tick(&tb, &tick));
    assert_int_equal(tick.missed, 3);
    assert_int_equal(tick.late_us, 32000);
    assert_int_equal(tick.time_us, 50000);
    assert_int_equal(tank_timebase_overruns(&tb), 1);
    assert_int_equal(tank_timebase_max_late_us(&tb), 32000);
    assert_int_equal(tank_timebase_next_deadline_us(&tb), 5060000);
    assert_false(tank_timebase_tick(&tb, &tick));
}

static void test_scaled_pacing(void **state)
{
    (void)state;
    fake_clock_t c = {.now_us = 1000};
    tank_timebase_t tb;
    /* 10 ms of process time at scale 4: a deadline every 2.5 ms of wall clock. */
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_SCALED, 10000, 4.0, clock_of(&c)),
                     TANK_TIMEBASE_OK);
    assert_int_equal(tb.wall_period_us, 2500);
    tank_timebase_start(&tb);
    tank_timebase_tick_t tick;
    c.now_us = 1000 + 2500;
    assert_true(tank_timebase_tick(&tb, &tick));
    assert_int_equal(tick.time_us, 10000);
    c.now_us = 1000 + 5001;
    assert_int_equal(tank_timebase_now_us(&tb), 20004);
    assert_true(tank_timebase_tick(&tb, &tick));
    assert_int_equal(tick.late_us, 1);
    assert_int_equal(tick.time_us, 20000);
    /* A wall period that would round to 0 paces at 1 us; 1 ms at scale 1000 is exactly 1 us. */
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_SCALED, 1000, 1000.0, clock_of(&c)),
                     TANK_TIMEBASE_OK);
    assert_int_equal(tb.wall_period_us, 1);
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_SCALED, 1, 1000.0, clock_of(&c)),
                     TANK_TIMEBASE_OK);
    assert_int_equal(tb.wall_period_us, 1);
    /* Rounding to the nearest us: 10000 / 3 = 3333.33 -> 3333. */
    assert_int_equal(tank_timebase_init(&tb, TANK_TIMEBASE_SCALED, 10000, 3.0, clock_of(&c)),
                     TANK_TIMEBASE_OK);
    assert_int_equal(tb.wall_period_us, 3333);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rejects_bad_arguments),
        cmocka_unit_test(test_lockstep_is_integer_and_reads_no_clock),
        cmocka_unit_test(test_realtime_pacing),
        cmocka_unit_test(test_scaled_pacing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
