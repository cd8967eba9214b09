#include "supervisor_fixture.h"

supervisor_config_t supervisor_fixture_config(void)
{
    const supervisor_config_t c = {
        .level_timeout_us = 100000u,
        .switch_timeout_us = 200000u,
        .pump_fb_timeout_us = 100000,
        .heartbeat_timeout_us = 350000u,
        .e2e_error_limit = 3,
        .e2e_error_budget = 10,
        .e2e_leak_per_s = 2.0,
        .duplicate_limit = 3,
        .rate_window_us = 1000000u,
        .max_frames_per_period = 1.5,
        .high_high_cm = 28.0,
        .hh_hysteresis_cm = 1.0,
        .hh_trip_us = 2000000u,
        .hh_window_us = 30000000u,
        .low_low1_cm = 1.0,
        .fb_tolerance_cm3s = 10.0,
        .fb_time_us = 1000000u,
        .pump_lag_s = 1.0,
        .period_s = 0.01,
    };
    return c;
}
