/* libFuzzer target for the .fis loader (controller/algorithms/fis.c over common/tank_lines.c): any bytes
 * either load into a system the engine accepts and that gives finite outputs inside their ranges, or are
 * refused with a message. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fis.h"
#include "fuzzy.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* ~30 kB each: static rather than on the fuzzer's stack. */
static fuzzy_config_t cfg;
static fuzzy_t engine;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* Through a stream, so that NUL and other control bytes reach the line reader. */
    static const uint8_t empty[1];
    FILE *f = fmemopen((void *)(uintptr_t)(size > 0 ? data : empty), size > 0 ? size : 1, "r");
    if (f == NULL) {
        abort();
    }
    tank_error_t err;
    const fis_status_t st = fis_parse_stream(f, &cfg, &err);
    if (fclose(f) != 0) {
        abort();
    }
    if (st != FIS_OK) {
        if (st != FIS_ERR_PARSE || err.message[0] == '\0') {
            abort();
        }
        return 0;
    }
    if (fuzzy_init(&engine, &cfg, &err) != FUZZY_OK) {
        abort(); /* the loader accepted what the engine refuses */
    }
    /* Every input at its minimum, its maximum and mid-range. */
    for (int corner = 0; corner < 3; corner++) {
        double x[FUZZY_MAX_INPUTS];
        for (size_t i = 0; i < cfg.num_inputs; i++) {
            const fuzzy_variable_t *v = &cfg.inputs[i];
            x[i] = corner == 0 ? v->min : (corner == 1 ? v->max : 0.5 * (v->min + v->max));
        }
        fuzzy_result_t r;
        if (fuzzy_evaluate(&engine, x, cfg.num_inputs, &r) != FUZZY_OK) {
            abort();
        }
        for (size_t o = 0; o < cfg.num_outputs; o++) {
            const fuzzy_variable_t *v = &cfg.outputs[o];
            const double slack = 1e-9 * (v->max - v->min);
            if (!isfinite(r.outputs[o]) || r.outputs[o] < v->min - slack || r.outputs[o] > v->max + slack) {
                abort();
            }
        }
    }
    return 0;
}
