/*
 * tank_clock: the time source every library that needs time takes, plus absolute-deadline pacing.
 *
 * Libraries never call clock_gettime themselves: they receive a tank_clock_t, so a CMocka test passes a
 * fake whose now_us() returns whatever the test wants, and main.c passes tank_clock_monotonic().
 * Units: microseconds (us) for times read through the interface, nanoseconds only inside the pacing
 * helpers that talk to the kernel.
 *
 * Pacing: a period is kept by absolute deadlines (deadline k = start + k * period), never by sleeping
 * "period" after the work, so the work time and the wake-up latency do not accumulate as drift. The
 * pacer is pure arithmetic (testable); a process waits for its deadlines with the timerfd helpers, a file
 * descriptor in the same poll loop as its CAN and LCM sockets.
 */
#ifndef TANK_CLOCK_H
#define TANK_CLOCK_H

#include <stdbool.h>
#include <stdint.h>

#include "tank_error.h"

/* Status of the calls that can fail. The timerfd helpers also fill a caller-owned tank_error_t (may be
 * NULL) whose message names the system call and carries its text, with err->sys_errno its errno. */
typedef enum {
    TANK_CLOCK_OK = 0,
    TANK_CLOCK_ERR_PERIOD, /* pacer: a period of 0 us */
    TANK_CLOCK_ERR_SYSTEM, /* timerfd_create, timerfd_settime or read failed (err->sys_errno) */
} tank_clock_status_t;

/* Fixed text of a status. Never NULL. */
const char *tank_clock_strerror(tank_clock_status_t status);

typedef struct {
    uint64_t (*now_us)(void *user); /* monotonic time in us; must never go backwards */
    void *user;                     /* passed to now_us; owned by whoever set up the clock */
} tank_clock_t;

static inline uint64_t tank_clock_now_us(const tank_clock_t *clock)
{
    return clock->now_us(clock->user);
}

/* CLOCK_MONOTONIC in us. user is ignored. */
uint64_t tank_clock_monotonic_now_us(void *user);

/* A tank_clock_t on CLOCK_MONOTONIC (user = NULL). */
tank_clock_t tank_clock_monotonic(void);

/* What happened at one deadline (all in us of the pacer's time base). */
typedef struct {
    uint64_t deadline_us; /* the deadline that was reached */
    uint64_t late_us;     /* now - deadline_us at the time of the tick (wake-up latency, "jitter") */
    uint64_t missed;      /* whole periods skipped because the tick came more than one period late */
} tank_clock_tick_t;

typedef struct {
    uint64_t period_us;      /* > 0 */
    uint64_t next_us;        /* next deadline */
    uint64_t ticks;          /* deadlines reached (cumulative) */
    uint64_t overruns;       /* ticks that came at least one whole period late (cumulative) */
    uint64_t missed_periods; /* deadlines skipped in total (cumulative) */
    uint64_t max_late_us;    /* worst latency seen */
} tank_clock_pacer_t;

/* First deadline = start_us + period_us. TANK_CLOCK_ERR_PERIOD (pacer untouched) if period_us is 0. */
tank_clock_status_t tank_clock_pacer_init(tank_clock_pacer_t *self, uint64_t period_us, uint64_t start_us);

/* If now_us has reached the next deadline: fills *tick, advances the deadline and returns true. A tick that
 * comes one or more whole periods late counts an overrun and skips the missed deadlines (the next
 * deadline stays on the start + k * period grid and is in the future), so a stall never produces a burst
 * of catch-up periods. Returns false (nothing changes) if the deadline is still ahead. */
bool tank_clock_pacer_tick(tank_clock_pacer_t *self, uint64_t now_us, tank_clock_tick_t *tick);

static inline uint64_t tank_clock_pacer_next_us(const tank_clock_pacer_t *self)
{
    return self->next_us;
}

/* A non-blocking, close-on-exec CLOCK_MONOTONIC timerfd for a poll loop, in *fd (the caller closes it).
 * TANK_CLOCK_ERR_SYSTEM: *fd is -1 and err says "timerfd_create failed: <system text>". */
tank_clock_status_t tank_clock_timerfd_open(int *fd, tank_error_t *err);

/* Arms fd (one shot) for the absolute CLOCK_MONOTONIC time deadline_us; a deadline in the past fires at
 * once. TANK_CLOCK_ERR_SYSTEM: err says "timerfd_settime failed: <system text>". */
tank_clock_status_t tank_clock_timerfd_arm(int fd, uint64_t deadline_us, tank_error_t *err);

/* Consumes the expiration so the fd stops being readable: *expirations is the number of expirations
 * (>= 1), or 0 if the timer had not fired (EAGAIN). TANK_CLOCK_ERR_SYSTEM (*expirations 0): err says
 * "reading the timerfd failed: <system text>" (sys_errno EIO for a short read). */
tank_clock_status_t tank_clock_timerfd_ack(int fd, uint64_t *expirations, tank_error_t *err);

#endif
