#include "cia401_scaling.h"

#include <math.h>
#include <stdbool.h>
#include <stddef.h>

/* One count: the raw values are INTEGER16 on the bus, a pair closer than that rounds to one value. */
#define CIA401_SCALING_MIN_SPAN 1.0

static bool cia401_scaling_pair_ok(double a, double b)
{
    return isfinite(a) && isfinite(b) && fabs(b - a) >= CIA401_SCALING_MIN_SPAN;
}

cia401_scaling_status_t cia401_scaling_check(double ai_raw_4ma, double ai_raw_20ma, double ao_raw_zero,
                                             double ao_raw_full, tank_error_t *err)
{
    const struct {
        const char *key_a, *key_b;
        double a, b;
    } pairs[] = {{"ai_raw_4ma", "ai_raw_20ma", ai_raw_4ma, ai_raw_20ma},
                 {"ao_raw_zero", "ao_raw_full", ao_raw_zero, ao_raw_full}};
    for (size_t i = 0; i < sizeof pairs / sizeof pairs[0]; i++) {
        if (!cia401_scaling_pair_ok(pairs[i].a, pairs[i].b)) {
            tank_error_set(err,
                           "cia401.%s = %g and cia401.%s = %g: the two raw values of a scaling pair must "
                           "differ; allowed: finite values at least %g count apart",
                           pairs[i].key_a, pairs[i].a, pairs[i].key_b, pairs[i].b, CIA401_SCALING_MIN_SPAN);
            return CIA401_SCALING_ERR_PAIR;
        }
    }
    return CIA401_SCALING_OK;
}
