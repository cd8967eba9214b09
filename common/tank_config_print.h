/*
 * tank_config_print: what a process prints from its tank_config schema: the Markdown key reference
 * (--help-config, committed as docs/config-*.md and checked by cmake/check_config_doc.cmake), the same
 * reference as JSON for tools (--help-config=json, read by scripts/hiltools/config_doc.py) and the
 * effective values as an INI file (--print-config).
 */
#ifndef TANK_CONFIG_PRINT_H
#define TANK_CONFIG_PRINT_H

#include <stdio.h>

#include "tank_config.h"

/* The Markdown key reference (title, intro, one table per section). Returns 0 or -1 on a write error. */
int tank_config_print_markdown(const tank_config_schema_t *schema, FILE *out);

/* The key reference as one JSON object (UTF-8, one key per line):
 *   {"program": "tank-plant", "keys": [
 *    {"section": "model", "key": "rim1", "type": "double", "unit": "cm", "default": "30", "min": 1,
 *     "max": 200, "choices": null, "auto_word": null, "allowed": "1 .. 200 cm", "runtime": false,
 *     "help": "..."}, ...]}
 * min/max are numbers for double and int keys (null when unbounded or for other types); choices is the
 * list of names of an enum key (null otherwise); default is the text a file would hold; allowed is what
 * error messages say. Returns 0 or -1 on a write error. */
int tank_config_print_json(const tank_config_schema_t *schema, FILE *out);

/* --help-config[=FORMAT] of a process: format NULL or "markdown" prints the Markdown reference, "json"
 * the JSON one. Returns 0, 1 on a write error, 2 (after "PROGRAM: --help-config=X: unknown format; allowed:
 * markdown, json" on stderr) for another format: the exit status of the process. */
int tank_config_print_help(const tank_config_schema_t *schema, const char *format, FILE *out);

/* The values in cfg as an INI file that loads back to the same values. Returns 0 or -1 on a write error. */
int tank_config_print_values(const tank_config_schema_t *schema, const void *cfg, FILE *out);

#endif
