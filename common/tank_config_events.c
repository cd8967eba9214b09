#include "tank_config_events.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tank_config_internal.h"
#include "tank_lines.h"

void tank_config_events_init(tank_config_events_t *self, tank_config_event_t *storage, size_t capacity)
{
    self->items = storage;
    self->capacity = capacity;
    self->count = 0;
    self->next = 0;
}

/* Next whitespace-separated token of *p, NUL-terminating it in place; NULL at end or at a '#'. */
static char *next_token(char **p)
{
    char *s = *p;
    while (*s != '\0' && isspace((unsigned char)*s)) {
        s++;
    }
    if (*s == '\0' || *s == '#') {
        *p = s;
        return NULL;
    }
    char *tok = s;
    while (*s != '\0' && !isspace((unsigned char)*s) && *s != '#') {
        s++;
    }
    if (*s == '#') {
        /* "10 a.b 1#comment": the comment starts right after the token */
        *s = '\0';
        *p = s;
        return tok;
    }
    if (*s != '\0') {
        *s++ = '\0';
    }
    *p = s;
    return tok;
}

static void runtime_keys(const tank_config_schema_t *schema, char *buf, size_t size)
{
    buf[0] = '\0';
    for (size_t i = 0; i < schema->n_keys; i++) {
        if (schema->keys[i].runtime) {
            tank_config_append(buf, size, "%s%s.%s", buf[0] != '\0' ? ", " : "", schema->keys[i].section,
                               schema->keys[i].key);
        }
    }
}

static tank_config_status_t parse_event_line(tank_config_events_t *self, const tank_config_schema_t *schema,
                                             const char *name, unsigned line_no, char *line,
                                             tank_error_t *err)
{
    const tank_config_where_t where = {.file = name, .line = line_no, .program = schema->program};
    char *p = line;
    char *t_text = next_token(&p);
    if (t_text == NULL) {
        return TANK_CONFIG_OK; /* blank or comment line */
    }
    char *key_text = next_token(&p);
    char *value = key_text != NULL ? next_token(&p) : NULL;
    char *extra = value != NULL ? next_token(&p) : NULL;
    if (value == NULL || extra != NULL) {
        tank_error_set_at(
            err, name, line_no,
            "expected 'T_S SECTION.KEY VALUE' (e.g. '10.0 setpoint.h2 10'); allowed: three fields "
            "and a '#' comment");
        return TANK_CONFIG_ERR_EVENT_SYNTAX;
    }
    char *end = NULL;
    const double t_s = strtod(t_text, &end);
    if (*end != '\0' || !isfinite(t_s) || t_s < 0.0 || t_s > 1e9) {
        tank_error_set_at(err, name, line_no, "time '%.*s': not a time; allowed: seconds 0 .. 1e9",
                          TANK_CONFIG_NAME_SHOWN_MAX, t_text);
        return TANK_CONFIG_ERR_EVENT_SYNTAX;
    }
    const uint64_t t_us = (uint64_t)llround(t_s * 1e6);
    if (self->count > 0 && t_us < self->items[self->count - 1].t_us) {
        tank_error_set_at(err, name, line_no,
                          "time %.*s s is before the previous event's %.6g s; allowed: non-decreasing times",
                          TANK_CONFIG_NAME_SHOWN_MAX, t_text,
                          (double)self->items[self->count - 1].t_us * 1e-6);
        return TANK_CONFIG_ERR_EVENT_ORDER;
    }
    char section[TANK_CONFIG_NAME_SHOWN_MAX];
    char key_name[TANK_CONFIG_NAME_SHOWN_MAX];
    if (!tank_config_split_dotted(key_text, strlen(key_text), section, key_name, sizeof section)) {
        tank_error_set_at(err, name, line_no, "key '%.*s': expected SECTION.KEY (e.g. setpoint.h2)",
                          TANK_CONFIG_NAME_SHOWN_MAX, key_text);
        return TANK_CONFIG_ERR_EVENT_SYNTAX;
    }
    const tank_config_key_t *key = NULL;
    tank_config_status_t st = tank_config_lookup(schema, &where, section, key_name, value, &key, err);
    if (st != TANK_CONFIG_OK) {
        return st;
    }
    if (!key->runtime) {
        char allowed[TANK_ERROR_MESSAGE_MAX];
        runtime_keys(schema, allowed, sizeof allowed);
        tank_error_set_at(err, name, line_no, "[%s] %s = '%.*s': not a run-time key; allowed: %s",
                          key->section, key->key, TANK_CONFIG_NAME_SHOWN_MAX, value, allowed);
        return TANK_CONFIG_ERR_NOT_RUNTIME;
    }
    /* Two values for one key at one time: which one holds would depend on the order of the lines. */
    for (size_t i = self->count; i > 0 && self->items[i - 1].t_us == t_us; i--) {
        if (self->items[i - 1].key == key) {
            tank_error_set_at(
                err, name, line_no,
                "[%s] %s = '%.*s': given twice at %.*s s (first at line %u); allowed: one value "
                "per key and time",
                key->section, key->key, TANK_CONFIG_NAME_SHOWN_MAX, value, TANK_CONFIG_NAME_SHOWN_MAX, t_text,
                self->items[i - 1].line);
            return TANK_CONFIG_ERR_EVENT_ORDER;
        }
    }
    if (self->count >= self->capacity) {
        tank_error_set_at(err, name, line_no, "too many events; allowed: at most %zu", self->capacity);
        return TANK_CONFIG_ERR_EVENTS_FULL;
    }
    if (strlen(value) >= TANK_CONFIG_VALUE_MAX) {
        tank_error_set_at(err, name, line_no,
                          "[%s] %s = '%.*s...': too long; allowed: at most %d characters in an events file",
                          key->section, key->key, TANK_CONFIG_NAME_SHOWN_MAX, value,
                          TANK_CONFIG_VALUE_MAX - 1);
        return TANK_CONFIG_ERR_BAD_VALUE;
    }
    tank_config_event_t *ev = &self->items[self->count];
    st = tank_config_parse_where(key, &where, value, &ev->value, err);
    if (st != TANK_CONFIG_OK) {
        return st;
    }
    ev->t_us = t_us;
    ev->key = key;
    ev->line = line_no;
    (void)snprintf(ev->text, sizeof ev->text, "%s", value);
    self->count++;
    return TANK_CONFIG_OK;
}

static tank_config_status_t load_events(tank_config_events_t *self, const tank_config_schema_t *schema,
                                        const char *name, tank_lines_t *src, tank_error_t *err)
{
    tank_error_clear(err);
    char line[TANK_CONFIG_LINE_MAX];
    while (tank_lines_read(src, line, (int)sizeof line) != NULL) {
        if (src->long_line != 0) {
            tank_error_set_at(err, name, src->long_line, "line too long; allowed: at most %d characters",
                              TANK_CONFIG_LINE_MAX - 3);
            return TANK_CONFIG_ERR_LINE_TOO_LONG;
        }
        const tank_config_status_t st = parse_event_line(self, schema, name, src->line, line, err);
        if (st != TANK_CONFIG_OK) {
            return st;
        }
    }
    const tank_lines_stop_t stop = tank_lines_stop(src);
    if (stop == TANK_LINES_READ_ERROR) {
        tank_error_set_errno(err, errno, "read error");
        tank_error_locate(err, name, 0);
        return TANK_CONFIG_ERR_OPEN;
    }
    if (stop != TANK_LINES_END) {
        char text[TANK_ERROR_MESSAGE_MAX / 2];
        tank_error_set_at(err, name, src->stop_line, "%s", tank_lines_stop_text(src, text, sizeof text));
        return TANK_CONFIG_ERR_OPEN;
    }
    return TANK_CONFIG_OK;
}

typedef struct {
    tank_config_events_t *events;
    const tank_config_schema_t *schema;
} events_target_t;

static tank_config_status_t load_event_lines(void *target, const char *name, tank_lines_t *src,
                                             tank_error_t *err)
{
    const events_target_t *t = target;
    return load_events(t->events, t->schema, name, src, err);
}

tank_config_status_t tank_config_events_load_file(tank_config_events_t *self,
                                                  const tank_config_schema_t *schema, const char *path,
                                                  tank_error_t *err)
{
    events_target_t target = {.events = self, .schema = schema};
    return tank_config_load_path(path, load_event_lines, &target, err);
}

tank_config_status_t tank_config_events_load_string(tank_config_events_t *self,
                                                    const tank_config_schema_t *schema, const char *name,
                                                    const char *text, tank_error_t *err)
{
    tank_lines_t src;
    tank_lines_init_text(&src, text);
    return load_events(self, schema, name, &src, err);
}

const tank_config_event_t *tank_config_events_due(tank_config_events_t *self, uint64_t now_us)
{
    if (self->next >= self->count || self->items[self->next].t_us > now_us) {
        return NULL;
    }
    return &self->items[self->next++];
}

void tank_config_event_apply(const tank_config_event_t *event, void *cfg)
{
    tank_config_store_value(event->key, cfg, &event->value, event->text);
}
