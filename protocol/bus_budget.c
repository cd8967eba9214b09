#include "bus_budget.h"

#include <math.h>

const char *bus_budget_strerror(bus_budget_status_t status)
{
    switch (status) {
    case BUS_BUDGET_OK:
        return "ok";
    case BUS_BUDGET_ERR_ARG:
        return "bad argument: no frames, or a period or bit rate that is not a positive finite number";
    case BUS_BUDGET_ERR_FRAME:
        return "a frame has a DLC above 8 (classic CAN)";
    case BUS_BUDGET_ERR_UNREACHABLE:
        return "the frames that do not scale with the period already exceed the limit";
    }
    return "unknown bus_budget status";
}

unsigned bus_budget_frame_bits(uint8_t dlc, bool worst_case)
{
    const unsigned n = dlc > BUS_BUDGET_MAX_DLC ? BUS_BUDGET_MAX_DLC : dlc;
    const unsigned bits = BUS_BUDGET_OVERHEAD_BITS + 8u * n;
    return worst_case ? bits + (BUS_BUDGET_STUFFED_BASE_BITS + 8u * n - 1u) / 4u : bits;
}

static bool positive_finite(double x)
{
    return isfinite(x) && x > 0.0;
}

static bus_budget_status_t check_frames(const bus_budget_frame_t *frames, size_t n, tank_error_t *err)
{
    if (frames == NULL || n == 0u) {
        tank_error_set(err, "bus budget: no frames given");
        return BUS_BUDGET_ERR_ARG;
    }
    for (size_t i = 0; i < n; ++i) {
        if (frames[i].dlc > BUS_BUDGET_MAX_DLC) {
            tank_error_set(err, "bus budget: frame %s: DLC %u; allowed: 0..8 (classic CAN)",
                           frames[i].name != NULL ? frames[i].name : "?", (unsigned)frames[i].dlc);
            return BUS_BUDGET_ERR_FRAME;
        }
    }
    return BUS_BUDGET_OK;
}

/* Frames per second of one frame at control period period_s. */
static double frame_rate_hz(const bus_budget_frame_t *f, double period_s)
{
    if (f->per_period) {
        return 1.0 / period_s;
    }
    return f->cycle_ms == 0u ? 0.0 : 1000.0 / (double)f->cycle_ms;
}

bus_budget_status_t bus_budget_compute(const bus_budget_frame_t *frames, size_t n, double period_s,
                                       double bitrate_bps, bus_budget_row_t *rows, bus_budget_total_t *total,
                                       tank_error_t *err)
{
    const bus_budget_status_t st = check_frames(frames, n, err);
    if (st != BUS_BUDGET_OK) {
        return st;
    }
    if (!positive_finite(period_s) || !positive_finite(bitrate_bps) || total == NULL) {
        tank_error_set(err,
                       "bus budget: period %.6g s, bit rate %.6g bit/s; allowed: positive finite numbers",
                       period_s, bitrate_bps);
        return BUS_BUDGET_ERR_ARG;
    }
    bus_budget_total_t sum = {0};
    for (size_t i = 0; i < n; ++i) {
        bus_budget_row_t r;
        r.rate_hz = frame_rate_hz(&frames[i], period_s);
        r.bits_nominal = bus_budget_frame_bits(frames[i].dlc, false);
        r.bits_worst = bus_budget_frame_bits(frames[i].dlc, true);
        r.bps_nominal = r.rate_hz * (double)r.bits_nominal;
        r.bps_worst = r.rate_hz * (double)r.bits_worst;
        sum.bps_nominal += r.bps_nominal;
        sum.bps_worst += r.bps_worst;
        if (rows != NULL) {
            rows[i] = r;
        }
    }
    sum.load_nominal = sum.bps_nominal / bitrate_bps;
    sum.load_worst = sum.bps_worst / bitrate_bps;
    *total = sum;
    return BUS_BUDGET_OK;
}

bus_budget_status_t bus_budget_min_period(const bus_budget_frame_t *frames, size_t n, double bitrate_bps,
                                          double limit, double *period_s, tank_error_t *err)
{
    const bus_budget_status_t st = check_frames(frames, n, err);
    if (st != BUS_BUDGET_OK) {
        return st;
    }
    if (!positive_finite(bitrate_bps) || !(limit > 0.0 && limit <= 1.0) || period_s == NULL) {
        tank_error_set(err,
                       "bus budget: bit rate %.6g bit/s, limit %.6g; allowed: a positive bit rate and a "
                       "limit in (0, 1]",
                       bitrate_bps, limit);
        return BUS_BUDGET_ERR_ARG;
    }
    /* load(S) = fixed + scaled / S: the worst-case bits of the frames that do not scale, and those sent once
     * per period. */
    double fixed_bps = 0.0;
    double scaled_bits = 0.0;
    for (size_t i = 0; i < n; ++i) {
        const double bits = (double)bus_budget_frame_bits(frames[i].dlc, true);
        if (frames[i].per_period) {
            scaled_bits += bits;
        } else {
            fixed_bps += frame_rate_hz(&frames[i], 1.0) * bits;
        }
    }
    const double room_bps = limit * bitrate_bps - fixed_bps;
    if (!(room_bps > 0.0)) {
        tank_error_set(
            err,
            "bus budget: the frames that do not scale with the period take %.0f bit/s (%.2f %%) of "
            "%.0f bit/s, the limit is %.2f %%",
            fixed_bps, 100.0 * fixed_bps / bitrate_bps, bitrate_bps, 100.0 * limit);
        return BUS_BUDGET_ERR_UNREACHABLE;
    }
    *period_s = scaled_bits / room_bps;
    return BUS_BUDGET_OK;
}
