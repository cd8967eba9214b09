/*
 * tank_config_internal: the parts of tank_config.c that tank_config_events.c and tank_config_print.c
 * share. Private to common/: processes use tank_config.h, tank_config_events.h and tank_config_print.h.
 */
#ifndef TANK_CONFIG_INTERNAL_H
#define TANK_CONFIG_INTERNAL_H

#include <stdbool.h>
#include <stddef.h>

#include "tank_config.h"
#include "tank_error.h"
#include "tank_lines.h"

/* A section/key name as written by the user is copied into messages up to this length. */
#define TANK_CONFIG_NAME_SHOWN_MAX 64

/* Where a value comes from: a line of a file, or (file NULL) an origin such as "--set a.b=1" or
 * "default" that prefixes the message. */
typedef struct {
    const char *file; /* file name as given, NULL when the value is not from a file */
    unsigned line;    /* 1-based line in file */
    const char *origin;
    const char *program; /* schema->program, for warnings (NULL: "tank_config") */
} tank_config_where_t;

/* The failure at where: file and line in err, or the message prefixed by "ORIGIN: ". NULL err is ignored. */
void tank_config_fail(tank_error_t *err, const tank_config_where_t *where, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* where as text, "FILE:LINE" or the origin (for warnings). Returns buf. */
const char *tank_config_where_text(const tank_config_where_t *where, char *buf, size_t size);

/* Appends to buf (always NUL-terminated, silently truncated). */
void tank_config_append(char *buf, size_t size, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

/* "double", "int", "bool", "enum" or "string". */
const char *tank_config_type_name(tank_config_type_t type);

/* Parses value for key into *out (and checks it); on error "[section] key = 'value': <problem>; allowed:
 * <range or names>" at where in err. */
tank_config_status_t tank_config_parse_where(const tank_config_key_t *key, const tank_config_where_t *where,
                                             const char *value, tank_config_value_t *out, tank_error_t *err);

/* Stores a parsed value (STRING: text, whose length tank_config_parse_where checked) into cfg's field. */
void tank_config_store_value(const tank_config_key_t *key, void *cfg, const tank_config_value_t *value,
                             const char *text);

/* The table entry for section/key in *found, or the "unknown section/key" message (at where, with the list
 * of what exists) in err and TANK_CONFIG_ERR_UNKNOWN_SECTION / _KEY. */
tank_config_status_t tank_config_lookup(const tank_config_schema_t *schema, const tank_config_where_t *where,
                                        const char *section, const char *key, const char *value,
                                        const tank_config_key_t **found, tank_error_t *err);

/* Reads the lines of src (name stands for the source in messages) into the loader's own target. */
typedef tank_config_status_t (*tank_config_lines_fn)(void *target, const char *name, tank_lines_t *src,
                                                     tank_error_t *err);

/* Runs load on the lines of the file at path (named path in messages): "cannot open" with errno
 * (TANK_CONFIG_ERR_OPEN) when it cannot be opened, "cannot close" when closing fails after a successful
 * load; otherwise load's status. */
tank_config_status_t tank_config_load_path(const char *path, tank_config_lines_fn load, void *target,
                                           tank_error_t *err);

/* Splits "section.key" into the two buffers of size bytes each. False if there is no dot, a part is empty or
 * a part is too long. */
bool tank_config_split_dotted(const char *dotted, size_t len, char *section, char *key, size_t size);

#endif
