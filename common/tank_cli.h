/*
 * tank_cli: the command-line pieces tank-controller and tank-plant share: --config FILE, --set
 * SECTION.KEY=VALUE and option shortcuts for one key (--iface = can.iface, ...), applied in one order, and
 * the SIGINT/SIGTERM/SIGHUP stop flag of the poll loops.
 *
 * Order of a configuration (docs/contracts.md): the key table's defaults (the process's own function),
 * then the --config file, then every --set and shortcut in command-line order, then the process's
 * cross-key checks. tank_cli_configure() does the middle two.
 *
 * Option values are kept as pointers into argv (they live as long as the process). No allocation. The
 * stop flag is the one piece of global state: a signal handler can reach nothing else.
 */
#ifndef TANK_CLI_H
#define TANK_CLI_H

#include <signal.h>
#include <stdbool.h>
#include <stddef.h>

#include "tank_config.h"
#include "tank_error.h"

typedef enum {
    TANK_CLI_OK = 0,
    TANK_CLI_ERR_TOO_MANY, /* more than TANK_CLI_MAX_OVERRIDES --set/shortcut options */
    TANK_CLI_ERR_SIGNAL,   /* sigaction failed (err->sys_errno) */
} tank_cli_status_t;

/* Most --set and shortcut options one command line may carry. */
#define TANK_CLI_MAX_OVERRIDES 128

typedef struct {
    const char *origin;  /* "--set" or the option ("--iface"), for messages */
    const char *section; /* NULL: value is a "section.key=value" assignment (--set) */
    const char *key;
    const char *value;
} tank_cli_override_t;

/* An option that stands for one key. */
typedef struct {
    int opt;            /* getopt_long's value of the option */
    const char *origin; /* "--iface" */
    const char *section;
    const char *key;
} tank_cli_shortcut_t;

typedef struct {
    const char *config_path; /* --config, NULL if none */
    tank_cli_override_t overrides[TANK_CLI_MAX_OVERRIDES];
    size_t n_overrides;
} tank_cli_t;

/* No file, no overrides. */
void tank_cli_init(tank_cli_t *self);

/* Records one --set argument. TANK_CLI_ERR_TOO_MANY (err names the option) when there are already
 * TANK_CLI_MAX_OVERRIDES. */
tank_cli_status_t tank_cli_add_set(tank_cli_t *self, const char *assignment, tank_error_t *err);

/* *is_shortcut tells whether opt is one of table[0..n); if it is, records value for its key (the status
 * says whether that worked, as for tank_cli_add_set); if not, records nothing and returns TANK_CLI_OK. */
tank_cli_status_t tank_cli_add_shortcut(tank_cli_t *self, const tank_cli_shortcut_t *table, size_t n, int opt,
                                        const char *value, bool *is_shortcut, tank_error_t *err);

/* Loads the --config file (if any) over cfg, then applies the overrides in command-line order. Stops at
 * the first error, whose message (err) names the file and line or the option, the key and what is
 * allowed. */
tank_config_status_t tank_cli_configure(const tank_cli_t *self, const tank_config_schema_t *schema, void *cfg,
                                        tank_error_t *err);

/* Installs the SIGINT/SIGTERM/SIGHUP handler that sets the stop flag (each ends the run the same way: the
 * process sends its pump-off/final frames and exits 0). TANK_CLI_ERR_SIGNAL (err has errno) if sigaction
 * fails. */
tank_cli_status_t tank_cli_catch_stop_signals(tank_error_t *err);

/* Fixed text of a status. Never NULL. */
const char *tank_cli_strerror(tank_cli_status_t status);

/* The stop flag: 0 until SIGINT, SIGTERM or SIGHUP arrives, then the (last) signal's number. */
const volatile sig_atomic_t *tank_cli_stop_flag(void);

static inline bool tank_cli_stop_requested(void)
{
    return *tank_cli_stop_flag() != 0;
}

#endif
