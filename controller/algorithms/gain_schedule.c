#include "gain_schedule.h"

#include <math.h>

static bool gain_ok(double g)
{
    return isfinite(g) && g >= 0.0;
}

gain_schedule_status_t gain_schedule_init(gain_schedule_t *self, const double *h2_cm, size_t n_h2,
                                          const double *kp, size_t n_kp, const double *ki, size_t n_ki,
                                          const double *kd, size_t n_kd, tank_error_t *err)
{
    if (self == NULL || h2_cm == NULL || kp == NULL || ki == NULL || kd == NULL) {
        tank_error_set(err, "gain schedule: NULL argument");
        return GAIN_SCHEDULE_ERR_NULL;
    }
    if (n_h2 == 0 || n_h2 > GAIN_SCHEDULE_MAX_POINTS || n_kp != n_h2 || n_ki != n_h2 || n_kd != n_h2) {
        tank_error_set(
            err,
            "schedule.h2, kp, ki, kd must have the same number of points, 1 .. %d (have %zu, %zu, %zu, "
            "%zu)",
            GAIN_SCHEDULE_MAX_POINTS, n_h2, n_kp, n_ki, n_kd);
        return GAIN_SCHEDULE_ERR_COUNT;
    }
    for (size_t i = 0; i < n_h2; i++) {
        if (!isfinite(h2_cm[i])) {
            tank_error_set(err, "schedule.h2: point %zu is not a number", i + 1);
            return GAIN_SCHEDULE_ERR_ORDER;
        }
        if (i > 0 && !(h2_cm[i] > h2_cm[i - 1])) {
            tank_error_set(
                err,
                "schedule.h2 must increase strictly: point %zu (%.6g cm) is not above point %zu (%.6g cm)",
                i + 1, h2_cm[i], i, h2_cm[i - 1]);
            return GAIN_SCHEDULE_ERR_ORDER;
        }
        const struct {
            const char *name;
            double v;
        } g[3] = {{"kp", kp[i]}, {"ki", ki[i]}, {"kd", kd[i]}};
        for (size_t j = 0; j < 3; j++) {
            if (!gain_ok(g[j].v)) {
                tank_error_set(err, "schedule.%s: point %zu (%.6g) must be a finite gain >= 0", g[j].name,
                               i + 1, g[j].v);
                return GAIN_SCHEDULE_ERR_GAIN;
            }
        }
    }
    self->n = n_h2;
    for (size_t i = 0; i < n_h2; i++) {
        self->h2_cm[i] = h2_cm[i];
        self->gains[i] = (pid_gains_t){.kp = kp[i], .ki = ki[i], .kd = kd[i]};
    }
    tank_error_clear(err);
    return GAIN_SCHEDULE_OK;
}

static double lerp(double a, double b, double f)
{
    return a + (b - a) * f;
}

pid_gains_t gain_schedule_lookup(const gain_schedule_t *self, double h2_cm)
{
    const size_t n = self->n;
    if (!isfinite(h2_cm) || h2_cm <= self->h2_cm[0]) {
        return self->gains[0];
    }
    if (h2_cm >= self->h2_cm[n - 1]) {
        return self->gains[n - 1];
    }
    size_t i = 1;
    while (self->h2_cm[i] < h2_cm) {
        i++;
    }
    const double f = (h2_cm - self->h2_cm[i - 1]) / (self->h2_cm[i] - self->h2_cm[i - 1]);
    const pid_gains_t *a = &self->gains[i - 1];
    const pid_gains_t *b = &self->gains[i];
    return (pid_gains_t){
        .kp = lerp(a->kp, b->kp, f), .ki = lerp(a->ki, b->ki, f), .kd = lerp(a->kd, b->kd, f)};
}
