/* CMocka tests of tank_cli: file then overrides in command-line order, shortcuts, a full override store,
 * the stop flag. */
#include "tank_cli.h"

#include "../test_util.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef struct {
    double a;
    double b;
} cfg_t;

static const tank_config_key_t keys[] = {
    {.section = "s",
     .key = "a",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 100,
     .unit = "",
     .default_text = "1",
     .help = "a",
     TANK_CONFIG_FIELD(cfg_t, a)},
    {.section = "s",
     .key = "b",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 100,
     .unit = "",
     .default_text = "2",
     .help = "b",
     TANK_CONFIG_FIELD(cfg_t, b)},
};
static const tank_config_schema_t schema = {.program = "t", .intro = "", .keys = keys, .n_keys = 2};

enum { OPT_A = 300, OPT_OTHER };
static const tank_cli_shortcut_t shortcuts[] = {{OPT_A, "--a", "s", "a"}};

static void test_order_and_errors(void **state)
{
    (void)state;
    char path[] = "/tmp/test_tank_cli_XXXXXX";
    const int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    assert_non_null(f);
    fputs("[s]\na = 10\nb = 20\n", f);
    assert_int_equal(fclose(f), 0);

    static tank_cli_t cli;
    tank_cli_init(&cli);
    cli.config_path = path;
    tank_error_t err;
    bool is_shortcut = false;
    assert_int_equal(tank_cli_add_set(&cli, "s.a=30", &err), TANK_CLI_OK);
    assert_int_equal(tank_cli_add_shortcut(&cli, shortcuts, 1, OPT_A, "40", &is_shortcut, &err), TANK_CLI_OK);
    assert_true(is_shortcut);
    assert_int_equal(tank_cli_add_shortcut(&cli, shortcuts, 1, OPT_OTHER, "1", &is_shortcut, &err),
                     TANK_CLI_OK);
    assert_false(is_shortcut);
    assert_int_equal(cli.n_overrides, 2);
    cfg_t cfg;
    assert_int_equal(tank_config_defaults(&schema, &cfg, &err), TANK_CONFIG_OK);
    assert_int_equal(tank_cli_configure(&cli, &schema, &cfg, &err), TANK_CONFIG_OK);
    /* The shortcut came last on the command line: it wins over --set, which wins over the file. */
    assert_double_near(cfg.a, 40.0, 0.0);
    assert_double_near(cfg.b, 20.0, 0.0);

    assert_int_equal(tank_cli_add_shortcut(&cli, shortcuts, 1, OPT_A, "400", &is_shortcut, &err),
                     TANK_CLI_OK);
    assert_int_equal(tank_cli_configure(&cli, &schema, &cfg, &err), TANK_CONFIG_ERR_RANGE);
    assert_non_null(strstr(err.message, "--a: [s] a = '400': out of range"));
    assert_string_equal(err.file, "");
    (void)unlink(path);
    assert_int_equal(tank_cli_configure(&cli, &schema, &cfg, &err), TANK_CONFIG_ERR_OPEN);
    assert_string_equal(err.file, path);
    assert_int_equal(err.sys_errno, ENOENT);
}

static void test_full(void **state)
{
    (void)state;
    static tank_cli_t cli;
    tank_cli_init(&cli);
    tank_error_t err;
    for (unsigned i = 0; i < TANK_CLI_MAX_OVERRIDES; i++) {
        assert_int_equal(tank_cli_add_set(&cli, "s.a=1", &err), TANK_CLI_OK);
    }
    assert_int_equal(tank_cli_add_set(&cli, "s.a=2", &err), TANK_CLI_ERR_TOO_MANY);
    assert_non_null(strstr(err.message, "more than 128 --set/option overrides"));
    bool is_shortcut = false;
    assert_int_equal(tank_cli_add_shortcut(&cli, shortcuts, 1, OPT_A, "3", &is_shortcut, &err),
                     TANK_CLI_ERR_TOO_MANY);
    assert_true(is_shortcut);
    assert_int_equal(cli.n_overrides, TANK_CLI_MAX_OVERRIDES);
}

static void test_stop_flag(void **state)
{
    (void)state;
    tank_error_t err;
    assert_int_equal(tank_cli_catch_stop_signals(&err), TANK_CLI_OK);
    assert_string_equal(tank_cli_strerror(TANK_CLI_ERR_TOO_MANY), "too many --set/option overrides");
    assert_false(tank_cli_stop_requested());
    assert_int_equal(raise(SIGTERM), 0);
    assert_true(tank_cli_stop_requested());
    assert_int_equal(*tank_cli_stop_flag(), SIGTERM);
    /* SIGHUP (the terminal or the ssh session went away) stops the same way: pump-off, clean exit. Before
     * issue 11 it was not caught and killed the process without pump-off (this test died with it). */
    assert_int_equal(raise(SIGHUP), 0);
    assert_int_equal(*tank_cli_stop_flag(), SIGHUP);
    assert_int_equal(raise(SIGINT), 0);
    assert_int_equal(*tank_cli_stop_flag(), SIGINT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_order_and_errors),
        cmocka_unit_test(test_full),
        cmocka_unit_test(test_stop_flag),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
