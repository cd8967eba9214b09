/*
 * tank_config_internal: the parts of tank_config.c that tank_config_events.c and tank_config_print.c
 * share. Private to common/: processes use tank_config.h, tank_config_events.h and tank_config_print.h.
 */
#ifndef TANK_CONFIG_INTERNAL_H
#define TANK_CONFIG_INTERNAL_H

#include <stdbool.h>
#include <stddef.h>

#include "tank_config.h"
#include "tank_lines.h"

/* A section/key name as written by the user is copied into messages up to this length. */
#define TANK_CONFIG_NAME_SHOWN_MAX 64

/* printf into err->msg (truncated to TANK_CONFIG_ERROR_MAX). */
void tank_config_set_error(tank_config_error_t *err, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

/* Appends to buf (always NUL-terminated, silently truncated). */
void tank_config_append(char *buf, size_t size, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

/* "double", "int", "bool", "enum" or "string". */
const char *tank_config_type_name(tank_config_type_t type);

/* Parses value for key into *out (and checks it); on error the message "WHERE: [section] key = 'value':
 * <problem>; allowed: <range or names>" in err. */
tank_config_status_t tank_config_parse_where(const tank_config_key_t *key, const char *where,
                                             const char *value, tank_config_value_t *out,
                                             tank_config_error_t *err);

/* Stores a parsed value (STRING: text, whose length tank_config_parse_where checked) into cfg's field. */
void tank_config_store_value(const tank_config_key_t *key, void *cfg, const tank_config_value_t *value,
                             const char *text);

/* The table entry for section/key in *found, or the "unknown section/key" message (prefixed by where, with
 * the list of what exists) in err and TANK_CONFIG_ERR_UNKNOWN_SECTION / _KEY. */
tank_config_status_t tank_config_lookup(const tank_config_schema_t *schema, const char *where,
                                        const char *section, const char *key, const char *value,
                                        const tank_config_key_t **found, tank_config_error_t *err);

/* Reads the lines of src (name stands for the source in messages) into the loader's own target. */
typedef tank_config_status_t (*tank_config_lines_fn)(void *target, const char *name, tank_lines_t *src,
                                                     tank_config_error_t *err);

/* Runs load on the lines of the file at path (named path in messages): "PATH: cannot open: <strerror>"
 * (TANK_CONFIG_ERR_OPEN) when it cannot be opened, "PATH: cannot close: <strerror>" when closing fails
 * after a successful load; otherwise load's status. */
tank_config_status_t tank_config_load_path(const char *path, tank_config_lines_fn load, void *target,
                                           tank_config_error_t *err);

/* Splits "section.key" into the two buffers of size bytes each. False if there is no dot, a part is empty or
 * a part is too long. */
bool tank_config_split_dotted(const char *dotted, size_t len, char *section, char *key, size_t size);

#endif
