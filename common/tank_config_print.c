#include "tank_config_print.h"

#include "tank_lines.h"

#include <math.h>
#include <string.h>

#include "tank_config_internal.h"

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
    /* The file rules of tank_config and tank_lines, the same for every process. */
    if (fprintf(
            out,
            "File rules (config and events files; each refusal names the file and the line): every line "
            "starts in the first column (an indented line is refused: INI would read it as a continuation of "
            "the value before); each `[section]` and each key at most once per config file, and each key at "
            "most once per time in an events file (the last one would win unseen); at most %d characters "
            "a line and %u bytes a file; text only (a control character other than tab, CR or LF, e.g. the "
            "NUL bytes of `/dev/zero`, ends the reading with an error); numbers finite (`nan`, `inf`, "
            "`1e999` are not numbers); a directory is refused, other files that are not regular (a pipe, a "
            "device) are read within the same bounds.\n\n",
            TANK_CONFIG_LINE_MAX - 3, TANK_LINES_MAX_BYTES) < 0) {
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
        char allowed[TANK_ERROR_MESSAGE_MAX / 2];
        (void)tank_config_format_allowed(key, allowed, sizeof allowed);
        if (key->type == TANK_CONFIG_DOUBLE_LIST) {
            /* The unit ends the text ("... each 0 .. 30 cm"); a search could hit a letter of the words. */
            const size_t n = strlen(allowed);
            const size_t u = key->unit != NULL ? strlen(key->unit) : 0;
            if (u > 0 && n > u && strcmp(allowed + n - u, key->unit) == 0) {
                allowed[n - u - 1] = '\0';
            }
        } else if (key->type == TANK_CONFIG_DOUBLE || key->type == TANK_CONFIG_INT) {
            /* The unit has its own column. */
            char *unit_at = key->unit != NULL && key->unit[0] != '\0' ? strstr(allowed, key->unit) : NULL;
            if (unit_at != NULL && unit_at > allowed) {
                unit_at[-1] = '\0';
            }
        }
        const bool empty = key->default_text[0] == '\0';
        if (fprintf(out, "| `%s` | %s | %s%s%s | ", key->key, tank_config_type_name(key->type),
                    empty ? "" : "`", empty ? "(empty)" : key->default_text, empty ? "" : "`") < 0 ||
            print_cell(out, allowed) != 0 || fputs(" | ", out) < 0 ||
            print_cell(out, key->unit != NULL ? key->unit : "") != 0 ||
            fprintf(out, " | %s | ", key->runtime ? "yes" : "no") < 0 || print_cell(out, key->help) != 0 ||
            fputs(" |\n", out) < 0) {
            rc = -1;
        }
    }
    return rc;
}

/* A JSON string: quotes, backslashes and control characters escaped. */
static int print_json_string(FILE *out, const char *text)
{
    if (text == NULL) {
        return fputs("null", out) < 0 ? -1 : 0;
    }
    if (fputc('"', out) == EOF) {
        return -1;
    }
    for (const unsigned char *p = (const unsigned char *)text; *p != '\0'; p++) {
        int rc;
        if (*p == '"' || *p == '\\') {
            rc = fprintf(out, "\\%c", *p);
        } else if (*p < 0x20u) {
            rc = fprintf(out, "\\u%04x", (unsigned)*p);
        } else {
            rc = fputc(*p, out) == EOF ? -1 : 1;
        }
        if (rc < 0) {
            return -1;
        }
    }
    return fputc('"', out) == EOF ? -1 : 0;
}

/* A bound as a JSON number, or null when unbounded (JSON has no infinity). */
static int print_json_bound(FILE *out, const tank_config_key_t *key, double bound)
{
    const bool numeric = key->type == TANK_CONFIG_DOUBLE || key->type == TANK_CONFIG_INT;
    if (!numeric || !isfinite(bound)) {
        return fputs("null", out) < 0 ? -1 : 0;
    }
    return fprintf(out, "%.17g", bound) < 0 ? -1 : 0;
}

static int print_json_choices(FILE *out, const tank_config_key_t *key)
{
    if (key->type != TANK_CONFIG_ENUM) {
        return fputs("null", out) < 0 ? -1 : 0;
    }
    if (fputc('[', out) == EOF) {
        return -1;
    }
    for (size_t i = 0; key->names[i] != NULL; i++) {
        if ((i > 0 && fputs(", ", out) < 0) || print_json_string(out, key->names[i]) != 0) {
            return -1;
        }
    }
    return fputc(']', out) == EOF ? -1 : 0;
}

int tank_config_print_json(const tank_config_schema_t *schema, FILE *out)
{
    if (fputs("{\"program\": ", out) < 0 || print_json_string(out, schema->program) != 0 ||
        fputs(", \"keys\": [\n", out) < 0) {
        return -1;
    }
    for (size_t i = 0; i < schema->n_keys; i++) {
        const tank_config_key_t *key = &schema->keys[i];
        char allowed[TANK_ERROR_MESSAGE_MAX / 2];
        (void)tank_config_format_allowed(key, allowed, sizeof allowed);
        if (fputs(" {\"section\": ", out) < 0 || print_json_string(out, key->section) != 0 ||
            fputs(", \"key\": ", out) < 0 || print_json_string(out, key->key) != 0 ||
            fputs(", \"type\": ", out) < 0 || print_json_string(out, tank_config_type_name(key->type)) != 0 ||
            fputs(", \"unit\": ", out) < 0 ||
            print_json_string(out, key->unit != NULL ? key->unit : "") != 0 ||
            fputs(", \"default\": ", out) < 0 || print_json_string(out, key->default_text) != 0 ||
            fputs(", \"min\": ", out) < 0 || print_json_bound(out, key, key->min) != 0 ||
            fputs(", \"max\": ", out) < 0 || print_json_bound(out, key, key->max) != 0 ||
            fputs(", \"choices\": ", out) < 0 || print_json_choices(out, key) != 0 ||
            fputs(", \"auto_word\": ", out) < 0 ||
            print_json_string(out, key->type == TANK_CONFIG_DOUBLE ? key->auto_word : NULL) != 0 ||
            fputs(", \"allowed\": ", out) < 0 || print_json_string(out, allowed) != 0 ||
            fprintf(out, ", \"runtime\": %s, \"help\": ", key->runtime ? "true" : "false") < 0 ||
            print_json_string(out, key->help) != 0 ||
            fputs(i + 1 < schema->n_keys ? "},\n" : "}\n", out) < 0) {
            return -1;
        }
    }
    return fputs("]}\n", out) < 0 ? -1 : 0;
}

int tank_config_print_help(const tank_config_schema_t *schema, const char *format, FILE *out)
{
    int rc;
    if (format == NULL || strcmp(format, "markdown") == 0) {
        rc = tank_config_print_markdown(schema, out);
    } else if (strcmp(format, "json") == 0) {
        rc = tank_config_print_json(schema, out);
    } else {
        fprintf(stderr, "%s: --help-config=%s: unknown format; allowed: markdown, json\n", schema->program,
                format);
        return 2;
    }
    return rc == 0 && fflush(out) == 0 ? 0 : 1;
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
