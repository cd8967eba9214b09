#include "tank_config_print.h"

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
