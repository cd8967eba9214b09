#include "loop_metrics.h"

#include <math.h>

loop_metrics_step_t loop_metrics_step(const double *y, size_t n, double dt_s, double y0, double r)
{
    loop_metrics_step_t m = {0};
    const double span = r - y0;
    double peak = y0;
    double t10 = -1.0;
    double t90 = -1.0;
    size_t last_out = 0;
    bool ever_out = false;
    for (size_t k = 0; k < n; k++) {
        const double frac = (y[k] - y0) / span;
        peak = span > 0.0 ? fmax(peak, y[k]) : fmin(peak, y[k]);
        if (t10 < 0.0 && frac >= 0.1) {
            t10 = (double)k * dt_s;
        }
        if (t90 < 0.0 && frac >= 0.9) {
            t90 = (double)k * dt_s;
        }
        if (fabs(y[k] - r) > 0.02 * fabs(span)) {
            last_out = k;
            ever_out = true;
        }
    }
    m.overshoot_pct = fmax(0.0, (peak - r) / span * 100.0);
    m.rise_s = (t10 >= 0.0 && t90 >= 0.0) ? t90 - t10 : -1.0;
    m.settling_s = ever_out ? (double)(last_out + 1) * dt_s : 0.0;
    m.final_error_cm = y[n - 1] - r;
    return m;
}

loop_metrics_dist_t loop_metrics_dist(const double *y, size_t n, size_t k_dist, double dt_s, double r,
                                      double band_cm)
{
    loop_metrics_dist_t m = {0};
    size_t last_out = k_dist;
    bool out = false;
    for (size_t k = k_dist; k < n; k++) {
        const double dev = fabs(y[k] - r);
        m.max_dev_cm = fmax(m.max_dev_cm, dev);
        if (dev >= band_cm) {
            last_out = k;
            out = true;
        }
    }
    m.recovery_s = !out ? 0.0 : (last_out + 1 < n ? (double)(last_out + 1 - k_dist) * dt_s : -1.0);
    m.final_error_cm = y[n - 1] - r;
    return m;
}
