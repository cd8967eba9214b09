/* CMocka tests of tank_clock: deadline pacing arithmetic, the monotonic clock, absolute sleeps and the
 * timerfd helpers. */
#include "tank_clock.h"

#include "../test_util.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

static void test_pacer_init_rejects_zero_period(void **state)
{
    (void)state;
    tank_clock_pacer_t p = {.period_us = 77};
    assert_int_equal(tank_clock_pacer_init(&p, 0, 5), TANK_CLOCK_ERR_PERIOD);
    assert_int_equal(p.period_us, 77);
    assert_int_equal(tank_clock_pacer_init(&p, 10000, 5), TANK_CLOCK_OK);
    assert_int_equal(tank_clock_pacer_next_us(&p), 10005);
}

static void test_pacer_on_time_and_late(void **state)
{
    (void)state;
    tank_clock_pacer_t p;
    assert_int_equal(tank_clock_pacer_init(&p, 10000, 1000000), TANK_CLOCK_OK);
    tank_clock_tick_t t;
    assert_false(tank_clock_pacer_tick(&p, 1009999, &t));
    assert_true(tank_clock_pacer_tick(&p, 1010000, &t));
    assert_int_equal(t.deadline_us, 1010000);
    assert_int_equal(t.late_us, 0);
    assert_int_equal(t.missed, 0);
    /* 300 us late: jitter measured, the next deadline stays on the grid (no drift). */
    assert_true(tank_clock_pacer_tick(&p, 1020300, &t));
    assert_int_equal(t.late_us, 300);
    assert_int_equal(tank_clock_pacer_next_us(&p), 1030000);
    assert_int_equal(p.overruns, 0);
    assert_int_equal(p.max_late_us, 300);
    /* 2.5 periods late: one overrun, two deadlines skipped, next deadline in the future on the grid. */
    assert_true(tank_clock_pacer_tick(&p, 1055000, &t));
    assert_int_equal(t.deadline_us, 1030000);
    assert_int_equal(t.missed, 2);
    assert_int_equal(p.overruns, 1);
    assert_int_equal(p.missed_periods, 2);
    assert_int_equal(tank_clock_pacer_next_us(&p), 1060000);
    assert_int_equal(p.ticks, 3);
    assert_false(tank_clock_pacer_tick(&p, 1059999, &t));
}

/* The test's own wait (the library has none: processes wait on a timerfd in their poll loop). */
static int sleep_until_us(uint64_t deadline_us)
{
    const struct timespec ts = {.tv_sec = (time_t)(deadline_us / 1000000u),
                                .tv_nsec = (long)((deadline_us % 1000000u) * 1000u)};
    return clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
}

static void test_monotonic(void **state)
{
    (void)state;
    const tank_clock_t clock = tank_clock_monotonic();
    const uint64_t t0 = tank_clock_now_us(&clock);
    assert_int_equal(sleep_until_us(t0 + 2000), 0);
    const uint64_t t1 = tank_clock_now_us(&clock);
    assert_true(t1 >= t0 + 2000);
    assert_true(tank_clock_monotonic_now_us(NULL) >= t1);
}

static void test_timerfd(void **state)
{
    (void)state;
    int fd = -1;
    tank_error_t err;
    uint64_t n = 99;
    assert_int_equal(tank_clock_timerfd_open(&fd, &err), TANK_CLOCK_OK);
    assert_true(fd >= 0);
    assert_int_equal(tank_clock_timerfd_ack(fd, &n, &err), TANK_CLOCK_OK);
    assert_int_equal(n, 0);
    const uint64_t now = tank_clock_monotonic_now_us(NULL);
    assert_int_equal(tank_clock_timerfd_arm(fd, now + 1000, &err), TANK_CLOCK_OK);
    assert_int_equal(sleep_until_us(now + 3000), 0);
    assert_int_equal(tank_clock_timerfd_ack(fd, &n, &err), TANK_CLOCK_OK);
    assert_int_equal(n, 1);
    assert_int_equal(tank_clock_timerfd_ack(fd, &n, &err), TANK_CLOCK_OK);
    assert_int_equal(n, 0);
    /* A past deadline (even time 0) fires at once instead of disarming the timer. */
    assert_int_equal(tank_clock_timerfd_arm(fd, 0, NULL), TANK_CLOCK_OK);
    assert_int_equal(sleep_until_us(tank_clock_monotonic_now_us(NULL) + 1000), 0);
    assert_int_equal(tank_clock_timerfd_ack(fd, &n, NULL), TANK_CLOCK_OK);
    assert_int_equal(n, 1);
    assert_int_equal(close(fd), 0);
    /* A closed fd: the system's errno and text reach the caller's record. */
    assert_int_equal(tank_clock_timerfd_arm(fd, now, &err), TANK_CLOCK_ERR_SYSTEM);
    assert_int_equal(err.sys_errno, EBADF);
    char want[128];
    snprintf(want, sizeof want, "timerfd_settime failed: %s", strerror(EBADF));
    assert_string_equal(err.message, want);
    assert_string_equal(err.file, "");
    n = 7;
    assert_int_equal(tank_clock_timerfd_ack(fd, &n, &err), TANK_CLOCK_ERR_SYSTEM);
    assert_int_equal(n, 0);
    assert_int_equal(err.sys_errno, EBADF);
    snprintf(want, sizeof want, "reading the timerfd failed: %s", strerror(EBADF));
    assert_string_equal(err.message, want);
    assert_int_equal(tank_clock_timerfd_ack(fd, &n, NULL), TANK_CLOCK_ERR_SYSTEM); /* no detail wanted */
}

/* timerfd_create fails when the process may open no more files (RLIMIT_NOFILE 0). */
static void test_timerfd_open_failure(void **state)
{
    (void)state;
    struct rlimit saved;
    assert_int_equal(getrlimit(RLIMIT_NOFILE, &saved), 0);
    const struct rlimit none = {.rlim_cur = 0, .rlim_max = saved.rlim_max};
    assert_int_equal(setrlimit(RLIMIT_NOFILE, &none), 0);
    int fd = 5;
    tank_error_t err;
    const tank_clock_status_t st = tank_clock_timerfd_open(&fd, &err);
    assert_int_equal(setrlimit(RLIMIT_NOFILE, &saved), 0);
    assert_int_equal(st, TANK_CLOCK_ERR_SYSTEM);
    assert_int_equal(fd, -1);
    assert_int_equal(err.sys_errno, EMFILE);
    assert_non_null(strstr(err.message, "timerfd_create failed: "));
    assert_string_equal(tank_clock_strerror(st), "a timerfd system call failed");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pacer_init_rejects_zero_period),
        cmocka_unit_test(test_pacer_on_time_and_late),
        cmocka_unit_test(test_monotonic),
        cmocka_unit_test(test_timerfd),
        cmocka_unit_test(test_timerfd_open_failure),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
