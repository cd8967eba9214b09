/*
 * tank_timebase: process time in the three time modes of tank-controller and tank-plant, in one place.
 *
 * Both processes count periods n = 0, 1, 2, ... of a fixed period P (us, an exact integer).
 *   lockstep  process time is n * P exactly (integers); no clock is read for it, so two runs with the
 *             same inputs give the same times. tank_timebase_advance() moves to the next period.
 *   realtime  a tank_clock pacer on the wall clock gives one deadline every P us;
 *   scaled    the same with deadlines every round(P / time.scale) us (at least 1 us): process time runs
 *             time.scale times faster than the wall clock.
 * In realtime/scaled, process time at a wall-clock instant w is round((w - w0) * scale) us, w0 being the
 * wall clock at tank_timebase_start(). A tick that comes late reports the lateness (the "jitter"), the
 * whole periods it missed (an overrun) and the process time of the last deadline it reached, so a process
 * can either run the missed periods back to back (the plant: its time stays n * P) or skip them and take
 * the reached time as its own (the controller).
 *
 * The arithmetic here is what the processes did before this module existed; lockstep times are integer
 * products and realtime conversions the same double expressions, so recorded runs stay byte-identical.
 *
 * No allocation, no global state; the clock is read only through the tank_clock_t given to init, and only
 * in realtime/scaled. Not thread safe.
 */
#ifndef TANK_TIMEBASE_H
#define TANK_TIMEBASE_H

#include <stdbool.h>
#include <stdint.h>

#include "tank_clock.h"

/* Same values as controller_time_mode_t and plant_time_mode_t (the time.mode key of both processes). */
typedef enum {
    TANK_TIMEBASE_REALTIME = 0,
    TANK_TIMEBASE_SCALED = 1,
    TANK_TIMEBASE_LOCKSTEP = 2,
} tank_timebase_mode_t;

typedef enum {
    TANK_TIMEBASE_OK = 0,
    TANK_TIMEBASE_ERR_MODE,   /* mode is not one of tank_timebase_mode_t */
    TANK_TIMEBASE_ERR_PERIOD, /* period_us is 0 */
    TANK_TIMEBASE_ERR_SCALE,  /* scaled mode with a scale that is not a finite number > 0 */
    TANK_TIMEBASE_ERR_CLOCK,  /* realtime/scaled without a clock (clock.now_us NULL) */
} tank_timebase_status_t;

/* What one realtime/scaled deadline brought (tank_timebase_tick). */
typedef struct {
    uint64_t late_us; /* wall-clock lateness of the tick behind its deadline, us (period jitter) */
    uint64_t missed;  /* whole periods skipped because the tick came that late (> 0: an overrun) */
    uint64_t time_us; /* process time of the last deadline reached (the tick's, plus the missed ones) */
} tank_timebase_tick_t;

typedef struct {
    tank_timebase_mode_t mode;
    uint64_t period_us;      /* process time of one period, us */
    double scale;            /* process time per wall-clock time: time.scale when scaled, else 1 */
    uint64_t wall_period_us; /* realtime/scaled: wall-clock pacing period, us (>= 1) */
    tank_clock_t clock;
    uint64_t start_wall_us; /* wall clock at start (realtime/scaled) */
    uint64_t n;             /* periods advanced since start */
    tank_clock_pacer_t pacer;
} tank_timebase_t;

/* Sets up the time base (nothing is read from the clock yet). scale is used only in scaled mode; clock may
 * be all NULL in lockstep. On an error the time base is unusable and the status names the bad argument. */
tank_timebase_status_t tank_timebase_init(tank_timebase_t *self, tank_timebase_mode_t mode,
                                          uint64_t period_us, double scale, tank_clock_t clock);

/* A readable message for a status ("time.period is 0 us", ...). Never NULL. */
const char *tank_timebase_strerror(tank_timebase_status_t status);

/* Period 0 begins: realtime/scaled read the clock once (w0) and place the first deadline at w0 + one wall
 * period. Lockstep reads nothing. */
void tank_timebase_start(tank_timebase_t *self);

/* Moves to the next period n + 1 and returns its lockstep time (n + 1) * period_us. */
uint64_t tank_timebase_advance(tank_timebase_t *self);

/* Periods advanced since start, and n * period_us (the lockstep time of the current period). */
static inline uint64_t tank_timebase_periods(const tank_timebase_t *self)
{
    return self->n;
}
static inline uint64_t tank_timebase_lockstep_us(const tank_timebase_t *self)
{
    return self->n * self->period_us;
}

/* Realtime/scaled: process time of the wall-clock instant wall_us (>= the start), us. */
uint64_t tank_timebase_at_wall_us(const tank_timebase_t *self, uint64_t wall_us);

/* Realtime/scaled: process time now (reads the clock). */
uint64_t tank_timebase_now_us(const tank_timebase_t *self);

/* Realtime/scaled: if the next deadline has passed on the clock, fills *tick, moves the deadline on (past
 * any missed ones) and returns true; false while the deadline is still ahead. Always false in lockstep. */
bool tank_timebase_tick(tank_timebase_t *self, tank_timebase_tick_t *tick);

/* Realtime/scaled: wall-clock time (the clock's base, us) of the next deadline, for a timerfd. */
static inline uint64_t tank_timebase_next_deadline_us(const tank_timebase_t *self)
{
    return tank_clock_pacer_next_us(&self->pacer);
}

/* Realtime/scaled accounting since start: ticks that missed at least one period, and the worst lateness. */
static inline uint64_t tank_timebase_overruns(const tank_timebase_t *self)
{
    return self->pacer.overruns;
}
static inline uint64_t tank_timebase_max_late_us(const tank_timebase_t *self)
{
    return self->pacer.max_late_us;
}

#endif
