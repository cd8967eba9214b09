#include "tank_cli.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

/* Written only by the signal handler (and read by the poll loops): the one global of the process support
 * library, because a handler can reach nothing else. */
static volatile sig_atomic_t tank_cli_stop;

static void tank_cli_on_signal(int signo)
{
    tank_cli_stop = signo;
}

void tank_cli_init(tank_cli_t *self)
{
    memset(self, 0, sizeof *self);
}

static tank_cli_status_t tank_cli_add(tank_cli_t *self, tank_cli_override_t ov, tank_error_t *err)
{
    if (self->n_overrides >= TANK_CLI_MAX_OVERRIDES) {
        tank_error_set(err, "%s %s: more than %d --set/option overrides", ov.origin, ov.value,
                       TANK_CLI_MAX_OVERRIDES);
        return TANK_CLI_ERR_TOO_MANY;
    }
    self->overrides[self->n_overrides++] = ov;
    return TANK_CLI_OK;
}

tank_cli_status_t tank_cli_add_set(tank_cli_t *self, const char *assignment, tank_error_t *err)
{
    return tank_cli_add(self, (tank_cli_override_t){"--set", NULL, NULL, assignment}, err);
}

tank_cli_status_t tank_cli_add_shortcut(tank_cli_t *self, const tank_cli_shortcut_t *table, size_t n, int opt,
                                        const char *value, bool *is_shortcut, tank_error_t *err)
{
    for (size_t i = 0; i < n; i++) {
        if (table[i].opt == opt) {
            *is_shortcut = true;
            const tank_cli_override_t ov = {table[i].origin, table[i].section, table[i].key, value};
            return tank_cli_add(self, ov, err);
        }
    }
    *is_shortcut = false;
    return TANK_CLI_OK;
}

tank_config_status_t tank_cli_configure(const tank_cli_t *self, const tank_config_schema_t *schema, void *cfg,
                                        tank_error_t *err)
{
    if (self->config_path != NULL) {
        const tank_config_status_t st = tank_config_load_file(schema, cfg, self->config_path, err);
        if (st != TANK_CONFIG_OK) {
            return st;
        }
    }
    for (size_t i = 0; i < self->n_overrides; i++) {
        const tank_cli_override_t *o = &self->overrides[i];
        const tank_config_status_t st =
            o->section == NULL
                ? tank_config_set(schema, cfg, o->value, err)
                : tank_config_set_key(schema, cfg, o->origin, o->section, o->key, o->value, err);
        if (st != TANK_CONFIG_OK) {
            return st;
        }
    }
    return TANK_CONFIG_OK;
}

tank_cli_status_t tank_cli_catch_stop_signals(tank_error_t *err)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = tank_cli_on_signal;
    (void)sigemptyset(&sa.sa_mask);
    /* SIGHUP too: a closed terminal or ssh session must end in pump-off, not in a killed process. */
    if (sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0 ||
        sigaction(SIGHUP, &sa, NULL) != 0) {
        tank_error_set_errno(err, errno, "sigaction(SIGINT/SIGTERM/SIGHUP)");
        return TANK_CLI_ERR_SIGNAL;
    }
    return TANK_CLI_OK;
}

const char *tank_cli_strerror(tank_cli_status_t status)
{
    switch (status) {
    case TANK_CLI_OK:
        return "ok";
    case TANK_CLI_ERR_TOO_MANY:
        return "too many --set/option overrides";
    case TANK_CLI_ERR_SIGNAL:
        return "cannot install the stop-signal handler";
    }
    return "unknown tank_cli status";
}

const volatile sig_atomic_t *tank_cli_stop_flag(void)
{
    return &tank_cli_stop;
}
