/*
 * tank_config_events: timed run-time changes, events files of "T_S SECTION.KEY VALUE" lines ('#'
 * comments, non-decreasing T), validated against a tank_config schema: only run-time keys, values checked
 * like file values, errors in tank_config's form (file and line in the tank_error_t, message "[section] key =
 * 'value': <problem>; allowed: ..."; tank_config.h).
 *
 * No global mutable state, no allocation: the caller owns the storage of the events array.
 */
#ifndef TANK_CONFIG_EVENTS_H
#define TANK_CONFIG_EVENTS_H

#include <stddef.h>
#include <stdint.h>

#include "tank_config.h"

/* Longest value text kept in an event (STRING events must fit). */
#define TANK_CONFIG_VALUE_MAX 64

typedef struct {
    uint64_t t_us;                    /* when the event takes effect (T_S rounded to us) */
    const tank_config_key_t *key;     /* points into the schema's table; always a run-time key */
    tank_config_value_t value;        /* validated value (STRING: see text) */
    char text[TANK_CONFIG_VALUE_MAX]; /* the value as written */
    unsigned line;                    /* line in the events file, for logs */
} tank_config_event_t;

typedef struct {
    tank_config_event_t *items; /* caller's storage */
    size_t capacity;
    size_t count; /* events loaded */
    size_t next;  /* first event not yet handed out by tank_config_events_due */
} tank_config_events_t;

/* Uses storage[0..capacity) for the events; no events loaded. */
void tank_config_events_init(tank_config_events_t *self, tank_config_event_t *storage, size_t capacity);

/* Appends the events of a file / of text (name for messages), validated against schema. On error the
 * events already appended stay (the process must not start). */
tank_config_status_t tank_config_events_load_file(tank_config_events_t *self,
                                                  const tank_config_schema_t *schema, const char *path,
                                                  tank_error_t *err);
tank_config_status_t tank_config_events_load_string(tank_config_events_t *self,
                                                    const tank_config_schema_t *schema, const char *name,
                                                    const char *text, tank_error_t *err);

/* The next event whose time has come (t_us <= now_us), advancing past it, or NULL if none is due. Call it
 * in a loop at the start of each period: events with equal times come out in file order. */
const tank_config_event_t *tank_config_events_due(tank_config_events_t *self, uint64_t now_us);

/* Events not handed out yet. */
static inline size_t tank_config_events_pending(const tank_config_events_t *self)
{
    return self->count - self->next;
}

/* Stores the event's value into cfg (a struct laid out like the schema's). */
void tank_config_event_apply(const tank_config_event_t *event, void *cfg);

#endif
