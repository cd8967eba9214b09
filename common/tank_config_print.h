/*
 * tank_config_print: what a process prints from its tank_config schema: the Markdown key reference
 * (--help-config, committed as docs/config-*.md and checked by cmake/check_config_doc.cmake) and the
 * effective values as an INI file (--print-config).
 */
#ifndef TANK_CONFIG_PRINT_H
#define TANK_CONFIG_PRINT_H

#include <stdio.h>

#include "tank_config.h"

/* The Markdown key reference (title, intro, one table per section). Returns 0 or -1 on a write error. */
int tank_config_print_markdown(const tank_config_schema_t *schema, FILE *out);

/* The values in cfg as an INI file that loads back to the same values. Returns 0 or -1 on a write error. */
int tank_config_print_values(const tank_config_schema_t *schema, const void *cfg, FILE *out);

#endif
