/*
 * tank_config: table-driven configuration (INI files via inih, --set overrides, timed events files).
 *
 * A process describes each of its keys once, in a static const table of tank_config_key_t: section, key,
 * type, allowed range or names, unit, default (as text, parsed exactly like a file value), whether the key
 * may change at run time, help text, and where the value lives in the process's own config struct
 * (offsetof/sizeof, see TANK_CONFIG_FIELD). Everything else is derived from the table: defaults,
 * validation, error messages, the Markdown key reference (--help-config, docs/config-*.md:
 * tank_config_print.h) and the validation of events files (tank_config_events.h). No process writes its own
 * INI or events parsing.
 *
 * Storage per type (the field's size is checked against it by tank_config_defaults):
 *   TANK_CONFIG_DOUBLE -> double      range [min, max]; -HUGE_VAL / HUGE_VAL mean unbounded; optionally a
 *                                     word instead of a number (auto_word, e.g. "auto"), kept in a bool
 *   TANK_CONFIG_INT    -> int64_t     range [min, max] (decimal integers only)
 *   TANK_CONFIG_BOOL   -> bool        true|false|1|0|yes|no|on|off (case-insensitive)
 *   TANK_CONFIG_ENUM   -> int         index into names (a NULL-terminated list; exact, case-sensitive)
 *   TANK_CONFIG_STRING -> char[size]  at most size - 1 characters
 *   TANK_CONFIG_DOUBLE_LIST -> tank_config_list_t  1 .. TANK_CONFIG_LIST_MAX numbers separated by commas,
 *                      optionally in brackets ("5, 9, 15" or "[5, 9, 15]"), each in [min, max]; start-time
 *                      only (a list key may not be run-time)
 *
 * Errors: each call returns a tank_config_status_t and fills the caller's tank_error_t (tank_error.h; may be
 * NULL) with the file and 1-based line (file "" for --set, shortcuts and defaults, whose origin starts the
 * message instead) and a message that names the key, the value, the problem and what is allowed; as
 * tank_error_format writes it:
 *   FILE:LINE: [section] key = 'value': <problem>; allowed: <range or names>
 * Problems: unknown section, unknown key in [section], not a number, not an integer, out of range,
 * unknown name, not a boolean, too long, not a run-time key (events), given twice (a key or [section]
 * repeated in one file: the last one would win unseen), and for whole lines: syntax error, indented line
 * (inih reads it as a continuation of the value before), line too long, cannot open, is a directory,
 * NUL byte (not a text file), more than TANK_LINES_MAX_BYTES bytes (tank_lines.h: no input can hang a
 * loader, /dev/zero included).
 *
 * No global mutable state, no allocation: the caller owns the config struct, the error record and the
 * storage of the events array. inih reads the file on the stack.
 */
#ifndef TANK_CONFIG_H
#define TANK_CONFIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "tank_error.h"

typedef enum {
    TANK_CONFIG_DOUBLE = 0,
    TANK_CONFIG_INT = 1,
    TANK_CONFIG_BOOL = 2,
    TANK_CONFIG_ENUM = 3,
    TANK_CONFIG_STRING = 4,
    TANK_CONFIG_DOUBLE_LIST = 5,
} tank_config_type_t;

/* Storage of a TANK_CONFIG_DOUBLE_LIST key: v[0 .. n-1] in the order written. */
#define TANK_CONFIG_LIST_MAX 8
typedef struct {
    size_t n;
    double v[TANK_CONFIG_LIST_MAX];
} tank_config_list_t;

typedef enum {
    TANK_CONFIG_OK = 0,
    TANK_CONFIG_ERR_OPEN,            /* file cannot be opened, read or closed (err->sys_errno), is a
                                      * directory, holds a NUL byte or more than TANK_LINES_MAX_BYTES */
    TANK_CONFIG_ERR_SYNTAX,          /* a line that is neither [section], key = value nor a comment; an
                                      * indented line; a key or section given twice in one file */
    TANK_CONFIG_ERR_LINE_TOO_LONG,   /* a line longer than TANK_CONFIG_LINE_MAX - 2 characters */
    TANK_CONFIG_ERR_UNKNOWN_SECTION, /* section not in the table */
    TANK_CONFIG_ERR_UNKNOWN_KEY,     /* key not in the table for that section */
    TANK_CONFIG_ERR_BAD_VALUE,       /* not a number / integer / boolean / known name, or a string too long */
    TANK_CONFIG_ERR_RANGE,           /* a number outside [min, max] */
    TANK_CONFIG_ERR_NOT_RUNTIME,     /* events file or run-time change of a key that is start-time only */
    TANK_CONFIG_ERR_EVENT_SYNTAX,    /* events line is not 'T_S SECTION.KEY VALUE', or bad time */
    TANK_CONFIG_ERR_EVENT_ORDER,     /* event time before the previous event's */
    TANK_CONFIG_ERR_EVENTS_FULL,     /* more events than the storage holds */
    TANK_CONFIG_ERR_SCHEMA,          /* the key table itself is wrong (a programming error) */
    TANK_CONFIG_ERR_CONFLICT,        /* values valid one by one contradict each other (a process's cross-key
                                      * check, e.g. level1.range_min >= level1.range_max) */
} tank_config_status_t;

typedef struct {
    const char *section; /* e.g. "setpoint" */
    const char *key;     /* e.g. "h2" */
    tank_config_type_t type;
    double min; /* DOUBLE/INT/DOUBLE_LIST (each element): inclusive lower bound (-HUGE_VAL: none) */
    double max; /* DOUBLE/INT/DOUBLE_LIST (each element): inclusive upper bound (HUGE_VAL: none) */
    const char *const *names; /* ENUM: NULL-terminated allowed names; the value stored is the index */
    const char *unit;         /* physical unit for docs and messages ("cm", "s", "cm^3/s"), "" if none */
    const char *default_text; /* default value, written as in a file */
    bool runtime;             /* may be changed while running (events files, commands) */
    const char *help;         /* one line for the key reference */
    size_t offset;            /* where the value lives in the process's config struct */
    size_t size;              /* size of that field (STRING: the buffer size, including the NUL) */
    /* DOUBLE only, optional: a word accepted instead of a number, e.g. "auto" for a setting the process
     * derives itself. The word sets the bool field at auto_offset (TANK_CONFIG_AUTO_FLAG) true and the double
     * to 0 (not to be used while the flag is set); a number sets the flag false. NULL: numbers only. */
    const char *auto_word;
    size_t auto_offset;
    size_t auto_size;
    /* With auto_word: the number 0 still means the word, as it did before the word existed; each use writes
     * a deprecation warning to stderr ("PROGRAM: WHERE: warning: [pid] tt = 0 is deprecated; use
     * [pid] tt = auto"). Checked before the range, so min may exclude 0. */
    bool auto_legacy_zero;
} tank_config_key_t;

/* .offset and .size of a field of a config struct, for a tank_config_key_t initialiser. */
#define TANK_CONFIG_FIELD(type, member) .offset = offsetof(type, member), .size = sizeof(((type *)0)->member)
/* .auto_offset and .auto_size of the bool that a DOUBLE key's auto_word sets. */
#define TANK_CONFIG_AUTO_FLAG(type, member)                                                                  \
    .auto_offset = offsetof(type, member), .auto_size = sizeof(((type *)0)->member)

/* A key's former name, still accepted in config files and --set: each use writes one deprecation warning
 * to stderr ("PROGRAM: WHERE: warning: [io] iface is deprecated; use [can] iface") and sets the key of the
 * new name. */
typedef struct {
    const char *old_section;
    const char *old_key;
    const char *section; /* the name now: a key of the table */
    const char *key;
} tank_config_alias_t;

typedef struct {
    const char *program;           /* e.g. "tank-controller"; used in the Markdown title */
    const char *intro;             /* paragraph under the title of the Markdown reference ("" for none) */
    const tank_config_key_t *keys; /* grouped by section, in the order the reference lists them */
    size_t n_keys;
    const tank_config_alias_t *aliases; /* deprecated names (may be NULL) */
    size_t n_aliases;
} tank_config_schema_t;

/* Longest accepted line (config and events files), including newline and NUL. */
#define TANK_CONFIG_LINE_MAX 200

/* Most keys a schema may have (the INI loader keeps a line number per key to refuse repeated keys). */
#define TANK_CONFIG_KEYS_MAX 512

/* Checks the table (types, sizes, names, ranges) and stores every default into cfg. An error here is a
 * bug in the table (TANK_CONFIG_ERR_SCHEMA or the value error of the default). */
tank_config_status_t tank_config_defaults(const tank_config_schema_t *schema, void *cfg, tank_error_t *err);

/* Loads an INI file over the values already in cfg (call tank_config_defaults first). Stops reporting at
 * the first error; on error cfg may hold some of the file's earlier values (the process must not start). */
tank_config_status_t tank_config_load_file(const tank_config_schema_t *schema, void *cfg, const char *path,
                                           tank_error_t *err);

/* Same for INI text in memory; name stands for the file name in messages. */
tank_config_status_t tank_config_load_string(const tank_config_schema_t *schema, void *cfg, const char *name,
                                             const char *text, tank_error_t *err);

/* One "section.key=value" assignment (the argument of --set). Error messages read
 * "--set section.key=value: [section] key = 'value': <problem>; allowed: ...". */
tank_config_status_t tank_config_set(const tank_config_schema_t *schema, void *cfg, const char *assignment,
                                     tank_error_t *err);

/* One value for a known section/key, validated like a file value; origin prefixes the message (e.g.
 * "--setpoint"). */
tank_config_status_t tank_config_set_key(const tank_config_schema_t *schema, void *cfg, const char *origin,
                                         const char *section, const char *key, const char *value,
                                         tank_error_t *err);

/* The table entry for section/key, or NULL. */
const tank_config_key_t *tank_config_find(const tank_config_schema_t *schema, const char *section,
                                          const char *key);

/* True if key is section/key (for dispatching on events). */
bool tank_config_key_is(const tank_config_key_t *key, const char *section, const char *key_name);

/* The value of key in cfg as text (as it would be written in a file) into buf. Returns buf. */
const char *tank_config_format_value(const tank_config_key_t *key, const void *cfg, char *buf, size_t size);

/* "0.5 .. 20 cm", "pid, fuzzy", ... : what tank_config accepts for key. Returns buf. */
const char *tank_config_format_allowed(const tank_config_key_t *key, char *buf, size_t size);

/* A validated value of a key (the member of its type; STRING values are kept as text by the caller). */
typedef struct {
    union {
        double d;
        int64_t i;
        bool b;
        int e;
    };
    bool automatic; /* DOUBLE with auto_word: the word (or a deprecated 0) was given; d is 0 */
} tank_config_value_t;

#endif
