#include "tank_timebase.h"

#include <math.h>
#include <string.h>

tank_timebase_status_t tank_timebase_init(tank_timebase_t *self, tank_timebase_mode_t mode,
                                          uint64_t period_us, double scale, tank_clock_t clock)
{
    memset(self, 0, sizeof *self);
    if (mode != TANK_TIMEBASE_REALTIME && mode != TANK_TIMEBASE_SCALED && mode != TANK_TIMEBASE_LOCKSTEP) {
        return TANK_TIMEBASE_ERR_MODE;
    }
    if (period_us == 0) {
        return TANK_TIMEBASE_ERR_PERIOD;
    }
    if (mode == TANK_TIMEBASE_SCALED && !(isfinite(scale) && scale > 0.0)) {
        return TANK_TIMEBASE_ERR_SCALE;
    }
    if (mode != TANK_TIMEBASE_LOCKSTEP && clock.now_us == NULL) {
        return TANK_TIMEBASE_ERR_CLOCK;
    }
    self->mode = mode;
    self->period_us = period_us;
    self->scale = mode == TANK_TIMEBASE_SCALED ? scale : 1.0;
    /* A scale so high that the wall period rounds to 0 paces at 1 us (as fast as the process can go). */
    const double wall = round((double)period_us / self->scale);
    self->wall_period_us = wall < 1.0 ? 1u : (uint64_t)wall;
    self->clock = clock;
    return TANK_TIMEBASE_OK;
}

const char *tank_timebase_strerror(tank_timebase_status_t status)
{
    switch (status) {
    case TANK_TIMEBASE_OK:
        return "ok";
    case TANK_TIMEBASE_ERR_MODE:
        return "time.mode is not realtime, scaled or lockstep";
    case TANK_TIMEBASE_ERR_PERIOD:
        return "time.period is 0 us";
    case TANK_TIMEBASE_ERR_SCALE:
        return "time.scale must be a finite number > 0";
    case TANK_TIMEBASE_ERR_CLOCK:
        return "realtime and scaled need a clock";
    }
    return "unknown time base status";
}

void tank_timebase_start(tank_timebase_t *self)
{
    self->n = 0;
    if (self->mode == TANK_TIMEBASE_LOCKSTEP) {
        return;
    }
    self->start_wall_us = tank_clock_now_us(&self->clock);
    /* Cannot fail: wall_period_us >= 1 by construction. */
    (void)tank_clock_pacer_init(&self->pacer, self->wall_period_us, self->start_wall_us);
}

uint64_t tank_timebase_advance(tank_timebase_t *self)
{
    ++self->n;
    return self->n * self->period_us;
}

uint64_t tank_timebase_at_wall_us(const tank_timebase_t *self, uint64_t wall_us)
{
    return (uint64_t)llround((double)(wall_us - self->start_wall_us) * self->scale);
}

uint64_t tank_timebase_now_us(const tank_timebase_t *self)
{
    return tank_timebase_at_wall_us(self, tank_clock_now_us(&self->clock));
}

bool tank_timebase_tick(tank_timebase_t *self, tank_timebase_tick_t *tick)
{
    if (self->mode == TANK_TIMEBASE_LOCKSTEP) {
        return false;
    }
    tank_clock_tick_t t;
    if (!tank_clock_pacer_tick(&self->pacer, tank_clock_now_us(&self->clock), &t)) {
        return false;
    }
    tick->late_us = t.late_us;
    tick->missed = t.missed;
    tick->time_us = tank_timebase_at_wall_us(self, t.deadline_us + t.missed * self->wall_period_us);
    return true;
}
