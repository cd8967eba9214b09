/* libFuzzer target for the events-file parser (common/tank_config_events.c) with the real key tables of
 * tank-controller and tank-plant: any text either loads as run-time events in non-decreasing time order,
 * each value applicable, or is refused with a message naming a line of the text. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "controller_config.h"
#include "plant_config.h"
#include "tank_config.h"
#include "tank_config_events.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define TEXT_MAX 65536
#define EVENTS_MAX 64
static char text[TEXT_MAX + 1];
static tank_config_event_t storage[EVENTS_MAX];
/* The configs events are applied to, from the defaults (computed once: the table is fixed). */
static controller_config_t controller_cfg;
static plant_config_t plant_cfg;
static int have_defaults;

static void check(const tank_config_schema_t *schema, void *cfg)
{
    tank_error_t err;
    tank_config_events_t ev;
    tank_config_events_init(&ev, storage, EVENTS_MAX);
    if (tank_config_events_load_string(&ev, schema, "fuzz.events", text, &err) != TANK_CONFIG_OK) {
        if (err.message[0] == '\0' || err.line == 0) {
            abort();
        }
        return;
    }
    uint64_t t_prev = 0;
    const tank_config_event_t *e;
    while ((e = tank_config_events_due(&ev, UINT64_MAX)) != NULL) {
        if (e->t_us < t_prev || !e->key->runtime || e->t_us > 1000000000000000u) {
            abort();
        }
        t_prev = e->t_us;
        tank_config_event_apply(e, cfg);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const size_t n = size < TEXT_MAX ? size : TEXT_MAX;
    memcpy(text, data, n);
    text[n] = '\0';
    if (!have_defaults) {
        tank_error_t err;
        if (tank_config_defaults(controller_config_schema(), &controller_cfg, &err) != TANK_CONFIG_OK ||
            tank_config_defaults(plant_config_schema(), &plant_cfg, &err) != TANK_CONFIG_OK) {
            abort();
        }
        have_defaults = 1;
    }
    check(controller_config_schema(), &controller_cfg);
    check(plant_config_schema(), &plant_cfg);
    return 0;
}
