/* CMocka tests of tank_config: defaults, INI files, every kind of error with its exact message, --set,
 * the Markdown reference and events files. */
#include "tank_config.h"
#include "tank_config_events.h"
#include "tank_config_print.h"
#include "tank_lines.h"

#include "../test_util.h"

#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The error as the user sees it ("file:line: message"); one buffer per call site is enough for a test. */
static const char *err_text(const tank_error_t *err)
{
    static char buf[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
    return tank_error_format(err, buf, sizeof buf);
}

typedef struct {
    double h2_cm;
    double kp;
    int64_t count;
    bool reset;
    int algorithm;
    char iface[16];
} test_cfg_t;

static const char *const algorithm_names[] = {"pid", "fuzzy", NULL};

static const tank_config_key_t test_keys[] = {
    {.section = "setpoint",
     .key = "h2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.5,
     .max = 20.0,
     .unit = "cm",
     .default_text = "9",
     .runtime = true,
     .help = "H2 setpoint",
     TANK_CONFIG_FIELD(test_cfg_t, h2_cm)},
    {.section = "pid",
     .key = "kp",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = HUGE_VAL,
     .unit = "cm^3/s per cm",
     .default_text = "83.5",
     .help = "proportional | gain",
     TANK_CONFIG_FIELD(test_cfg_t, kp)},
    {.section = "pid",
     .key = "count",
     .type = TANK_CONFIG_INT,
     .min = 1,
     .max = 100,
     .unit = "",
     .default_text = "3",
     .help = "a count",
     TANK_CONFIG_FIELD(test_cfg_t, count)},
    {.section = "supervisor",
     .key = "reset",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "false",
     .runtime = true,
     .help = "leave SAFE",
     TANK_CONFIG_FIELD(test_cfg_t, reset)},
    {.section = "control",
     .key = "algorithm",
     .type = TANK_CONFIG_ENUM,
     .names = algorithm_names,
     .unit = "",
     .default_text = "pid",
     .runtime = true,
     .help = "algorithm",
     TANK_CONFIG_FIELD(test_cfg_t, algorithm)},
    {.section = "bus",
     .key = "iface",
     .type = TANK_CONFIG_STRING,
     .unit = "",
     .default_text = "vcan0",
     .help = "CAN interface",
     TANK_CONFIG_FIELD(test_cfg_t, iface)},
};

static const tank_config_schema_t schema = {
    .program = "test-prog",
    .intro = "Test keys.",
    .keys = test_keys,
    .n_keys = sizeof test_keys / sizeof test_keys[0],
};

static test_cfg_t defaults(void)
{
    test_cfg_t cfg;
    memset(&cfg, 0xA5, sizeof cfg);
    tank_error_t err;
    assert_int_equal(tank_config_defaults(&schema, &cfg, &err), TANK_CONFIG_OK);
    assert_string_equal(err_text(&err), "");
    return cfg;
}

static void test_defaults(void **state)
{
    (void)state;
    const test_cfg_t cfg = defaults();
    assert_double_near(cfg.h2_cm, 9.0, 0.0);
    assert_double_near(cfg.kp, 83.5, 0.0);
    assert_int_equal(cfg.count, 3);
    assert_false(cfg.reset);
    assert_int_equal(cfg.algorithm, 0);
    assert_string_equal(cfg.iface, "vcan0");
}

static void test_good_file(void **state)
{
    (void)state;
    test_cfg_t cfg = defaults();
    tank_error_t err;
    const char *text = "# comment\n"
                       "; another\n"
                       "[setpoint]\n"
                       "h2 = 10.5 ; inline comment\n"
                       "\n"
                       "[pid]\n"
                       "kp=1e2\n"
                       "count = 100\n"
                       "[supervisor]\n"
                       "reset = YES\n"
                       "[control]\n"
                       "algorithm = fuzzy\n"
                       "[bus]\n"
                       "iface = can1\n";
    assert_int_equal(tank_config_load_string(&schema, &cfg, "t.ini", text, &err), TANK_CONFIG_OK);
    assert_string_equal(err_text(&err), "");
    assert_double_near(cfg.h2_cm, 10.5, 0.0);
    assert_double_near(cfg.kp, 100.0, 0.0);
    assert_int_equal(cfg.count, 100);
    assert_true(cfg.reset);
    assert_int_equal(cfg.algorithm, 1);
    assert_string_equal(cfg.iface, "can1");
}

static void test_file_on_disk_and_missing(void **state)
{
    (void)state;
    char path[] = "/tmp/test_tank_config_XXXXXX";
    const int fd = mkstemp(path);
    assert_true(fd >= 0);
    const char text[] = "[setpoint]\nh2 = 4\n[pid]\ncount = 0\n";
    assert_int_equal(write(fd, text, sizeof text - 1), (ssize_t)(sizeof text - 1));
    assert_int_equal(close(fd), 0);
    test_cfg_t cfg = defaults();
    tank_error_t err;
    assert_int_equal(tank_config_load_file(&schema, &cfg, path, &err), TANK_CONFIG_ERR_RANGE);
    char expected[256];
    (void)snprintf(expected, sizeof expected,
                   "%s:4: [pid] count = '0': out of range; allowed: integers 1 .. 100", path);
    assert_string_equal(err_text(&err), expected);
    assert_string_equal(err.file, path);
    assert_int_equal(err.line, 4);
    assert_string_equal(err.message, "[pid] count = '0': out of range; allowed: integers 1 .. 100");
    assert_double_near(cfg.h2_cm, 4.0, 0.0);
    assert_int_equal(unlink(path), 0);
    assert_int_equal(tank_config_load_file(&schema, &cfg, path, &err), TANK_CONFIG_ERR_OPEN);
    (void)snprintf(expected, sizeof expected, "%s: cannot open: No such file or directory", path);
    assert_string_equal(err_text(&err), expected);
    assert_int_equal(err.line, 0);
    assert_int_equal(err.sys_errno, ENOENT);
}

typedef struct {
    const char *text;
    tank_config_status_t status;
    const char *msg;
} error_case_t;

static void test_file_errors(void **state)
{
    (void)state;
    static const error_case_t cases[] = {
        {"[setpoint]\nh2 = 30\n", TANK_CONFIG_ERR_RANGE,
         "c.ini:2: [setpoint] h2 = '30': out of range; allowed: 0.5 .. 20 cm"},
        {"[setpoint]\nh2 = 0.49\n", TANK_CONFIG_ERR_RANGE,
         "c.ini:2: [setpoint] h2 = '0.49': out of range; allowed: 0.5 .. 20 cm"},
        {"[setpoint]\n\nh2 = ten\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:3: [setpoint] h2 = 'ten': not a number; allowed: 0.5 .. 20 cm"},
        {"[setpoint]\nh2 = 10cm\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [setpoint] h2 = '10cm': not a number; allowed: 0.5 .. 20 cm"},
        {"[setpoint]\nh2 =\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [setpoint] h2 = '': not a number; allowed: 0.5 .. 20 cm"},
        {"[setpoint]\nh2 = nan\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [setpoint] h2 = 'nan': not a number; allowed: 0.5 .. 20 cm"},
        {"[pid]\nkp = -1\n", TANK_CONFIG_ERR_RANGE,
         "c.ini:2: [pid] kp = '-1': out of range; allowed: >= 0 cm^3/s per cm"},
        {"[pid]\ncount = 2.5\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [pid] count = '2.5': not an integer; allowed: integers 1 .. 100"},
        {"[pid]\ncount = 99999999999999999999\n", TANK_CONFIG_ERR_RANGE,
         "c.ini:2: [pid] count = '99999999999999999999': out of range; allowed: integers 1 .. 100"},
        {"[supervisor]\nreset = maybe\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [supervisor] reset = 'maybe': not a boolean; allowed: true, false, 1, 0, yes, no, on, "
         "off"},
        {"[control]\nalgorithm = PID\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [control] algorithm = 'PID': unknown name; allowed: pid, fuzzy"},
        {"[bus]\niface = 0123456789abcdef\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [bus] iface = '0123456789abcdef': too long (16 characters); allowed: at most 15 "
         "characters"},
        {"[setpont]\nh2 = 10\n", TANK_CONFIG_ERR_UNKNOWN_SECTION,
         "c.ini:2: [setpont] h2 = '10': unknown section; allowed: [setpoint], [pid], [supervisor], "
         "[control], "
         "[bus]"},
        {"h2 = 10\n", TANK_CONFIG_ERR_UNKNOWN_SECTION,
         "c.ini:1: h2 = '10': key outside any section; allowed: [setpoint], [pid], [supervisor], [control], "
         "[bus]"},
        {"[pid]\nki = 10\n", TANK_CONFIG_ERR_UNKNOWN_KEY,
         "c.ini:2: [pid] ki = '10': unknown key in [pid]; allowed: kp, count"},
        {"[pid]\nkp 10\n", TANK_CONFIG_ERR_SYNTAX,
         "c.ini:2: syntax error; allowed: '[section]', 'key = value', '; comment' or '# comment'"},
        {"[pid\nkp = 10\n", TANK_CONFIG_ERR_SYNTAX,
         "c.ini:1: syntax error; allowed: '[section]', 'key = value', '; comment' or '# comment'"},
        /* The first problem in the file is reported, whichever kind it is. */
        {"[pid]\nki = 1\nkp 10\n", TANK_CONFIG_ERR_UNKNOWN_KEY,
         "c.ini:2: [pid] ki = '1': unknown key in [pid]; allowed: kp, count"},
        {"[pid]\nkp 10\nki = 1\n", TANK_CONFIG_ERR_SYNTAX,
         "c.ini:2: syntax error; allowed: '[section]', 'key = value', '; comment' or '# comment'"},
        /* inih reads an indented line as a continuation: "  70" after "kp = 60" would give kp = 70. */
        {"[pid]\nkp = 60\n  70\n", TANK_CONFIG_ERR_SYNTAX,
         "c.ini:3: indented line (inih would read it as a continuation of the value before); allowed: "
         "'[section]', 'key = value' or a comment, starting in the first column"},
        {"[pid]\n\tkp = 60\n", TANK_CONFIG_ERR_SYNTAX,
         "c.ini:2: indented line (inih would read it as a continuation of the value before); allowed: "
         "'[section]', 'key = value' or a comment, starting in the first column"},
        /* Repeats: the last one would win unseen. */
        {"[pid]\nkp = 60\ncount = 2\nkp = 70\n", TANK_CONFIG_ERR_SYNTAX,
         "c.ini:4: [pid] kp = '70': given twice (first at line 2); allowed: each key once per file"},
        {"[pid]\nkp = 60\n[setpoint]\nh2 = 5\n[pid]\ncount = 3\n", TANK_CONFIG_ERR_SYNTAX,
         "c.ini:5: [pid] given twice (first at line 1); allowed: each section once per file"},
        {"[setpoint]\nh2 = inf\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [setpoint] h2 = 'inf': not a number; allowed: 0.5 .. 20 cm"},
        {"[pid]\nkp = -nan\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [pid] kp = '-nan': not a number; allowed: >= 0 cm^3/s per cm"},
        /* fuzz_config_ini: "iface =;x" gave ";x", printed "iface = ;x", which reads back as "". */
        {"[bus]\niface =;x\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [bus] iface = ';x': INI would read it back otherwise (a leading ';', a blank before ';', "
         "outer blanks); allowed: at most 15 characters"},
        {"[pid]\nkp = 1e999\n", TANK_CONFIG_ERR_BAD_VALUE,
         "c.ini:2: [pid] kp = '1e999': not a number; allowed: >= 0 cm^3/s per cm"},
        {"[pid]\nkp = 6\x1b[0m\n", TANK_CONFIG_ERR_OPEN,
         "c.ini:2: control character 0x1b (not a text file); allowed: text, tabs and line ends"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        test_cfg_t cfg = defaults();
        tank_error_t err;
        const tank_config_status_t st = tank_config_load_string(&schema, &cfg, "c.ini", cases[i].text, &err);
        if (st != cases[i].status || strcmp(err_text(&err), cases[i].msg) != 0 ||
            strcmp(err.file, "c.ini") != 0) {
            fail_msg("case %zu: status %d (want %d), message\n  '%s'\nwant\n  '%s'", i, (int)st,
                     (int)cases[i].status, err_text(&err), cases[i].msg);
        }
    }
}

static void test_long_line(void **state)
{
    (void)state;
    char text[600];
    (void)snprintf(text, sizeof text, "[bus]\n# %0300d\niface = x\n", 7);
    test_cfg_t cfg = defaults();
    tank_error_t err;
    assert_int_equal(tank_config_load_string(&schema, &cfg, "l.ini", text, &err),
                     TANK_CONFIG_ERR_LINE_TOO_LONG);
    assert_string_equal(err_text(&err), "l.ini:2: line too long; allowed: at most 197 characters");
    assert_string_equal(err.file, "l.ini");
    assert_int_equal(err.line, 2);
}

/* A file with its path on disk; returns the path in path (a mkstemp template). */
static void write_temp(char *path, const char *text, size_t len)
{
    const int fd = mkstemp(path);
    assert_true(fd >= 0);
    assert_int_equal(write(fd, text, len), (ssize_t)len);
    assert_int_equal(close(fd), 0);
}

/* No input hangs the loaders: /dev/zero (defect: it used to be read for ever), a file too big, a line that
 * never ends, a directory; each is an error naming the file, the line and the limit. */
static void test_bounded_reading(void **state)
{
    (void)state;
    test_cfg_t cfg = defaults();
    tank_error_t err;
    assert_int_equal(tank_config_load_file(&schema, &cfg, "/dev/zero", &err), TANK_CONFIG_ERR_OPEN);
    assert_string_equal(
        err_text(&err),
        "/dev/zero:1: control character 0x00 (not a text file); allowed: text, tabs and line ends");
    tank_config_event_t storage[2];
    tank_config_events_t ev;
    tank_config_events_init(&ev, storage, 2);
    assert_int_equal(tank_config_events_load_file(&ev, &schema, "/dev/zero", &err), TANK_CONFIG_ERR_OPEN);
    assert_string_equal(
        err_text(&err),
        "/dev/zero:1: control character 0x00 (not a text file); allowed: text, tabs and line ends");
    assert_int_equal(tank_config_load_file(&schema, &cfg, "/", &err), TANK_CONFIG_ERR_OPEN);
    assert_string_equal(err_text(&err), "/: is a directory; allowed: a text file");

    /* Comment lines beyond the byte bound: the line at which reading stopped is named. */
    const size_t line_len = 10; /* "# 4567890\n" is 10 bytes */
    const size_t n_lines = TANK_LINES_MAX_BYTES / line_len + 2u;
    char *big = malloc(n_lines * line_len + 1u);
    assert_non_null(big);
    for (size_t i = 0; i < n_lines; i++) {
        memcpy(big + i * line_len, "# 4567890\n", line_len);
    }
    big[n_lines * line_len] = '\0';
    char path[] = "/tmp/test_tank_config_big_XXXXXX";
    write_temp(path, big, n_lines * line_len);
    assert_int_equal(tank_config_load_file(&schema, &cfg, path, &err), TANK_CONFIG_ERR_OPEN);
    char expected[256];
    (void)snprintf(expected, sizeof expected, "%s:%zu: more than %u bytes; allowed: at most %u bytes", path,
                   TANK_LINES_MAX_BYTES / line_len + 1u, TANK_LINES_MAX_BYTES, TANK_LINES_MAX_BYTES);
    assert_string_equal(err_text(&err), expected);
    assert_int_equal(tank_config_events_load_file(&ev, &schema, path, &err), TANK_CONFIG_ERR_OPEN);
    assert_string_equal(err_text(&err), expected);
    assert_int_equal(unlink(path), 0);

    /* One line that never ends within the bound: the same limit, at line 2. */
    memset(big, 'x', n_lines * line_len);
    memcpy(big, "[pid]\n", 6);
    char path2[] = "/tmp/test_tank_config_long_XXXXXX";
    write_temp(path2, big, n_lines * line_len);
    assert_int_equal(tank_config_load_file(&schema, &cfg, path2, &err), TANK_CONFIG_ERR_LINE_TOO_LONG);
    (void)snprintf(expected, sizeof expected, "%s:2: line too long; allowed: at most 197 characters", path2);
    assert_string_equal(err_text(&err), expected);
    assert_int_equal(unlink(path2), 0);
    free(big);
}

static void test_value_error_before_long_line_wins(void **state)
{
    (void)state;
    /* The first problem in the file is reported: a value error on line 5 comes before the long line 6. */
    char text[600];
    (void)snprintf(text, sizeof text, "[setpoint]\nh2 = 1\n\n[pid]\ncount = 0\n# %0300d\n", 7);
    test_cfg_t cfg = defaults();
    tank_error_t err;
    assert_int_equal(tank_config_load_string(&schema, &cfg, "n.ini", text, &err), TANK_CONFIG_ERR_RANGE);
    assert_string_equal(err_text(&err),
                        "n.ini:5: [pid] count = '0': out of range; allowed: integers 1 .. 100");
    assert_double_near(cfg.h2_cm, 1.0, 0.0);
}

static void test_set_overrides(void **state)
{
    (void)state;
    test_cfg_t cfg = defaults();
    tank_error_t err;
    assert_int_equal(tank_config_load_string(&schema, &cfg, "s.ini", "[setpoint]\nh2 = 5\n", &err),
                     TANK_CONFIG_OK);
    assert_int_equal(tank_config_set(&schema, &cfg, "setpoint.h2=12.25", &err), TANK_CONFIG_OK);
    assert_double_near(cfg.h2_cm, 12.25, 0.0);
    assert_int_equal(tank_config_set(&schema, &cfg, "control.algorithm=fuzzy", &err), TANK_CONFIG_OK);
    assert_int_equal(cfg.algorithm, 1);

    /* A string --set could give that no file reads back (blanks around it, an inline comment). */
    assert_int_equal(tank_config_set(&schema, &cfg, "bus.iface=can ;x", &err), TANK_CONFIG_ERR_BAD_VALUE);
    assert_int_equal(tank_config_set(&schema, &cfg, "bus.iface= can", &err), TANK_CONFIG_ERR_BAD_VALUE);
    assert_int_equal(tank_config_set(&schema, &cfg, "bus.iface=can;x", &err), TANK_CONFIG_OK);
    assert_string_equal(cfg.iface, "can;x");
    assert_int_equal(tank_config_set(&schema, &cfg, "setpoint.h2=25", &err), TANK_CONFIG_ERR_RANGE);
    assert_string_equal(err_text(&err),
                        "--set setpoint.h2=25: [setpoint] h2 = '25': out of range; allowed: 0.5 .. 20 cm");
    assert_double_near(cfg.h2_cm, 12.25, 0.0);
    assert_int_equal(tank_config_set(&schema, &cfg, "setpoint.h3=1", &err), TANK_CONFIG_ERR_UNKNOWN_KEY);
    assert_string_equal(err_text(&err),
                        "--set setpoint.h3=1: [setpoint] h3 = '1': unknown key in [setpoint]; allowed: h2");
    assert_int_equal(tank_config_set(&schema, &cfg, "h2=1", &err), TANK_CONFIG_ERR_SYNTAX);
    assert_string_equal(err_text(&err), "--set h2=1: expected SECTION.KEY=VALUE (e.g. setpoint.h2=10)");
    assert_int_equal(tank_config_set(&schema, &cfg, "setpoint.h2", &err), TANK_CONFIG_ERR_SYNTAX);
    assert_int_equal(tank_config_set(&schema, &cfg, ".h2=1", &err), TANK_CONFIG_ERR_SYNTAX);

    assert_int_equal(tank_config_set_key(&schema, &cfg, "--setpoint", "setpoint", "h2", "0", &err),
                     TANK_CONFIG_ERR_RANGE);
    assert_string_equal(err_text(&err),
                        "--setpoint: [setpoint] h2 = '0': out of range; allowed: 0.5 .. 20 cm");
    assert_string_equal(err.file, "");
    assert_int_equal(err.line, 0);
    /* A NULL error record is allowed when the caller wants only the status. */
    assert_int_equal(tank_config_set(&schema, &cfg, "setpoint.h2=25", NULL), TANK_CONFIG_ERR_RANGE);
    assert_int_equal(tank_config_load_string(&schema, &cfg, "x.ini", "[pid]\nki = 1\n", NULL),
                     TANK_CONFIG_ERR_UNKNOWN_KEY);
}

static void test_find_format_and_print_values_round_trip(void **state)
{
    (void)state;
    test_cfg_t cfg = defaults();
    tank_error_t err;
    assert_int_equal(tank_config_set(&schema, &cfg, "setpoint.h2=0.1e1", &err), TANK_CONFIG_OK);
    assert_int_equal(tank_config_set(&schema, &cfg, "supervisor.reset=on", &err), TANK_CONFIG_OK);
    const tank_config_key_t *k = tank_config_find(&schema, "setpoint", "h2");
    assert_non_null(k);
    assert_true(tank_config_key_is(k, "setpoint", "h2"));
    assert_false(tank_config_key_is(k, "setpoint", "h1"));
    assert_null(tank_config_find(&schema, "setpoint", "kp"));
    char buf[64];
    assert_string_equal(tank_config_format_value(k, &cfg, buf, sizeof buf), "1");
    assert_string_equal(
        tank_config_format_allowed(tank_config_find(&schema, "supervisor", "reset"), buf, sizeof buf),
        "true, false, 1, 0, yes, no, on, off");

    char text[1024];
    FILE *mem = fmemopen(text, sizeof text, "w");
    assert_non_null(mem);
    assert_int_equal(tank_config_print_values(&schema, &cfg, mem), 0);
    assert_int_equal(fclose(mem), 0);
    assert_string_equal(text,
                        "[setpoint]\nh2 = 1\n\n[pid]\nkp = 83.5\ncount = 3\n\n[supervisor]\nreset = true\n\n"
                        "[control]\nalgorithm = pid\n\n[bus]\niface = vcan0\n");
    test_cfg_t back = defaults();
    assert_int_equal(tank_config_load_string(&schema, &back, "dump", text, &err), TANK_CONFIG_OK);
    assert_memory_equal(&back, &cfg, offsetof(test_cfg_t, iface));
    assert_string_equal(back.iface, cfg.iface);
}

static void test_markdown(void **state)
{
    (void)state;
    char text[4096];
    FILE *mem = fmemopen(text, sizeof text, "w");
    assert_non_null(mem);
    assert_int_equal(tank_config_print_markdown(&schema, mem), 0);
    assert_int_equal(fclose(mem), 0);
    const char *expected =
        "# test-prog configuration keys\n\n"
        "Test keys.\n\n"
        "File rules (config and events files; each refusal names the file and the line): every line starts "
        "in "
        "the first column (an indented line is refused: INI would read it as a continuation of the value "
        "before); each `[section]` and each key at most once per config file, and each key at most once per "
        "time in an events file (the last one would win unseen); at most 197 characters a line and 1048576 "
        "bytes a file; text only (a control character other than tab, CR or LF, e.g. the NUL bytes of "
        "`/dev/zero`, ends the reading with an error); numbers finite (`nan`, `inf`, `1e999` are not "
        "numbers); "
        "a directory is refused, other files that are not regular (a pipe, a device) are read within the "
        "same "
        "bounds.\n\n"
        "## [setpoint]\n\n"
        "| Key | Type | Default | Allowed | Unit | Run-time | Description |\n"
        "|---|---|---|---|---|---|---|\n"
        "| `h2` | double | `9` | 0.5 .. 20 | cm | yes | H2 setpoint |\n"
        "\n## [pid]\n\n"
        "| Key | Type | Default | Allowed | Unit | Run-time | Description |\n"
        "|---|---|---|---|---|---|---|\n"
        "| `kp` | double | `83.5` | >= 0 | cm^3/s per cm | no | proportional \\| gain |\n"
        "| `count` | int | `3` | integers 1 .. 100 |  | no | a count |\n"
        "\n## [supervisor]\n\n"
        "| Key | Type | Default | Allowed | Unit | Run-time | Description |\n"
        "|---|---|---|---|---|---|---|\n"
        "| `reset` | bool | `false` | true, false, 1, 0, yes, no, on, off |  | yes | leave SAFE |\n"
        "\n## [control]\n\n"
        "| Key | Type | Default | Allowed | Unit | Run-time | Description |\n"
        "|---|---|---|---|---|---|---|\n"
        "| `algorithm` | enum | `pid` | pid, fuzzy |  | yes | algorithm |\n"
        "\n## [bus]\n\n"
        "| Key | Type | Default | Allowed | Unit | Run-time | Description |\n"
        "|---|---|---|---|---|---|---|\n"
        "| `iface` | string | `vcan0` | at most 15 characters |  | no | CAN interface |\n";
    assert_string_equal(text, expected);
}

static void test_schema_errors(void **state)
{
    (void)state;
    test_cfg_t cfg;
    tank_error_t err;
    tank_config_key_t bad[1] = {test_keys[0]};
    tank_config_schema_t s = {.program = "p", .intro = "", .keys = bad, .n_keys = 1};
    bad[0].size = sizeof(int);
    assert_int_equal(tank_config_defaults(&s, &cfg, &err), TANK_CONFIG_ERR_SCHEMA);
    assert_string_equal(err_text(&err),
                        "key table: [setpoint] h2 (double): field size does not match the type");
    bad[0] = test_keys[0];
    bad[0].default_text = "50";
    assert_int_equal(tank_config_defaults(&s, &cfg, &err), TANK_CONFIG_ERR_RANGE);
    assert_string_equal(err_text(&err), "default: [setpoint] h2 = '50': out of range; allowed: 0.5 .. 20 cm");
    bad[0] = test_keys[4];
    bad[0].names = NULL;
    assert_int_equal(tank_config_defaults(&s, &cfg, &err), TANK_CONFIG_ERR_SCHEMA);
    assert_string_equal(err_text(&err), "key table: [control] algorithm (enum): enum without names");
    bad[0] = test_keys[0];
    bad[0].min = 30.0;
    assert_int_equal(tank_config_defaults(&s, &cfg, &err), TANK_CONFIG_ERR_SCHEMA);
    assert_string_equal(err_text(&err), "key table: [setpoint] h2 (double): min > max");
}

/* ---- events ---- */

static void test_events_good(void **state)
{
    (void)state;
    tank_config_event_t storage[8];
    tank_config_events_t ev;
    tank_config_events_init(&ev, storage, 8);
    tank_error_t err;
    const char *text = "# scenario\n"
                       "\n"
                       "0      setpoint.h2 9   # start\n"
                       "10.0   setpoint.h2 10\n"
                       "10.0   control.algorithm fuzzy\n"
                       "  25.5 supervisor.reset 1#no space before the comment\n";
    assert_int_equal(tank_config_events_load_string(&ev, &schema, "e.txt", text, &err), TANK_CONFIG_OK);
    assert_string_equal(err_text(&err), "");
    assert_int_equal(ev.count, 4);
    assert_int_equal(tank_config_events_pending(&ev), 4);
    assert_int_equal(storage[1].t_us, 10000000u);
    assert_int_equal(storage[1].line, 4);
    assert_string_equal(storage[2].text, "fuzzy");

    test_cfg_t cfg = defaults();
    const tank_config_event_t *e = tank_config_events_due(&ev, 0);
    assert_non_null(e);
    assert_true(tank_config_key_is(e->key, "setpoint", "h2"));
    tank_config_event_apply(e, &cfg);
    assert_double_near(cfg.h2_cm, 9.0, 0.0);
    assert_null(tank_config_events_due(&ev, 9999999u));
    /* Both events at 10 s come out at the first period starting at or after 10 s, in file order. */
    e = tank_config_events_due(&ev, 10000000u);
    assert_non_null(e);
    tank_config_event_apply(e, &cfg);
    e = tank_config_events_due(&ev, 10000000u);
    assert_non_null(e);
    assert_true(tank_config_key_is(e->key, "control", "algorithm"));
    tank_config_event_apply(e, &cfg);
    assert_null(tank_config_events_due(&ev, 10000000u));
    assert_double_near(cfg.h2_cm, 10.0, 0.0);
    assert_int_equal(cfg.algorithm, 1);
    e = tank_config_events_due(&ev, 30000000u);
    assert_non_null(e);
    tank_config_event_apply(e, &cfg);
    assert_true(cfg.reset);
    assert_null(tank_config_events_due(&ev, 99000000u));
    assert_int_equal(tank_config_events_pending(&ev), 0);
}

static void test_events_errors(void **state)
{
    (void)state;
    static const error_case_t cases[] = {
        {"1 setpoint.h2\n", TANK_CONFIG_ERR_EVENT_SYNTAX,
         "ev:1: expected 'T_S SECTION.KEY VALUE' (e.g. '10.0 setpoint.h2 10'); allowed: three fields and a "
         "'#' "
         "comment"},
        {"1 setpoint.h2 5 6\n", TANK_CONFIG_ERR_EVENT_SYNTAX,
         "ev:1: expected 'T_S SECTION.KEY VALUE' (e.g. '10.0 setpoint.h2 10'); allowed: three fields and a "
         "'#' "
         "comment"},
        {"#\nsoon setpoint.h2 5\n", TANK_CONFIG_ERR_EVENT_SYNTAX,
         "ev:2: time 'soon': not a time; allowed: seconds 0 .. 1e9"},
        {"-1 setpoint.h2 5\n", TANK_CONFIG_ERR_EVENT_SYNTAX,
         "ev:1: time '-1': not a time; allowed: seconds 0 .. 1e9"},
        {"5 setpoint.h2 5\n4.5 setpoint.h2 6\n", TANK_CONFIG_ERR_EVENT_ORDER,
         "ev:2: time 4.5 s is before the previous event's 5 s; allowed: non-decreasing times"},
        {"1 h2 5\n", TANK_CONFIG_ERR_EVENT_SYNTAX, "ev:1: key 'h2': expected SECTION.KEY (e.g. setpoint.h2)"},
        {"1 setpoint.h3 5\n", TANK_CONFIG_ERR_UNKNOWN_KEY,
         "ev:1: [setpoint] h3 = '5': unknown key in [setpoint]; allowed: h2"},
        {"1 plant.h2 5\n", TANK_CONFIG_ERR_UNKNOWN_SECTION,
         "ev:1: [plant] h2 = '5': unknown section; allowed: [setpoint], [pid], [supervisor], [control], "
         "[bus]"},
        {"1 pid.kp 5\n", TANK_CONFIG_ERR_NOT_RUNTIME,
         "ev:1: [pid] kp = '5': not a run-time key; allowed: setpoint.h2, supervisor.reset, "
         "control.algorithm"},
        {"1 setpoint.h2 21\n", TANK_CONFIG_ERR_RANGE,
         "ev:1: [setpoint] h2 = '21': out of range; allowed: 0.5 .. 20 cm"},
        {"1 control.algorithm lqr\n", TANK_CONFIG_ERR_BAD_VALUE,
         "ev:1: [control] algorithm = 'lqr': unknown name; allowed: pid, fuzzy"},
        {"0 setpoint.h2 1\n0 control.algorithm pid\n1 setpoint.h2 3\n2 setpoint.h2 4\n",
         TANK_CONFIG_ERR_EVENTS_FULL, "ev:4: too many events; allowed: at most 3"},
        /* Two values of one key at one time: the line order would decide. */
        {"1 setpoint.h2 5\n1 control.algorithm pid\n1 setpoint.h2 6\n", TANK_CONFIG_ERR_EVENT_ORDER,
         "ev:3: [setpoint] h2 = '6': given twice at 1 s (first at line 1); allowed: one value per key and "
         "time"},
        {"1 setpoint.h2 inf\n", TANK_CONFIG_ERR_BAD_VALUE,
         "ev:1: [setpoint] h2 = 'inf': not a number; allowed: 0.5 .. 20 cm"},
        {"nan setpoint.h2 5\n", TANK_CONFIG_ERR_EVENT_SYNTAX,
         "ev:1: time 'nan': not a time; allowed: seconds 0 .. 1e9"},
        {"1 setpoint.h2 5\n\x7f\n", TANK_CONFIG_ERR_OPEN,
         "ev:2: control character 0x7f (not a text file); allowed: text, tabs and line ends"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        tank_config_event_t storage[3];
        tank_config_events_t ev;
        tank_config_events_init(&ev, storage, 3);
        tank_error_t err;
        const tank_config_status_t st =
            tank_config_events_load_string(&ev, &schema, "ev", cases[i].text, &err);
        if (st != cases[i].status || strcmp(err_text(&err), cases[i].msg) != 0 ||
            strcmp(err.file, "ev") != 0 || err.line == 0) {
            fail_msg("case %zu: status %d (want %d), message\n  '%s'\nwant\n  '%s'", i, (int)st,
                     (int)cases[i].status, err_text(&err), cases[i].msg);
        }
    }
}

static void test_events_file_missing(void **state)
{
    (void)state;
    tank_config_event_t storage[2];
    tank_config_events_t ev;
    tank_config_events_init(&ev, storage, 2);
    tank_error_t err;
    assert_int_equal(tank_config_events_load_file(&ev, &schema, "/nonexistent/ev.txt", &err),
                     TANK_CONFIG_ERR_OPEN);
    assert_string_equal(err_text(&err), "/nonexistent/ev.txt: cannot open: No such file or directory");
}

/* A DOUBLE key with a word instead of a number ("auto"), and the deprecated 0 that meant the word. */
typedef struct {
    double tt_s;
    bool tt_auto;
} auto_cfg_t;

static const tank_config_key_t auto_keys[] = {
    {.section = "pid",
     .key = "tt",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 1000.0,
     .unit = "s",
     .default_text = "auto",
     .help = "tracking time",
     TANK_CONFIG_FIELD(auto_cfg_t, tt_s),
     .auto_word = "auto",
     TANK_CONFIG_AUTO_FLAG(auto_cfg_t, tt_auto),
     .auto_legacy_zero = true},
};

static const tank_config_schema_t auto_schema = {
    .program = "auto-prog",
    .intro = "",
    .keys = auto_keys,
    .n_keys = 1,
};

/* Runs tank_config_set with stderr captured into buf. */
static tank_config_status_t set_capturing_stderr(auto_cfg_t *cfg, const char *assignment, tank_error_t *err,
                                                 char *buf, size_t size)
{
    fflush(stderr);
    FILE *tmp = tmpfile();
    assert_non_null(tmp);
    const int saved = dup(STDERR_FILENO);
    assert_true(saved >= 0);
    assert_true(dup2(fileno(tmp), STDERR_FILENO) >= 0);
    const tank_config_status_t st = tank_config_set(&auto_schema, cfg, assignment, err);
    fflush(stderr);
    assert_true(dup2(saved, STDERR_FILENO) >= 0);
    assert_int_equal(close(saved), 0);
    rewind(tmp);
    const size_t n = fread(buf, 1, size - 1, tmp);
    buf[n] = '\0';
    assert_int_equal(fclose(tmp), 0);
    return st;
}

static void test_auto_word(void **state)
{
    (void)state;
    auto_cfg_t cfg;
    memset(&cfg, 0xA5, sizeof cfg);
    tank_error_t err;
    assert_int_equal(tank_config_defaults(&auto_schema, &cfg, &err), TANK_CONFIG_OK);
    assert_true(cfg.tt_auto);
    assert_double_near(cfg.tt_s, 0.0, 0.0);
    char text[64];
    assert_string_equal(tank_config_format_value(&auto_keys[0], &cfg, text, sizeof text), "auto");
    assert_string_equal(tank_config_format_allowed(&auto_keys[0], text, sizeof text),
                        "auto, or 0.001 .. 1000 s");

    char captured[256];
    assert_int_equal(set_capturing_stderr(&cfg, "pid.tt=2.5", &err, captured, sizeof captured),
                     TANK_CONFIG_OK);
    assert_false(cfg.tt_auto);
    assert_double_near(cfg.tt_s, 2.5, 0.0);
    assert_string_equal(captured, "");
    assert_string_equal(tank_config_format_value(&auto_keys[0], &cfg, text, sizeof text), "2.5");

    /* The old spelling of "automatic" still works, says so, and sets the flag. */
    assert_int_equal(set_capturing_stderr(&cfg, "pid.tt=0", &err, captured, sizeof captured), TANK_CONFIG_OK);
    assert_true(cfg.tt_auto);
    assert_double_near(cfg.tt_s, 0.0, 0.0);
    assert_string_equal(
        captured, "auto-prog: --set pid.tt=0: warning: [pid] tt = 0 is deprecated; use [pid] tt = auto\n");
    assert_int_equal(set_capturing_stderr(&cfg, "pid.tt=-0.0", &err, captured, sizeof captured),
                     TANK_CONFIG_OK);
    assert_true(cfg.tt_auto);

    assert_int_equal(tank_config_set(&auto_schema, &cfg, "pid.tt=0.0001", &err), TANK_CONFIG_ERR_RANGE);
    assert_string_equal(
        err_text(&err),
        "--set pid.tt=0.0001: [pid] tt = '0.0001': out of range; allowed: auto, or 0.001 .. 1000 s");
    assert_int_equal(tank_config_set(&auto_schema, &cfg, "pid.tt=automatic", &err),
                     TANK_CONFIG_ERR_BAD_VALUE);
    assert_string_equal(err_text(&err),
                        "--set pid.tt=automatic: [pid] tt = 'automatic': neither a number nor "
                        "'auto'; allowed: auto, or 0.001 .. 1000 s");
    assert_true(cfg.tt_auto); /* refused values change nothing */

    /* In a file, the warning names the file and line. */
    const char *ini = "[pid]\ntt = 3\n";
    assert_int_equal(tank_config_load_string(&auto_schema, &cfg, "a.ini", ini, &err), TANK_CONFIG_OK);
    assert_false(cfg.tt_auto);
    assert_double_near(cfg.tt_s, 3.0, 0.0);
    assert_int_equal(tank_config_load_string(&auto_schema, &cfg, "a.ini", "[pid]\ntt = auto\n", &err),
                     TANK_CONFIG_OK);
    assert_true(cfg.tt_auto);

    /* Without the legacy flag, 0 is an ordinary number (here out of range). */
    tank_config_key_t strict = auto_keys[0];
    strict.auto_legacy_zero = false;
    const tank_config_schema_t strict_schema = {.program = "p", .intro = "", .keys = &strict, .n_keys = 1};
    assert_int_equal(tank_config_set(&strict_schema, &cfg, "pid.tt=0", &err), TANK_CONFIG_ERR_RANGE);

    /* A word on a key that is not DOUBLE, or a flag that is not a bool, is a table error. */
    tank_config_key_t bad = auto_keys[0];
    bad.auto_size = sizeof(int);
    const tank_config_schema_t bad_schema = {.program = "p", .intro = "", .keys = &bad, .n_keys = 1};
    assert_int_equal(tank_config_defaults(&bad_schema, &cfg, &err), TANK_CONFIG_ERR_SCHEMA);
    assert_non_null(strstr(err.message, "auto_word needs a DOUBLE key and a bool flag"));
}

/* ---- TANK_CONFIG_DOUBLE_LIST (a gain schedule's columns) ---- */

typedef struct {
    tank_config_list_t h2;
    double kp;
} list_cfg_t;

static const tank_config_key_t list_keys[] = {
    {.section = "schedule",
     .key = "h2",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "5, 9, 15",
     .help = "operating points",
     TANK_CONFIG_FIELD(list_cfg_t, h2)},
    {.section = "schedule",
     .key = "kp",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 10.0,
     .unit = "s",
     .default_text = "1",
     .runtime = true,
     .help = "a run-time key",
     TANK_CONFIG_FIELD(list_cfg_t, kp)},
};

static const tank_config_schema_t list_schema = {
    .program = "list-prog",
    .intro = "",
    .keys = list_keys,
    .n_keys = sizeof list_keys / sizeof list_keys[0],
};

static void test_list_values(void **state)
{
    (void)state;
    list_cfg_t cfg;
    memset(&cfg, 0xA5, sizeof cfg);
    tank_error_t err;
    assert_int_equal(tank_config_defaults(&list_schema, &cfg, &err), TANK_CONFIG_OK);
    assert_int_equal(cfg.h2.n, 3);
    assert_double_near(cfg.h2.v[0], 5.0, 0.0);
    assert_double_near(cfg.h2.v[2], 15.0, 0.0);
    assert_int_equal(
        tank_config_load_string(&list_schema, &cfg, "l.ini", "[schedule]\nh2 = [3,4.5 , 30]\n", &err),
        TANK_CONFIG_OK);
    assert_int_equal(cfg.h2.n, 3);
    assert_double_near(cfg.h2.v[1], 4.5, 0.0);
    assert_double_near(cfg.h2.v[2], 30.0, 0.0);
    assert_int_equal(tank_config_set(&list_schema, &cfg, "schedule.h2=0,1,2,3,4,5,6,7", &err),
                     TANK_CONFIG_OK);
    assert_int_equal(cfg.h2.n, 8);
    assert_int_equal(tank_config_set(&list_schema, &cfg, "schedule.h2=12", &err), TANK_CONFIG_OK);
    assert_int_equal(cfg.h2.n, 1);
    assert_double_near(cfg.h2.v[0], 12.0, 0.0);
    /* Round trip through the text form. */
    assert_int_equal(tank_config_set(&list_schema, &cfg, "schedule.h2=0.1, 9, 15", &err), TANK_CONFIG_OK);
    char buf[TANK_CONFIG_LINE_MAX];
    const tank_config_key_t *key = tank_config_find(&list_schema, "schedule", "h2");
    assert_string_equal(tank_config_format_value(key, &cfg, buf, sizeof buf), "0.10000000000000001, 9, 15");
    list_cfg_t again = cfg;
    char assignment[TANK_CONFIG_LINE_MAX + 16];
    (void)snprintf(assignment, sizeof assignment, "schedule.h2=%s", buf);
    assert_int_equal(tank_config_set(&list_schema, &again, assignment, &err), TANK_CONFIG_OK);
    assert_memory_equal(&again.h2, &cfg.h2, sizeof cfg.h2);
    assert_string_equal(tank_config_format_allowed(key, buf, sizeof buf),
                        "1 .. 8 comma-separated numbers, each 0 .. 30 cm");
}

static void test_list_errors(void **state)
{
    (void)state;
    list_cfg_t cfg;
    tank_error_t err;
    assert_int_equal(tank_config_defaults(&list_schema, &cfg, &err), TANK_CONFIG_OK);
    const struct {
        const char *value;
        tank_config_status_t st;
        const char *problem;
    } bad[] = {
        {"", TANK_CONFIG_ERR_BAD_VALUE, "element 1 is not a number"},
        {"[]", TANK_CONFIG_ERR_BAD_VALUE, "element 1 is not a number"},
        {"5, x", TANK_CONFIG_ERR_BAD_VALUE, "element 2 is not a number"},
        {"5,", TANK_CONFIG_ERR_BAD_VALUE, "element 2 is not a number"},
        {"5 9", TANK_CONFIG_ERR_BAD_VALUE, "expected ',' after element 1"},
        {"[5, 9", TANK_CONFIG_ERR_BAD_VALUE, "element 1 is not a number"},
        {"5, 31", TANK_CONFIG_ERR_RANGE, "element 2 out of range"},
        {"5, nan", TANK_CONFIG_ERR_BAD_VALUE, "element 2 is not a number"},
        {"0,1,2,3,4,5,6,7,8", TANK_CONFIG_ERR_BAD_VALUE, "more than 8 elements"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        const list_cfg_t before = cfg;
        char want[TANK_ERROR_MESSAGE_MAX];
        (void)snprintf(
            want, sizeof want,
            "l.ini:2: [schedule] h2 = '%s': %s; allowed: 1 .. 8 comma-separated numbers, each 0 .. 30 "
            "cm",
            bad[i].value, bad[i].problem);
        char text[128];
        (void)snprintf(text, sizeof text, "[schedule]\nh2 = %s\n", bad[i].value);
        assert_int_equal(tank_config_load_string(&list_schema, &cfg, "l.ini", text, &err), bad[i].st);
        if (bad[i].value[0] != '\0') { /* inih passes an empty value too: same message */
            assert_string_equal(err_text(&err), want);
        }
        assert_memory_equal(&cfg, &before, sizeof cfg);
    }
    /* Events: a list key is never run-time. */
    tank_config_event_t storage[2];
    tank_config_events_t events;
    tank_config_events_init(&events, storage, 2);
    assert_int_equal(
        tank_config_events_load_string(&events, &list_schema, "e.txt", "1 schedule.h2 5\n", &err),
        TANK_CONFIG_ERR_NOT_RUNTIME);
}

static void test_list_schema_and_markdown(void **state)
{
    (void)state;
    tank_config_key_t keys[1] = {list_keys[0]};
    keys[0].runtime = true;
    const tank_config_schema_t s = {.program = "p", .intro = "", .keys = keys, .n_keys = 1};
    list_cfg_t cfg;
    tank_error_t err;
    assert_int_equal(tank_config_defaults(&s, &cfg, &err), TANK_CONFIG_ERR_SCHEMA);
    assert_string_equal(err_text(&err), "key table: [schedule] h2 (list): a list key cannot be run-time");
    keys[0] = list_keys[0];
    keys[0].size = sizeof(double);
    assert_int_equal(tank_config_defaults(&s, &cfg, &err), TANK_CONFIG_ERR_SCHEMA);

    char text[1024];
    FILE *out = fmemopen(text, sizeof text, "w");
    assert_non_null(out);
    assert_int_equal(tank_config_print_markdown(&list_schema, out), 0);
    assert_int_equal(fclose(out), 0);
    assert_non_null(
        strstr(text, "| `h2` | list | `5, 9, 15` | 1 .. 8 comma-separated numbers, each 0 .. 30 | cm | no "
                     "| operating points |\n"));
}

/* A string key whose field is longer than a line: values are bounded by the line that prints them, so
 * what loads prints as a file that loads again (fuzz_config_ini: a 194-character [lcm] url read from
 * "url =VALUE" printed as "url = VALUE", a line too long). */
typedef struct {
    char path[256];
} path_cfg_t;

static void test_string_bounded_by_line(void **state)
{
    (void)state;
    static const tank_config_key_t key = {.section = "files",
                                          .key = "path",
                                          .type = TANK_CONFIG_STRING,
                                          .default_text = "",
                                          .help = "a path",
                                          TANK_CONFIG_FIELD(path_cfg_t, path)};
    const tank_config_schema_t s = {.program = "p", .intro = "", .keys = &key, .n_keys = 1};
    static path_cfg_t cfg;
    tank_error_t err;
    assert_int_equal(tank_config_defaults(&s, &cfg, &err), TANK_CONFIG_OK);
    char allowed[64];
    assert_string_equal(tank_config_format_allowed(&key, allowed, sizeof allowed), "at most 190 characters");
    char text[256];
    for (size_t len = 190; len <= 191; len++) {
        memcpy(text, "[files]\npath =", 14);
        memset(text + 14, 'x', len);
        (void)snprintf(text + 14 + len, sizeof text - 14 - len, "\n");
        const tank_config_status_t st = tank_config_load_string(&s, &cfg, "f.ini", text, &err);
        if (len == 190) {
            assert_int_equal(st, TANK_CONFIG_OK);
            /* It prints as a line that loads again. */
            char printed[512];
            FILE *mem = fmemopen(printed, sizeof printed, "w");
            assert_non_null(mem);
            assert_int_equal(tank_config_print_values(&s, &cfg, mem), 0);
            assert_int_equal(fclose(mem), 0);
            static path_cfg_t back;
            assert_int_equal(tank_config_defaults(&s, &back, &err), TANK_CONFIG_OK);
            assert_int_equal(tank_config_load_string(&s, &back, "printed", printed, &err), TANK_CONFIG_OK);
            assert_string_equal(back.path, cfg.path);
        } else {
            assert_int_equal(st, TANK_CONFIG_ERR_BAD_VALUE);
            assert_non_null(
                strstr(err.message, "too long (191 characters); allowed: at most 190 characters"));
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_good_file),
        cmocka_unit_test(test_file_on_disk_and_missing),
        cmocka_unit_test(test_file_errors),
        cmocka_unit_test(test_long_line),
        cmocka_unit_test(test_bounded_reading),
        cmocka_unit_test(test_string_bounded_by_line),
        cmocka_unit_test(test_value_error_before_long_line_wins),
        cmocka_unit_test(test_set_overrides),
        cmocka_unit_test(test_find_format_and_print_values_round_trip),
        cmocka_unit_test(test_markdown),
        cmocka_unit_test(test_schema_errors),
        cmocka_unit_test(test_events_good),
        cmocka_unit_test(test_events_errors),
        cmocka_unit_test(test_events_file_missing),
        cmocka_unit_test(test_auto_word),
        cmocka_unit_test(test_list_values),
        cmocka_unit_test(test_list_errors),
        cmocka_unit_test(test_list_schema_and_markdown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
