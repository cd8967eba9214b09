#include "tank_config.h"

#include <ini.h>

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Accepted spellings of booleans, true ones at even indices. */
static const char *const bool_names[] = {"true", "false", "1", "0", "yes", "no", "on", "off"};
#define N_BOOL_NAMES (sizeof bool_names / sizeof bool_names[0])

/* A section/key name as written by the user is copied into messages up to this length. */
#define NAME_SHOWN_MAX 64

static void set_error(tank_config_error_t *err, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void set_error(tank_config_error_t *err, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
}

/* Appends to buf (always NUL-terminated, silently truncated). */
static void append(char *buf, size_t size, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

static void append(char *buf, size_t size, const char *fmt, ...)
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

static const char *type_name(tank_config_type_t type)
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

const char *tank_config_format_allowed(const tank_config_key_t *key, char *buf, size_t size)
{
    buf[0] = '\0';
    const char *unit = key->unit != NULL ? key->unit : "";
    const char *sep = unit[0] != '\0' ? " " : "";
    switch (key->type) {
    case TANK_CONFIG_DOUBLE:
    case TANK_CONFIG_INT: {
        const char *what = key->type == TANK_CONFIG_INT ? "integers " : "";
        const bool lo = isfinite(key->min);
        const bool hi = isfinite(key->max);
        if (lo && hi) {
            append(buf, size, "%s%.10g .. %.10g%s%s", what, key->min, key->max, sep, unit);
        } else if (lo) {
            append(buf, size, "%s>= %.10g%s%s", what, key->min, sep, unit);
        } else if (hi) {
            append(buf, size, "%s<= %.10g%s%s", what, key->max, sep, unit);
        } else {
            append(buf, size, "%s%s", key->type == TANK_CONFIG_INT ? "any integer" : "any number", sep);
            append(buf, size, "%s", unit);
        }
        break;
    }
    case TANK_CONFIG_BOOL:
        for (size_t i = 0; i < N_BOOL_NAMES; i++) {
            append(buf, size, "%s%s", i > 0 ? ", " : "", bool_names[i]);
        }
        break;
    case TANK_CONFIG_ENUM:
        for (size_t i = 0; key->names[i] != NULL; i++) {
            append(buf, size, "%s%s", i > 0 ? ", " : "", key->names[i]);
        }
        break;
    case TANK_CONFIG_STRING:
        append(buf, size, "at most %zu characters", key->size - 1);
        break;
    }
    return buf;
}

/* Parses text for key into *out (and checks it), or fills problem with "<problem>". */
static tank_config_status_t parse_value(const tank_config_key_t *key, const char *text,
                                        tank_config_value_t *out, char *problem, size_t problem_size)
{
    switch (key->type) {
    case TANK_CONFIG_DOUBLE: {
        char *end = NULL;
        errno = 0;
        const double v = strtod(text, &end);
        if (text[0] == '\0' || isspace((unsigned char)text[0]) || *end != '\0' || !isfinite(v)) {
            (void)snprintf(problem, problem_size, "not a number");
            return TANK_CONFIG_ERR_BAD_VALUE;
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
        if (len + 1 > key->size) {
            (void)snprintf(problem, problem_size, "too long (%zu characters)", len);
            return TANK_CONFIG_ERR_BAD_VALUE;
        }
        return TANK_CONFIG_OK;
    }
    }
    (void)snprintf(problem, problem_size, "bad type in key table");
    return TANK_CONFIG_ERR_SCHEMA;
}

static void store_value(const tank_config_key_t *key, void *cfg, const tank_config_value_t *value,
                        const char *text)
{
    unsigned char *field = (unsigned char *)cfg + key->offset;
    switch (key->type) {
    case TANK_CONFIG_DOUBLE:
        memcpy(field, &value->d, sizeof value->d);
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
    }
}

/* Validates and stores one value; on error the message starts with where (e.g. "file.ini:3"). */
static tank_config_status_t apply_value(const tank_config_key_t *key, void *cfg, const char *where,
                                        const char *value, tank_config_error_t *err)
{
    tank_config_value_t v;
    char problem[96];
    const tank_config_status_t st = parse_value(key, value, &v, problem, sizeof problem);
    if (st != TANK_CONFIG_OK) {
        char allowed[TANK_CONFIG_ERROR_MAX / 2];
        set_error(err, "%s: [%s] %s = '%.*s': %s; allowed: %s", where, key->section, key->key, NAME_SHOWN_MAX,
                  value, problem, tank_config_format_allowed(key, allowed, sizeof allowed));
        return st;
    }
    store_value(key, cfg, &v, value);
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
static tank_config_status_t lookup(const tank_config_schema_t *schema, const char *where, const char *section,
                                   const char *key, const char *value, const tank_config_key_t **found,
                                   tank_config_error_t *err)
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
                fprintf(stderr, "%s: %s: warning: [%s] %s is deprecated; use [%s] %s\n", schema->program, where,
                        section, key, a->section, a->key);
                return TANK_CONFIG_OK;
            }
        }
    }
    char allowed[TANK_CONFIG_ERROR_MAX / 2] = "";
    if (!section_exists(schema, section)) {
        for (size_t i = 0; i < schema->n_keys; i++) {
            const char *s = schema->keys[i].section;
            if (i == 0 || strcmp(s, schema->keys[i - 1].section) != 0) {
                append(allowed, sizeof allowed, "%s[%s]", allowed[0] != '\0' ? ", " : "", s);
            }
        }
        if (section[0] == '\0') {
            set_error(err, "%s: %.*s = '%.*s': key outside any section; allowed: %s", where, NAME_SHOWN_MAX,
                      key, NAME_SHOWN_MAX, value, allowed);
        } else {
            set_error(err, "%s: [%.*s] %.*s = '%.*s': unknown section; allowed: %s", where, NAME_SHOWN_MAX,
                      section, NAME_SHOWN_MAX, key, NAME_SHOWN_MAX, value, allowed);
        }
        return TANK_CONFIG_ERR_UNKNOWN_SECTION;
    }
    for (size_t i = 0; i < schema->n_keys; i++) {
        if (strcmp(schema->keys[i].section, section) == 0) {
            append(allowed, sizeof allowed, "%s%s", allowed[0] != '\0' ? ", " : "", schema->keys[i].key);
        }
    }
    set_error(err, "%s: [%.*s] %.*s = '%.*s': unknown key in [%.*s]; allowed: %s", where, NAME_SHOWN_MAX,
              section, NAME_SHOWN_MAX, key, NAME_SHOWN_MAX, value, NAME_SHOWN_MAX, section, allowed);
    return TANK_CONFIG_ERR_UNKNOWN_KEY;
}

static tank_config_status_t check_key_entry(const tank_config_key_t *key, tank_config_error_t *err)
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
    }
    const bool numeric = key->type == TANK_CONFIG_DOUBLE || key->type == TANK_CONFIG_INT;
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
    }
    if (problem != NULL) {
        set_error(err, "key table: [%s] %s (%s): %s", key->section != NULL ? key->section : "?",
                  key->key != NULL ? key->key : "?", type_name(key->type), problem);
        return TANK_CONFIG_ERR_SCHEMA;
    }
    return TANK_CONFIG_OK;
}

tank_config_status_t tank_config_defaults(const tank_config_schema_t *schema, void *cfg,
                                          tank_config_error_t *err)
{
    err->msg[0] = '\0';
    for (size_t i = 0; i < schema->n_keys; i++) {
        const tank_config_key_t *key = &schema->keys[i];
        tank_config_status_t st = check_key_entry(key, err);
        if (st == TANK_CONFIG_OK) {
            st = apply_value(key, cfg, "default", key->default_text, err);
        }
        if (st != TANK_CONFIG_OK) {
            return st;
        }
    }
    for (size_t i = 0; i < schema->n_aliases; i++) {
        const tank_config_alias_t *a = &schema->aliases[i];
        if (tank_config_find(schema, a->section, a->key) == NULL) {
            set_error(err, "key table: alias [%s] %s names [%s] %s, which is not a key", a->old_section,
                      a->old_key, a->section, a->key);
            return TANK_CONFIG_ERR_SCHEMA;
        }
    }
    return TANK_CONFIG_OK;
}

/* ---- INI loading through inih ---- */

/* Where inih's lines come from, counted so that messages name the line the handler is called for. */
typedef struct {
    FILE *file;         /* or NULL for text */
    const char *text;   /* remaining text when file is NULL */
    unsigned line;      /* lines handed to inih so far = the line being parsed */
    unsigned long_line; /* first line that was too long, 0 if none */
} line_source_t;

/* Reads one line (fgets semantics) from the file or text; a line that does not fit is flagged and the
 * rest of it is skipped, so inih sees exactly one line per call and the count stays right. */
static char *read_line(char *str, int num, line_source_t *src)
{
    if (num < 2) {
        return NULL;
    }
    const size_t cap = (size_t)num - 1u;
    size_t n = 0;
    bool newline = false;
    bool eof = false;
    while (n < cap && !newline) {
        int c;
        if (src->file != NULL) {
            c = fgetc(src->file);
        } else {
            c = *src->text != '\0' ? (unsigned char)*src->text++ : EOF;
        }
        if (c == EOF) {
            eof = true;
            break;
        }
        str[n++] = (char)c;
        newline = c == '\n';
    }
    if (n == 0 && eof) {
        return NULL;
    }
    str[n] = '\0';
    src->line++;
    if (!newline && !eof) {
        /* Only a lone end of file after exactly cap characters is still a complete line. */
        int c;
        bool skipped = false;
        for (;;) {
            if (src->file != NULL) {
                c = fgetc(src->file);
            } else {
                c = *src->text != '\0' ? (unsigned char)*src->text++ : EOF;
            }
            if (c == EOF || c == '\n') {
                break;
            }
            skipped = true;
        }
        if (skipped && src->long_line == 0) {
            src->long_line = src->line;
        }
    }
    return str;
}

static char *ini_reader_cb(char *str, int num, void *stream)
{
    return read_line(str, num, (line_source_t *)stream);
}

typedef struct {
    const tank_config_schema_t *schema;
    void *cfg;
    const char *name;
    line_source_t *src;
    tank_config_error_t *err;
    tank_config_status_t status; /* first handler error */
    unsigned error_line;         /* its line, 0 if none */
} ini_ctx_t;

static int ini_handler_cb(void *user, const char *section, const char *name, const char *value)
{
    ini_ctx_t *ctx = (ini_ctx_t *)user;
    if (ctx->error_line != 0) {
        return 1; /* only the first error is reported */
    }
    char where[TANK_CONFIG_ERROR_MAX / 2];
    (void)snprintf(where, sizeof where, "%s:%u", ctx->name, ctx->src->line);
    const tank_config_key_t *key = NULL;
    tank_config_status_t st = lookup(ctx->schema, where, section, name, value, &key, ctx->err);
    if (st == TANK_CONFIG_OK) {
        st = apply_value(key, ctx->cfg, where, value, ctx->err);
    }
    if (st != TANK_CONFIG_OK) {
        ctx->status = st;
        ctx->error_line = ctx->src->line;
        return 0;
    }
    return 1;
}

static tank_config_status_t load_source(const tank_config_schema_t *schema, void *cfg, const char *name,
                                        line_source_t *src, tank_config_error_t *err)
{
    ini_ctx_t ctx = {.schema = schema, .cfg = cfg, .name = name, .src = src, .err = err};
    err->msg[0] = '\0';
    const int rc = ini_parse_stream(ini_reader_cb, src, ini_handler_cb, &ctx);
    /* Report whichever problem comes first in the file: a too-long line, a syntax error (inih's own line
     * number when our handler had no error there) or a value error. */
    unsigned first = ctx.error_line;
    tank_config_status_t st = ctx.status;
    if (rc > 0 && (first == 0 || (unsigned)rc < first)) {
        first = (unsigned)rc;
        st = TANK_CONFIG_ERR_SYNTAX;
        set_error(err, "%s:%d: syntax error; allowed: '[section]', 'key = value', '; comment' or '# comment'",
                  name, rc);
    }
    if (src->long_line != 0 && (first == 0 || src->long_line <= first)) {
        st = TANK_CONFIG_ERR_LINE_TOO_LONG;
        set_error(err, "%s:%u: line too long; allowed: at most %d characters", name, src->long_line,
                  TANK_CONFIG_LINE_MAX - 3);
    }
    if (rc < 0 && st == TANK_CONFIG_OK) {
        st = TANK_CONFIG_ERR_OPEN;
        set_error(err, "%s: cannot read (inih error %d)", name, rc);
    }
    return st;
}

tank_config_status_t tank_config_load_file(const tank_config_schema_t *schema, void *cfg, const char *path,
                                           tank_config_error_t *err)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        set_error(err, "%s: cannot open: %s", path, strerror(errno));
        return TANK_CONFIG_ERR_OPEN;
    }
    line_source_t src = {.file = f};
    const tank_config_status_t st = load_source(schema, cfg, path, &src, err);
    if (fclose(f) != 0 && st == TANK_CONFIG_OK) {
        set_error(err, "%s: cannot close: %s", path, strerror(errno));
        return TANK_CONFIG_ERR_OPEN;
    }
    return st;
}

tank_config_status_t tank_config_load_string(const tank_config_schema_t *schema, void *cfg, const char *name,
                                             const char *text, tank_config_error_t *err)
{
    line_source_t src = {.text = text};
    return load_source(schema, cfg, name, &src, err);
}

/* Splits "section.key" (at the last dot, so sections may not contain dots but keys may not either) into
 * the two buffers. Returns false if there is no dot or a part is empty or too long. */
static bool split_dotted(const char *dotted, size_t len, char *section, char *key, size_t size)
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
                                         tank_config_error_t *err)
{
    err->msg[0] = '\0';
    const tank_config_key_t *entry = NULL;
    const tank_config_status_t st = lookup(schema, origin, section, key, value, &entry, err);
    if (st != TANK_CONFIG_OK) {
        return st;
    }
    return apply_value(entry, cfg, origin, value, err);
}

tank_config_status_t tank_config_set(const tank_config_schema_t *schema, void *cfg, const char *assignment,
                                     tank_config_error_t *err)
{
    char origin[TANK_CONFIG_ERROR_MAX / 4];
    (void)snprintf(origin, sizeof origin, "--set %s", assignment);
    const char *eq = strchr(assignment, '=');
    char section[NAME_SHOWN_MAX];
    char key[NAME_SHOWN_MAX];
    if (eq == NULL || !split_dotted(assignment, (size_t)(eq - assignment), section, key, sizeof section)) {
        set_error(err, "%s: expected SECTION.KEY=VALUE (e.g. setpoint.h2=10)", origin);
        return TANK_CONFIG_ERR_SYNTAX;
    }
    return tank_config_set_key(schema, cfg, origin, section, key, eq + 1, err);
}

const char *tank_config_format_value(const tank_config_key_t *key, const void *cfg, char *buf, size_t size)
{
    const unsigned char *field = (const unsigned char *)cfg + key->offset;
    switch (key->type) {
    case TANK_CONFIG_DOUBLE: {
        double v;
        memcpy(&v, field, sizeof v);
        (void)snprintf(buf, size, "%.17g", v);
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
    }
    return buf;
}

/* Markdown table cells must not contain a bare '|'. */
static int print_cell(FILE *out, const char *text)
{
    for (const char *p = text; *p != '\0'; p++) {
        if (*p == '|' ? fputs("\\|", out) < 0 : fputc(*p, out) == EOF) {
            return -1;
        }
    }
    return 0;
}

int tank_config_print_markdown(const tank_config_schema_t *schema, FILE *out)
{
    int rc = 0;
    if (fprintf(out, "# %s configuration keys\n\n", schema->program) < 0) {
        return -1;
    }
    if (schema->intro != NULL && schema->intro[0] != '\0' && fprintf(out, "%s\n\n", schema->intro) < 0) {
        return -1;
    }
    for (size_t i = 0; i < schema->n_keys && rc == 0; i++) {
        const tank_config_key_t *key = &schema->keys[i];
        if (i == 0 || strcmp(key->section, schema->keys[i - 1].section) != 0) {
            if (fprintf(out,
                        "%s## [%s]\n\n| Key | Type | Default | Allowed | Unit | Run-time | Description |\n"
                        "|---|---|---|---|---|---|---|\n",
                        i > 0 ? "\n" : "", key->section) < 0) {
                return -1;
            }
        }
        char allowed[TANK_CONFIG_ERROR_MAX / 2];
        (void)tank_config_format_allowed(key, allowed, sizeof allowed);
        if (key->type == TANK_CONFIG_DOUBLE || key->type == TANK_CONFIG_INT) {
            /* The unit has its own column. */
            char *unit_at = key->unit != NULL && key->unit[0] != '\0' ? strstr(allowed, key->unit) : NULL;
            if (unit_at != NULL && unit_at > allowed) {
                unit_at[-1] = '\0';
            }
        }
        const bool empty = key->default_text[0] == '\0';
        if (fprintf(out, "| `%s` | %s | %s%s%s | ", key->key, type_name(key->type), empty ? "" : "`",
                    empty ? "(empty)" : key->default_text, empty ? "" : "`") < 0 ||
            print_cell(out, allowed) != 0 || fputs(" | ", out) < 0 ||
            print_cell(out, key->unit != NULL ? key->unit : "") != 0 ||
            fprintf(out, " | %s | ", key->runtime ? "yes" : "no") < 0 || print_cell(out, key->help) != 0 ||
            fputs(" |\n", out) < 0) {
            rc = -1;
        }
    }
    return rc;
}

int tank_config_print_values(const tank_config_schema_t *schema, const void *cfg, FILE *out)
{
    for (size_t i = 0; i < schema->n_keys; i++) {
        const tank_config_key_t *key = &schema->keys[i];
        if (i == 0 || strcmp(key->section, schema->keys[i - 1].section) != 0) {
            if (fprintf(out, "%s[%s]\n", i > 0 ? "\n" : "", key->section) < 0) {
                return -1;
            }
        }
        char value[TANK_CONFIG_LINE_MAX];
        if (fprintf(out, "%s = %s\n", key->key, tank_config_format_value(key, cfg, value, sizeof value)) <
            0) {
            return -1;
        }
    }
    return 0;
}

/* ---- Events ---- */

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
            append(buf, size, "%s%s.%s", buf[0] != '\0' ? ", " : "", schema->keys[i].section,
                   schema->keys[i].key);
        }
    }
}

static tank_config_status_t parse_event_line(tank_config_events_t *self, const tank_config_schema_t *schema,
                                             const char *name, unsigned line_no, char *line,
                                             tank_config_error_t *err)
{
    char where[TANK_CONFIG_ERROR_MAX / 4];
    (void)snprintf(where, sizeof where, "%s:%u", name, line_no);
    char *p = line;
    char *t_text = next_token(&p);
    if (t_text == NULL) {
        return TANK_CONFIG_OK; /* blank or comment line */
    }
    char *key_text = next_token(&p);
    char *value = key_text != NULL ? next_token(&p) : NULL;
    char *extra = value != NULL ? next_token(&p) : NULL;
    if (value == NULL || extra != NULL) {
        set_error(err,
                  "%s: expected 'T_S SECTION.KEY VALUE' (e.g. '10.0 setpoint.h2 10'); allowed: three fields "
                  "and a '#' comment",
                  where);
        return TANK_CONFIG_ERR_EVENT_SYNTAX;
    }
    char *end = NULL;
    const double t_s = strtod(t_text, &end);
    if (*end != '\0' || !isfinite(t_s) || t_s < 0.0 || t_s > 1e9) {
        set_error(err, "%s: time '%.*s': not a time; allowed: seconds 0 .. 1e9", where, NAME_SHOWN_MAX,
                  t_text);
        return TANK_CONFIG_ERR_EVENT_SYNTAX;
    }
    const uint64_t t_us = (uint64_t)llround(t_s * 1e6);
    if (self->count > 0 && t_us < self->items[self->count - 1].t_us) {
        set_error(err, "%s: time %.*s s is before the previous event's %.6g s; allowed: non-decreasing times",
                  where, NAME_SHOWN_MAX, t_text, (double)self->items[self->count - 1].t_us * 1e-6);
        return TANK_CONFIG_ERR_EVENT_ORDER;
    }
    char section[NAME_SHOWN_MAX];
    char key_name[NAME_SHOWN_MAX];
    if (!split_dotted(key_text, strlen(key_text), section, key_name, sizeof section)) {
        set_error(err, "%s: key '%.*s': expected SECTION.KEY (e.g. setpoint.h2)", where, NAME_SHOWN_MAX,
                  key_text);
        return TANK_CONFIG_ERR_EVENT_SYNTAX;
    }
    const tank_config_key_t *key = NULL;
    tank_config_status_t st = lookup(schema, where, section, key_name, value, &key, err);
    if (st != TANK_CONFIG_OK) {
        return st;
    }
    if (!key->runtime) {
        char allowed[TANK_CONFIG_ERROR_MAX / 2];
        runtime_keys(schema, allowed, sizeof allowed);
        set_error(err, "%s: [%s] %s = '%.*s': not a run-time key; allowed: %s", where, key->section, key->key,
                  NAME_SHOWN_MAX, value, allowed);
        return TANK_CONFIG_ERR_NOT_RUNTIME;
    }
    if (self->count >= self->capacity) {
        set_error(err, "%s: too many events; allowed: at most %zu", where, self->capacity);
        return TANK_CONFIG_ERR_EVENTS_FULL;
    }
    if (strlen(value) >= TANK_CONFIG_VALUE_MAX) {
        set_error(err, "%s: [%s] %s = '%.*s...': too long; allowed: at most %d characters in an events file",
                  where, key->section, key->key, NAME_SHOWN_MAX, value, TANK_CONFIG_VALUE_MAX - 1);
        return TANK_CONFIG_ERR_BAD_VALUE;
    }
    tank_config_event_t *ev = &self->items[self->count];
    char problem[96];
    st = parse_value(key, value, &ev->value, problem, sizeof problem);
    if (st != TANK_CONFIG_OK) {
        char allowed[TANK_CONFIG_ERROR_MAX / 2];
        set_error(err, "%s: [%s] %s = '%.*s': %s; allowed: %s", where, key->section, key->key, NAME_SHOWN_MAX,
                  value, problem, tank_config_format_allowed(key, allowed, sizeof allowed));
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
                                        const char *name, line_source_t *src, tank_config_error_t *err)
{
    err->msg[0] = '\0';
    char line[TANK_CONFIG_LINE_MAX];
    while (read_line(line, (int)sizeof line, src) != NULL) {
        if (src->long_line != 0) {
            set_error(err, "%s:%u: line too long; allowed: at most %d characters", name, src->long_line,
                      TANK_CONFIG_LINE_MAX - 3);
            return TANK_CONFIG_ERR_LINE_TOO_LONG;
        }
        const tank_config_status_t st = parse_event_line(self, schema, name, src->line, line, err);
        if (st != TANK_CONFIG_OK) {
            return st;
        }
    }
    if (src->file != NULL && ferror(src->file)) {
        set_error(err, "%s: read error", name);
        return TANK_CONFIG_ERR_OPEN;
    }
    return TANK_CONFIG_OK;
}

tank_config_status_t tank_config_events_load_file(tank_config_events_t *self,
                                                  const tank_config_schema_t *schema, const char *path,
                                                  tank_config_error_t *err)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        set_error(err, "%s: cannot open: %s", path, strerror(errno));
        return TANK_CONFIG_ERR_OPEN;
    }
    line_source_t src = {.file = f};
    const tank_config_status_t st = load_events(self, schema, path, &src, err);
    (void)fclose(f); /* read-only: a close error cannot lose data */
    return st;
}

tank_config_status_t tank_config_events_load_string(tank_config_events_t *self,
                                                    const tank_config_schema_t *schema, const char *name,
                                                    const char *text, tank_config_error_t *err)
{
    line_source_t src = {.text = text};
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
    store_value(event->key, cfg, &event->value, event->text);
}
