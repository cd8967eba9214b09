#include "tank_config.h"

#include "tank_config_internal.h"
#include "tank_lines.h"

#include <ini.h>

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

/* Accepted spellings of booleans, true ones at even indices. */
static const char *const bool_names[] = {"true", "false", "1", "0", "yes", "no", "on", "off"};
#define N_BOOL_NAMES (sizeof bool_names / sizeof bool_names[0])

void tank_config_fail(tank_error_t *err, const tank_config_where_t *where, const char *fmt, ...)
{
    if (err == NULL) {
        return;
    }
    char text[TANK_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    if (vsnprintf(text, sizeof text, fmt, ap) < 0) {
        text[0] = '\0';
    }
    va_end(ap);
    if (where->file != NULL) {
        tank_error_set_at(err, where->file, where->line, "%s", text);
    } else {
        tank_error_set(err, "%s: %s", where->origin, text);
    }
}

const char *tank_config_where_text(const tank_config_where_t *where, char *buf, size_t size)
{
    if (where->file != NULL) {
        (void)snprintf(buf, size, "%s:%u", where->file, where->line);
    } else {
        (void)snprintf(buf, size, "%s", where->origin);
    }
    return buf;
}

void tank_config_append(char *buf, size_t size, const char *fmt, ...)
{
    const size_t used = strlen(buf);
    if (used + 1 >= size) {
        return;
    }
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(buf + used, size - used, fmt, ap);
    va_end(ap);
}

const char *tank_config_type_name(tank_config_type_t type)
{
    switch (type) {
    case TANK_CONFIG_DOUBLE:
        return "double";
    case TANK_CONFIG_INT:
        return "int";
    case TANK_CONFIG_BOOL:
        return "bool";
    case TANK_CONFIG_ENUM:
        return "enum";
    case TANK_CONFIG_STRING:
        return "string";
    case TANK_CONFIG_DOUBLE_LIST:
        return "list";
    }
    return "?";
}

static size_t count_names(const char *const *names)
{
    size_t n = 0;
    while (names[n] != NULL) {
        n++;
    }
    return n;
}

/* Longest value of a STRING key: its field, and one line of a config file as tank_config_print_values
 * writes it ("key = value"), so that every value loaded prints as a file that loads again (a 194-character
 * [lcm] url read from "url =VALUE" printed as a line too long: a finding of fuzz_config_ini). */
static size_t string_max(const tank_config_key_t *key)
{
    const size_t line = (size_t)TANK_CONFIG_LINE_MAX - 3u; /* characters before the '\n' */
    const size_t overhead = strlen(key->key) + 3u;         /* "key = " */
    const size_t by_line = line > overhead ? line - overhead : 0u;
    return key->size - 1u < by_line ? key->size - 1u : by_line;
}

const char *tank_config_format_allowed(const tank_config_key_t *key, char *buf, size_t size)
{
    buf[0] = '\0';
    const char *unit = key->unit != NULL ? key->unit : "";
    const char *sep = unit[0] != '\0' ? " " : "";
    switch (key->type) {
    case TANK_CONFIG_DOUBLE:
    case TANK_CONFIG_INT: {
        const char *what = key->type == TANK_CONFIG_INT ? "integers " : "";
        if (key->type == TANK_CONFIG_DOUBLE && key->auto_word != NULL) {
            tank_config_append(buf, size, "%s, or ", key->auto_word);
        }
        const bool lo = isfinite(key->min);
        const bool hi = isfinite(key->max);
        if (lo && hi) {
            tank_config_append(buf, size, "%s%.10g .. %.10g%s%s", what, key->min, key->max, sep, unit);
        } else if (lo) {
            tank_config_append(buf, size, "%s>= %.10g%s%s", what, key->min, sep, unit);
        } else if (hi) {
            tank_config_append(buf, size, "%s<= %.10g%s%s", what, key->max, sep, unit);
        } else {
            tank_config_append(buf, size, "%s%s", key->type == TANK_CONFIG_INT ? "any integer" : "any number",
                               sep);
            tank_config_append(buf, size, "%s", unit);
        }
        break;
    }
    case TANK_CONFIG_BOOL:
        for (size_t i = 0; i < N_BOOL_NAMES; i++) {
            tank_config_append(buf, size, "%s%s", i > 0 ? ", " : "", bool_names[i]);
        }
        break;
    case TANK_CONFIG_ENUM:
        for (size_t i = 0; key->names[i] != NULL; i++) {
            tank_config_append(buf, size, "%s%s", i > 0 ? ", " : "", key->names[i]);
        }
        break;
    case TANK_CONFIG_STRING:
        tank_config_append(buf, size, "at most %zu characters", string_max(key));
        break;
    case TANK_CONFIG_DOUBLE_LIST:
        tank_config_append(buf, size, "1 .. %d comma-separated numbers, each %.10g .. %.10g%s%s",
                           TANK_CONFIG_LIST_MAX, key->min, key->max, sep, unit);
        break;
    }
    return buf;
}

/* A DOUBLE_LIST value: "x1, x2, ..." or "[x1, x2, ...]", 1 .. TANK_CONFIG_LIST_MAX finite numbers in
 * [min, max]. Into *out when out is not NULL; else only checked. */
static tank_config_status_t parse_list(const tank_config_key_t *key, const char *text,
                                       tank_config_list_t *out, char *problem, size_t problem_size)
{
    tank_config_list_t list = {.n = 0};
    const char *p = text;
    const size_t len = strlen(text);
    const bool bracketed = len >= 2 && text[0] == '[' && text[len - 1] == ']';
    const char *end_all = bracketed ? text + len - 1 : text + len;
    if (bracketed) {
        p++;
    }
    for (;;) {
        while (p < end_all && isspace((unsigned char)*p)) {
            p++;
        }
        char *end = NULL;
        errno = 0;
        const double v = strtod(p, &end);
        if (end == p || end > end_all || !isfinite(v)) {
            (void)snprintf(problem, problem_size, "element %zu is not a number", list.n + 1);
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        if (list.n == TANK_CONFIG_LIST_MAX) {
            (void)snprintf(problem, problem_size, "more than %d elements", TANK_CONFIG_LIST_MAX);
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        if (v < key->min || v > key->max || errno == ERANGE) {
            (void)snprintf(problem, problem_size, "element %zu out of range", list.n + 1);
            return TANK_CONFIG_ERR_RANGE;
        }
        list.v[list.n++] = v;
        p = end;
        while (p < end_all && isspace((unsigned char)*p)) {
            p++;
        }
        if (p == end_all) {
            break;
        }
        if (*p != ',') {
            (void)snprintf(problem, problem_size, "expected ',' after element %zu", list.n);
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        p++;
    }
    if (out != NULL) {
        *out = list;
    }
    return TANK_CONFIG_OK;
}

/* True if text, written as "key = text", reads back as text: inih strips blanks around a value and cuts
 * it at a ';' after a blank (an inline comment); "fis =;x" gives ";x", which prints as "fis = ;x" and
 * would read back as "" (a finding of fuzz_config_ini). */
static bool ini_safe(const char *text)
{
    const size_t len = strlen(text);
    if (len == 0) {
        return true;
    }
    if (text[0] == ';' || isspace((unsigned char)text[0]) || isspace((unsigned char)text[len - 1])) {
        return false;
    }
    for (size_t i = 1; i < len; i++) {
        if (text[i] == ';' && isspace((unsigned char)text[i - 1])) {
            return false;
        }
    }
    return true;
}

/* Parses text for key into *out (and checks it), or fills problem with "<problem>". *legacy_zero: a
 * deprecated 0 was read as the key's auto_word. */
static tank_config_status_t parse_value(const tank_config_key_t *key, const char *text,
                                        tank_config_value_t *out, bool *legacy_zero, char *problem,
                                        size_t problem_size)
{
    out->automatic = false;
    *legacy_zero = false;
    switch (key->type) {
    case TANK_CONFIG_DOUBLE: {
        if (key->auto_word != NULL && strcmp(text, key->auto_word) == 0) {
            out->d = 0.0;
            out->automatic = true;
            return TANK_CONFIG_OK;
        }
        char *end = NULL;
        errno = 0;
        const double v = strtod(text, &end);
        if (text[0] == '\0' || isspace((unsigned char)text[0]) || *end != '\0' || !isfinite(v)) {
            if (key->auto_word != NULL) {
                (void)snprintf(problem, problem_size, "neither a number nor '%s'", key->auto_word);
            } else {
                (void)snprintf(problem, problem_size, "not a number");
            }
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        if (key->auto_word != NULL && key->auto_legacy_zero && fpclassify(v) == FP_ZERO) {
            out->d = 0.0;
            out->automatic = true;
            *legacy_zero = true;
            return TANK_CONFIG_OK;
        }
        if (v < key->min || v > key->max || errno == ERANGE) {
            (void)snprintf(problem, problem_size, "out of range");
            return TANK_CONFIG_ERR_RANGE;
        }
        out->d = v;
        return TANK_CONFIG_OK;
    }
    case TANK_CONFIG_INT: {
        char *end = NULL;
        errno = 0;
        const long long v = strtoll(text, &end, 10);
        if (text[0] == '\0' || isspace((unsigned char)text[0]) || *end != '\0') {
            (void)snprintf(problem, problem_size, "not an integer");
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        if (errno == ERANGE || (double)v < key->min || (double)v > key->max) {
            (void)snprintf(problem, problem_size, "out of range");
            return TANK_CONFIG_ERR_RANGE;
        }
        out->i = (int64_t)v;
        return TANK_CONFIG_OK;
    }
    case TANK_CONFIG_BOOL:
        for (size_t i = 0; i < N_BOOL_NAMES; i++) {
            if (strcasecmp(text, bool_names[i]) == 0) {
                out->b = (i % 2u) == 0;
                return TANK_CONFIG_OK;
            }
        }
        (void)snprintf(problem, problem_size, "not a boolean");
        return TANK_CONFIG_ERR_BAD_VALUE;
    case TANK_CONFIG_ENUM:
        for (size_t i = 0; key->names[i] != NULL; i++) {
            if (strcmp(text, key->names[i]) == 0) {
                out->e = (int)i;
                return TANK_CONFIG_OK;
            }
        }
        (void)snprintf(problem, problem_size, "unknown name");
        return TANK_CONFIG_ERR_BAD_VALUE;
    case TANK_CONFIG_STRING: {
        const size_t len = strlen(text);
        if (len > string_max(key)) {
            (void)snprintf(problem, problem_size, "too long (%zu characters)", len);
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        if (!ini_safe(text)) {
            (void)snprintf(
                problem, problem_size,
                "INI would read it back otherwise (a leading ';', a blank before ';', outer blanks)");
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        return TANK_CONFIG_OK;
    }
    case TANK_CONFIG_DOUBLE_LIST:
        /* Checked only: tank_config_store_value parses it into the field (the union has no list). */
        return parse_list(key, text, NULL, problem, problem_size);
    }
    (void)snprintf(problem, problem_size, "bad type in key table");
    return TANK_CONFIG_ERR_SCHEMA;
}

void tank_config_store_value(const tank_config_key_t *key, void *cfg, const tank_config_value_t *value,
                             const char *text)
{
    unsigned char *field = (unsigned char *)cfg + key->offset;
    switch (key->type) {
    case TANK_CONFIG_DOUBLE:
        memcpy(field, &value->d, sizeof value->d);
        if (key->auto_word != NULL) {
            memcpy((unsigned char *)cfg + key->auto_offset, &value->automatic, sizeof value->automatic);
        }
        break;
    case TANK_CONFIG_INT:
        memcpy(field, &value->i, sizeof value->i);
        break;
    case TANK_CONFIG_BOOL:
        memcpy(field, &value->b, sizeof value->b);
        break;
    case TANK_CONFIG_ENUM:
        memcpy(field, &value->e, sizeof value->e);
        break;
    case TANK_CONFIG_STRING: {
        /* Length checked by parse_value against key->size. */
        const size_t len = strlen(text);
        memcpy(field, text, len + 1);
        break;
    }
    case TANK_CONFIG_DOUBLE_LIST: {
        /* Checked by parse_value already, so this parse succeeds. */
        tank_config_list_t list = {.n = 0};
        char problem[96];
        (void)parse_list(key, text, &list, problem, sizeof problem);
        memcpy(field, &list, sizeof list);
        break;
    }
    }
}

tank_config_status_t tank_config_parse_where(const tank_config_key_t *key, const tank_config_where_t *where,
                                             const char *value, tank_config_value_t *out, tank_error_t *err)
{
    char problem[96];
    bool legacy_zero = false;
    const tank_config_status_t st = parse_value(key, value, out, &legacy_zero, problem, sizeof problem);
    if (legacy_zero) {
        char place[TANK_ERROR_MESSAGE_MAX / 2];
        fprintf(stderr, "%s: %s: warning: [%s] %s = %s is deprecated; use [%s] %s = %s\n",
                where->program != NULL ? where->program : "tank_config",
                tank_config_where_text(where, place, sizeof place), key->section, key->key, value,
                key->section, key->key, key->auto_word);
    }
    if (st != TANK_CONFIG_OK) {
        char allowed[TANK_ERROR_MESSAGE_MAX / 2];
        tank_config_fail(err, where, "[%s] %s = '%.*s': %s; allowed: %s", key->section, key->key,
                         TANK_CONFIG_NAME_SHOWN_MAX, value, problem,
                         tank_config_format_allowed(key, allowed, sizeof allowed));
    }
    return st;
}

/* Validates and stores one value; an error is placed at where. */
static tank_config_status_t apply_value(const tank_config_key_t *key, void *cfg,
                                        const tank_config_where_t *where, const char *value,
                                        tank_error_t *err)
{
    tank_config_value_t v;
    const tank_config_status_t st = tank_config_parse_where(key, where, value, &v, err);
    if (st != TANK_CONFIG_OK) {
        return st;
    }
    tank_config_store_value(key, cfg, &v, value);
    return TANK_CONFIG_OK;
}

static bool section_exists(const tank_config_schema_t *schema, const char *section)
{
    for (size_t i = 0; i < schema->n_keys; i++) {
        if (strcmp(schema->keys[i].section, section) == 0) {
            return true;
        }
    }
    return false;
}

const tank_config_key_t *tank_config_find(const tank_config_schema_t *schema, const char *section,
                                          const char *key)
{
    for (size_t i = 0; i < schema->n_keys; i++) {
        if (strcmp(schema->keys[i].section, section) == 0 && strcmp(schema->keys[i].key, key) == 0) {
            return &schema->keys[i];
        }
    }
    return NULL;
}

bool tank_config_key_is(const tank_config_key_t *key, const char *section, const char *key_name)
{
    return key != NULL && strcmp(key->section, section) == 0 && strcmp(key->key, key_name) == 0;
}

/* The "unknown section/key" message with the list of what exists. */
tank_config_status_t tank_config_lookup(const tank_config_schema_t *schema, const tank_config_where_t *where,
                                        const char *section, const char *key, const char *value,
                                        const tank_config_key_t **found, tank_error_t *err)
{
    *found = tank_config_find(schema, section, key);
    if (*found != NULL) {
        return TANK_CONFIG_OK;
    }
    for (size_t i = 0; i < schema->n_aliases; i++) {
        const tank_config_alias_t *a = &schema->aliases[i];
        if (strcmp(a->old_section, section) == 0 && strcmp(a->old_key, key) == 0) {
            *found = tank_config_find(schema, a->section, a->key);
            if (*found != NULL) {
                char place[TANK_ERROR_MESSAGE_MAX / 2];
                fprintf(stderr, "%s: %s: warning: [%s] %s is deprecated; use [%s] %s\n", schema->program,
                        tank_config_where_text(where, place, sizeof place), section, key, a->section, a->key);
                return TANK_CONFIG_OK;
            }
        }
    }
    char allowed[TANK_ERROR_MESSAGE_MAX / 2] = "";
    if (!section_exists(schema, section)) {
        for (size_t i = 0; i < schema->n_keys; i++) {
            const char *s = schema->keys[i].section;
            if (i == 0 || strcmp(s, schema->keys[i - 1].section) != 0) {
                tank_config_append(allowed, sizeof allowed, "%s[%s]", allowed[0] != '\0' ? ", " : "", s);
            }
        }
        if (section[0] == '\0') {
            tank_config_fail(err, where, "%.*s = '%.*s': key outside any section; allowed: %s",
                             TANK_CONFIG_NAME_SHOWN_MAX, key, TANK_CONFIG_NAME_SHOWN_MAX, value, allowed);
        } else {
            tank_config_fail(err, where, "[%.*s] %.*s = '%.*s': unknown section; allowed: %s",
                             TANK_CONFIG_NAME_SHOWN_MAX, section, TANK_CONFIG_NAME_SHOWN_MAX, key,
                             TANK_CONFIG_NAME_SHOWN_MAX, value, allowed);
        }
        return TANK_CONFIG_ERR_UNKNOWN_SECTION;
    }
    for (size_t i = 0; i < schema->n_keys; i++) {
        if (strcmp(schema->keys[i].section, section) == 0) {
            tank_config_append(allowed, sizeof allowed, "%s%s", allowed[0] != '\0' ? ", " : "",
                               schema->keys[i].key);
        }
    }
    tank_config_fail(err, where, "[%.*s] %.*s = '%.*s': unknown key in [%.*s]; allowed: %s",
                     TANK_CONFIG_NAME_SHOWN_MAX, section, TANK_CONFIG_NAME_SHOWN_MAX, key,
                     TANK_CONFIG_NAME_SHOWN_MAX, value, TANK_CONFIG_NAME_SHOWN_MAX, section, allowed);
    return TANK_CONFIG_ERR_UNKNOWN_KEY;
}

static tank_config_status_t check_key_entry(const tank_config_key_t *key, tank_error_t *err)
{
    size_t want = 0;
    switch (key->type) {
    case TANK_CONFIG_DOUBLE:
        want = sizeof(double);
        break;
    case TANK_CONFIG_INT:
        want = sizeof(int64_t);
        break;
    case TANK_CONFIG_BOOL:
        want = sizeof(bool);
        break;
    case TANK_CONFIG_ENUM:
        want = sizeof(int);
        break;
    case TANK_CONFIG_STRING:
        want = key->size > 0 ? key->size : 1;
        break;
    case TANK_CONFIG_DOUBLE_LIST:
        want = sizeof(tank_config_list_t);
        break;
    }
    const bool list = key->type == TANK_CONFIG_DOUBLE_LIST;
    const bool numeric = key->type == TANK_CONFIG_DOUBLE || key->type == TANK_CONFIG_INT || list;
    const char *problem = NULL;
    if (want == 0) {
        problem = "unknown type";
    } else if (key->section == NULL || key->key == NULL || key->default_text == NULL || key->help == NULL) {
        problem = "section, key, default and help are required";
    } else if (key->size != want) {
        problem = "field size does not match the type";
    } else if (key->type == TANK_CONFIG_ENUM && (key->names == NULL || key->names[0] == NULL)) {
        problem = "enum without names";
    } else if (numeric && !(key->min <= key->max)) {
        problem = "min > max";
    } else if (key->auto_word != NULL &&
               (key->type != TANK_CONFIG_DOUBLE || key->auto_size != sizeof(bool))) {
        problem = "auto_word needs a DOUBLE key and a bool flag (TANK_CONFIG_AUTO_FLAG)";
    } else if (key->auto_legacy_zero && key->auto_word == NULL) {
        problem = "auto_legacy_zero without auto_word";
    } else if (list && key->runtime) {
        problem = "a list key cannot be run-time";
    }
    if (problem != NULL) {
        tank_error_set(err, "key table: [%s] %s (%s): %s", key->section != NULL ? key->section : "?",
                       key->key != NULL ? key->key : "?", tank_config_type_name(key->type), problem);
        return TANK_CONFIG_ERR_SCHEMA;
    }
    return TANK_CONFIG_OK;
}

tank_config_status_t tank_config_defaults(const tank_config_schema_t *schema, void *cfg, tank_error_t *err)
{
    tank_error_clear(err);
    const tank_config_where_t where = {.origin = "default", .program = schema->program};
    for (size_t i = 0; i < schema->n_keys; i++) {
        const tank_config_key_t *key = &schema->keys[i];
        tank_config_status_t st = check_key_entry(key, err);
        if (st == TANK_CONFIG_OK) {
            st = apply_value(key, cfg, &where, key->default_text, err);
        }
        if (st != TANK_CONFIG_OK) {
            return st;
        }
    }
    for (size_t i = 0; i < schema->n_aliases; i++) {
        const tank_config_alias_t *a = &schema->aliases[i];
        if (tank_config_find(schema, a->section, a->key) == NULL) {
            tank_error_set(err, "key table: alias [%s] %s names [%s] %s, which is not a key", a->old_section,
                           a->old_key, a->section, a->key);
            return TANK_CONFIG_ERR_SCHEMA;
        }
    }
    return TANK_CONFIG_OK;
}

/* ---- INI loading through inih ---- */

typedef struct {
    const tank_config_schema_t *schema;
    void *cfg;
    const char *name;
    tank_lines_t *src;
    tank_error_t *err;
    tank_config_status_t status; /* first error of ours (handler or line check) */
    unsigned error_line;         /* its line, 0 if none */
    /* Line at which this file set keys[i] (0: not yet), and opened the section whose first key is
     * keys[i]: a key or section given twice is refused rather than letting the last one win unseen. */
    unsigned key_line[TANK_CONFIG_KEYS_MAX];
    unsigned section_line[TANK_CONFIG_KEYS_MAX];
} ini_ctx_t;

static void ini_fail(ini_ctx_t *ctx, tank_config_status_t st, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* The first error of ours at the line just read. */
static void ini_fail(ini_ctx_t *ctx, tank_config_status_t st, const char *fmt, ...)
{
    if (ctx->error_line != 0) {
        return;
    }
    char text[TANK_ERROR_MESSAGE_MAX];
    va_list ap;
    va_start(ap, fmt);
    if (vsnprintf(text, sizeof text, fmt, ap) < 0) {
        text[0] = '\0';
    }
    va_end(ap);
    tank_error_set_at(ctx->err, ctx->name, ctx->src->line, "%s", text);
    ctx->status = st;
    ctx->error_line = ctx->src->line;
}

/* Index of the first key of section in the table, or n_keys if there is none. */
static size_t section_index(const tank_config_schema_t *schema, const char *section)
{
    size_t i = 0;
    while (i < schema->n_keys && strcmp(schema->keys[i].section, section) != 0) {
        i++;
    }
    return i;
}

/* Checks a raw line before inih sees it: inih reads an indented line as the continuation of the previous
 * value (a stray "  70" after "kp = 60" would set kp to 70), so indentation is refused; and a section
 * header that repeats one of this file is refused. */
static void ini_check_line(ini_ctx_t *ctx, const char *line)
{
    const char *s = line;
    if (ctx->src->line == 1 && strncmp(s, "\xEF\xBB\xBF", 3) == 0) {
        s += 3; /* UTF-8 byte order mark, which inih skips */
    }
    const char *start = s;
    while (*s != '\0' && isspace((unsigned char)*s)) {
        s++;
    }
    if (*s == '\0' || *s == ';' || *s == '#') {
        return;
    }
    if (s != start) {
        ini_fail(ctx, TANK_CONFIG_ERR_SYNTAX,
                 "indented line (inih would read it as a continuation of the value before); allowed: "
                 "'[section]', 'key = value' or a comment, starting in the first column");
        return;
    }
    if (*s != '[') {
        return;
    }
    const char *close = strchr(s, ']');
    if (close == NULL || (size_t)(close - s - 1) >= TANK_CONFIG_NAME_SHOWN_MAX) {
        return; /* inih reports the syntax error, or the unknown section comes with its first key */
    }
    char section[TANK_CONFIG_NAME_SHOWN_MAX];
    memcpy(section, s + 1, (size_t)(close - s - 1));
    section[close - s - 1] = '\0';
    const size_t idx = section_index(ctx->schema, section);
    if (idx >= ctx->schema->n_keys) {
        return;
    }
    if (ctx->section_line[idx] != 0) {
        ini_fail(ctx, TANK_CONFIG_ERR_SYNTAX,
                 "[%s] given twice (first at line %u); allowed: each section once per file", section,
                 ctx->section_line[idx]);
        return;
    }
    ctx->section_line[idx] = ctx->src->line;
}

/* inih reads through tank_lines, whose count names the line the handler is called for. */
static char *ini_reader_cb(char *str, int num, void *stream)
{
    ini_ctx_t *ctx = (ini_ctx_t *)stream;
    char *line = tank_lines_read(ctx->src, str, num);
    if (line != NULL) {
        ini_check_line(ctx, line);
    }
    return line;
}

static int ini_handler_cb(void *user, const char *section, const char *name, const char *value)
{
    ini_ctx_t *ctx = (ini_ctx_t *)user;
    if (ctx->error_line != 0) {
        return 1; /* only the first error is reported */
    }
    const tank_config_where_t where = {
        .file = ctx->name, .line = ctx->src->line, .program = ctx->schema->program};
    const tank_config_key_t *key = NULL;
    tank_config_status_t st = tank_config_lookup(ctx->schema, &where, section, name, value, &key, ctx->err);
    if (st == TANK_CONFIG_OK) {
        const size_t idx = (size_t)(key - ctx->schema->keys);
        if (ctx->key_line[idx] != 0) {
            ini_fail(ctx, TANK_CONFIG_ERR_SYNTAX,
                     "[%s] %s = '%.*s': given twice (first at line %u); allowed: each key once per file",
                     key->section, key->key, TANK_CONFIG_NAME_SHOWN_MAX, value, ctx->key_line[idx]);
            return 0;
        }
        ctx->key_line[idx] = ctx->src->line;
        st = apply_value(key, ctx->cfg, &where, value, ctx->err);
    }
    if (st != TANK_CONFIG_OK) {
        ctx->status = st;
        ctx->error_line = ctx->src->line;
        return 0;
    }
    return 1;
}

static tank_config_status_t load_source(const tank_config_schema_t *schema, void *cfg, const char *name,
                                        tank_lines_t *src, tank_error_t *err)
{
    tank_error_clear(err);
    if (schema->n_keys > TANK_CONFIG_KEYS_MAX) {
        tank_error_set(err, "key table: %zu keys; allowed: at most %d", schema->n_keys, TANK_CONFIG_KEYS_MAX);
        return TANK_CONFIG_ERR_SCHEMA;
    }
    ini_ctx_t ctx = {.schema = schema, .cfg = cfg, .name = name, .src = src, .err = err};
    const int rc = ini_parse_stream(ini_reader_cb, &ctx, ini_handler_cb, &ctx);
    /* Report whichever problem comes first in the file: a too-long line, a syntax error (inih's own line
     * number when we had no error there), a value error, or a limit that stopped the reading. */
    unsigned first = ctx.error_line;
    tank_config_status_t st = ctx.status;
    if (rc > 0 && (first == 0 || (unsigned)rc < first)) {
        first = (unsigned)rc;
        st = TANK_CONFIG_ERR_SYNTAX;
        tank_error_set_at(err, name, first,
                          "syntax error; allowed: '[section]', 'key = value', '; comment' or '# comment'");
    }
    if (src->long_line != 0 && (first == 0 || src->long_line <= first)) {
        first = src->long_line;
        st = TANK_CONFIG_ERR_LINE_TOO_LONG;
        tank_error_set_at(err, name, src->long_line, "line too long; allowed: at most %d characters",
                          TANK_CONFIG_LINE_MAX - 3);
    }
    const tank_lines_stop_t stop = tank_lines_stop(src);
    if (stop == TANK_LINES_READ_ERROR && st == TANK_CONFIG_OK) {
        st = TANK_CONFIG_ERR_OPEN;
        tank_error_set_errno(err, errno, "read error");
        tank_error_locate(err, name, 0);
    } else if (stop != TANK_LINES_END && (first == 0 || src->stop_line < first)) {
        char text[TANK_ERROR_MESSAGE_MAX / 2];
        st = TANK_CONFIG_ERR_OPEN;
        tank_error_set_at(err, name, src->stop_line, "%s", tank_lines_stop_text(src, text, sizeof text));
    }
    if (rc < 0 && st == TANK_CONFIG_OK) {
        st = TANK_CONFIG_ERR_OPEN;
        tank_error_set_at(err, name, 0, "cannot read (inih error %d)", rc);
    }
    return st;
}

tank_config_status_t tank_config_load_path(const char *path, tank_config_lines_fn load, void *target,
                                           tank_error_t *err)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        tank_error_set_errno(err, errno, "cannot open");
        tank_error_locate(err, path, 0);
        return TANK_CONFIG_ERR_OPEN;
    }
    /* A directory opens but cannot be read; other files that are not regular (a device, a pipe) are read
     * within the bounds of tank_lines. */
    struct stat info;
    if (fstat(fileno(f), &info) == 0 && S_ISDIR(info.st_mode)) {
        (void)fclose(f);
        tank_error_set_at(err, path, 0, "is a directory; allowed: a text file");
        return TANK_CONFIG_ERR_OPEN;
    }
    tank_lines_t src;
    tank_lines_init_stream(&src, f);
    const tank_config_status_t st = load(target, path, &src, err);
    if (fclose(f) != 0 && st == TANK_CONFIG_OK) {
        tank_error_set_errno(err, errno, "cannot close");
        tank_error_locate(err, path, 0);
        return TANK_CONFIG_ERR_OPEN;
    }
    return st;
}

typedef struct {
    const tank_config_schema_t *schema;
    void *cfg;
} ini_target_t;

static tank_config_status_t load_ini_lines(void *target, const char *name, tank_lines_t *src,
                                           tank_error_t *err)
{
    const ini_target_t *t = target;
    return load_source(t->schema, t->cfg, name, src, err);
}

tank_config_status_t tank_config_load_file(const tank_config_schema_t *schema, void *cfg, const char *path,
                                           tank_error_t *err)
{
    ini_target_t target = {.schema = schema, .cfg = cfg};
    return tank_config_load_path(path, load_ini_lines, &target, err);
}

tank_config_status_t tank_config_load_string(const tank_config_schema_t *schema, void *cfg, const char *name,
                                             const char *text, tank_error_t *err)
{
    tank_lines_t src;
    tank_lines_init_text(&src, text);
    return load_source(schema, cfg, name, &src, err);
}

/* Splits "section.key" (at the last dot, so sections may not contain dots but keys may not either) into
 * the two buffers. Returns false if there is no dot or a part is empty or too long. */
bool tank_config_split_dotted(const char *dotted, size_t len, char *section, char *key, size_t size)
{
    const char *dot = memchr(dotted, '.', len);
    if (dot == NULL) {
        return false;
    }
    const size_t slen = (size_t)(dot - dotted);
    const size_t klen = len - slen - 1u;
    if (slen == 0 || klen == 0 || slen >= size || klen >= size) {
        return false;
    }
    memcpy(section, dotted, slen);
    section[slen] = '\0';
    memcpy(key, dot + 1, klen);
    key[klen] = '\0';
    return true;
}

tank_config_status_t tank_config_set_key(const tank_config_schema_t *schema, void *cfg, const char *origin,
                                         const char *section, const char *key, const char *value,
                                         tank_error_t *err)
{
    tank_error_clear(err);
    const tank_config_where_t where = {.origin = origin, .program = schema->program};
    const tank_config_key_t *entry = NULL;
    const tank_config_status_t st = tank_config_lookup(schema, &where, section, key, value, &entry, err);
    if (st != TANK_CONFIG_OK) {
        return st;
    }
    return apply_value(entry, cfg, &where, value, err);
}

tank_config_status_t tank_config_set(const tank_config_schema_t *schema, void *cfg, const char *assignment,
                                     tank_error_t *err)
{
    char origin[TANK_ERROR_MESSAGE_MAX / 4];
    (void)snprintf(origin, sizeof origin, "--set %s", assignment);
    const char *eq = strchr(assignment, '=');
    char section[TANK_CONFIG_NAME_SHOWN_MAX];
    char key[TANK_CONFIG_NAME_SHOWN_MAX];
    if (eq == NULL ||
        !tank_config_split_dotted(assignment, (size_t)(eq - assignment), section, key, sizeof section)) {
        tank_error_set(err, "%s: expected SECTION.KEY=VALUE (e.g. setpoint.h2=10)", origin);
        return TANK_CONFIG_ERR_SYNTAX;
    }
    return tank_config_set_key(schema, cfg, origin, section, key, eq + 1, err);
}

const char *tank_config_format_value(const tank_config_key_t *key, const void *cfg, char *buf, size_t size)
{
    const unsigned char *field = (const unsigned char *)cfg + key->offset;
    switch (key->type) {
    case TANK_CONFIG_DOUBLE: {
        bool automatic = false;
        if (key->auto_word != NULL) {
            memcpy(&automatic, (const unsigned char *)cfg + key->auto_offset, sizeof automatic);
        }
        double v;
        memcpy(&v, field, sizeof v);
        if (automatic) {
            (void)snprintf(buf, size, "%s", key->auto_word);
        } else {
            (void)snprintf(buf, size, "%.17g", v);
        }
        break;
    }
    case TANK_CONFIG_INT: {
        int64_t v;
        memcpy(&v, field, sizeof v);
        (void)snprintf(buf, size, "%lld", (long long)v);
        break;
    }
    case TANK_CONFIG_BOOL: {
        bool v;
        memcpy(&v, field, sizeof v);
        (void)snprintf(buf, size, "%s", v ? "true" : "false");
        break;
    }
    case TANK_CONFIG_ENUM: {
        int v;
        memcpy(&v, field, sizeof v);
        const size_t n = count_names(key->names);
        (void)snprintf(buf, size, "%s", v >= 0 && (size_t)v < n ? key->names[v] : "?");
        break;
    }
    case TANK_CONFIG_STRING:
        (void)snprintf(buf, size, "%.*s", (int)(key->size - 1), (const char *)field);
        break;
    case TANK_CONFIG_DOUBLE_LIST: {
        tank_config_list_t v;
        memcpy(&v, field, sizeof v);
        buf[0] = '\0';
        for (size_t i = 0; i < v.n && i < TANK_CONFIG_LIST_MAX; i++) {
            tank_config_append(buf, size, "%s%.17g", i > 0 ? ", " : "", v.v[i]);
        }
        break;
    }
    }
    return buf;
}
