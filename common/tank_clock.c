#include "tank_clock.h"

#include <errno.h>
#include <fcntl.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

static struct timespec us_to_timespec(uint64_t t_us)
{
    struct timespec ts;
    ts.tv_sec = (time_t)(t_us / 1000000u);
    ts.tv_nsec = (long)((t_us % 1000000u) * 1000u);
    return ts;
}

uint64_t tank_clock_monotonic_now_us(void *user)
{
    (void)user;
    struct timespec ts;
    /* CLOCK_MONOTONIC cannot fail with a valid pointer and clock id (POSIX: EINVAL/EFAULT only). */
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

tank_clock_t tank_clock_monotonic(void)
{
    tank_clock_t clock = {.now_us = tank_clock_monotonic_now_us, .user = NULL};
    return clock;
}

const char *tank_clock_strerror(tank_clock_status_t status)
{
    switch (status) {
    case TANK_CLOCK_OK:
        return "ok";
    case TANK_CLOCK_ERR_PERIOD:
        return "pacer period is 0 us; allowed: > 0";
    case TANK_CLOCK_ERR_SYSTEM:
        return "a timerfd system call failed";
    }
    return "unknown tank_clock status";
}

tank_clock_status_t tank_clock_pacer_init(tank_clock_pacer_t *self, uint64_t period_us, uint64_t start_us)
{
    if (period_us == 0) {
        return TANK_CLOCK_ERR_PERIOD;
    }
    self->period_us = period_us;
    self->next_us = start_us + period_us;
    self->ticks = 0;
    self->overruns = 0;
    self->missed_periods = 0;
    self->max_late_us = 0;
    return TANK_CLOCK_OK;
}

bool tank_clock_pacer_tick(tank_clock_pacer_t *self, uint64_t now_us, tank_clock_tick_t *tick)
{
    if (now_us < self->next_us) {
        return false;
    }
    const uint64_t late = now_us - self->next_us;
    const uint64_t missed = late / self->period_us;
    tick->deadline_us = self->next_us;
    tick->late_us = late;
    tick->missed = missed;
    self->next_us += (missed + 1u) * self->period_us;
    self->ticks++;
    if (missed > 0) {
        self->overruns++;
        self->missed_periods += missed;
    }
    if (late > self->max_late_us) {
        self->max_late_us = late;
    }
    return true;
}

tank_clock_status_t tank_clock_timerfd_open(int *fd, tank_error_t *err)
{
    *fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (*fd < 0) {
        tank_error_set_errno(err, errno, "timerfd_create failed");
        *fd = -1;
        return TANK_CLOCK_ERR_SYSTEM;
    }
    return TANK_CLOCK_OK;
}

tank_clock_status_t tank_clock_timerfd_arm(int fd, uint64_t deadline_us, tank_error_t *err)
{
    struct itimerspec its = {0};
    its.it_value = us_to_timespec(deadline_us);
    if (its.it_value.tv_sec == 0 && its.it_value.tv_nsec == 0) {
        /* An all-zero it_value disarms the timer; time 0 is in the past, so fire as soon as possible. */
        its.it_value.tv_nsec = 1;
    }
    if (timerfd_settime(fd, TFD_TIMER_ABSTIME, &its, NULL) != 0) {
        tank_error_set_errno(err, errno, "timerfd_settime failed");
        return TANK_CLOCK_ERR_SYSTEM;
    }
    return TANK_CLOCK_OK;
}

tank_clock_status_t tank_clock_timerfd_ack(int fd, uint64_t *expirations, tank_error_t *err)
{
    uint64_t count = 0;
    *expirations = 0;
    const ssize_t n = read(fd, &count, sizeof count);
    if (n < 0) {
        const int e = errno;
        if (e == EAGAIN) {
            return TANK_CLOCK_OK;
        }
        tank_error_set_errno(err, e, "reading the timerfd failed");
        return TANK_CLOCK_ERR_SYSTEM;
    }
    if (n != (ssize_t)sizeof count) {
        tank_error_set_errno(err, EIO, "reading the timerfd failed");
        return TANK_CLOCK_ERR_SYSTEM;
    }
    *expirations = count;
    return TANK_CLOCK_OK;
}
