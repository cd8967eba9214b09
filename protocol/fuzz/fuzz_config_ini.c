/* libFuzzer target for the INI loader (common/tank_config.c, inih, tank_lines) with the real key tables
 * of tank-controller and tank-plant: any text either loads, and then prints as INI that loads to the same
 * values, or is refused with a message naming a line of the text. */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "controller_config.h"
#include "plant_config.h"
#include "tank_config.h"
#include "tank_config_print.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define TEXT_MAX 65536
static char text[TEXT_MAX + 1];
static char printed[2][TEXT_MAX];
/* [0], [1]: loaded; [2]: the defaults, computed once (the table is fixed; this keeps the fuzzer fast). */
static controller_config_t controller_cfg[3];
static plant_config_t plant_cfg[3];
static int have_defaults;

static unsigned count_lines(const char *s)
{
    unsigned n = 1;
    for (; *s != '\0'; s++) {
        n += *s == '\n' ? 1u : 0u;
    }
    return n;
}

/* Prints cfg of schema into out (NUL-terminated). */
static void print_values(const tank_config_schema_t *schema, const void *cfg, char *out)
{
    FILE *f = fmemopen(out, TEXT_MAX, "w");
    if (f == NULL || tank_config_print_values(schema, cfg, f) != 0 || fputc('\0', f) == EOF ||
        fclose(f) != 0) {
        abort();
    }
}

static void check(const tank_config_schema_t *schema, void *cfg0, void *cfg1, const void *defaults,
                  size_t size)
{
    tank_error_t err;
    memcpy(cfg0, defaults, size);
    const tank_config_status_t st = tank_config_load_string(schema, cfg0, "fuzz.ini", text, &err);
    if (st != TANK_CONFIG_OK) {
        if (err.message[0] == '\0' || err.line > count_lines(text)) {
            abort();
        }
        return;
    }
    /* What loaded prints as a file that loads to the same values. */
    print_values(schema, cfg0, printed[0]);
    memcpy(cfg1, defaults, size);
    if (tank_config_load_string(schema, cfg1, "printed.ini", printed[0], &err) != TANK_CONFIG_OK) {
        abort();
    }
    print_values(schema, cfg1, printed[1]);
    if (strcmp(printed[0], printed[1]) != 0) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const size_t n = size < TEXT_MAX ? size : TEXT_MAX;
    memcpy(text, data, n);
    text[n] = '\0';
    if (!have_defaults) {
        tank_error_t err;
        if (tank_config_defaults(controller_config_schema(), &controller_cfg[2], &err) != TANK_CONFIG_OK ||
            tank_config_defaults(plant_config_schema(), &plant_cfg[2], &err) != TANK_CONFIG_OK) {
            abort();
        }
        have_defaults = 1;
    }
    check(controller_config_schema(), &controller_cfg[0], &controller_cfg[1], &controller_cfg[2],
          sizeof controller_cfg[0]);
    check(plant_config_schema(), &plant_cfg[0], &plant_cfg[1], &plant_cfg[2], sizeof plant_cfg[0]);
    return 0;
}
