/* CMocka tests of tank_lines, the line reader of the configuration, events and .fis files: fgets
 * semantics, line numbers, the exact length limit and the skipping of a too-long line, from text and
 * from a stream alike. */
#include "tank_lines.h"

#include "../test_util.h"

#include <string.h>

/* Reads all of text through a buffer of size bytes, from text (stream = false) or from a stream, and
 * joins the lines with '|' into out; returns the line count and the first long line. */
static void read_all(const char *text, bool stream, int size, char *out, size_t out_size, unsigned *lines,
                     unsigned *long_line)
{
    tank_lines_t src;
    FILE *f = NULL;
    if (stream) {
        f = fmemopen((void *)(uintptr_t)text, strlen(text), "r");
        assert_non_null(f);
        tank_lines_init_stream(&src, f);
    } else {
        tank_lines_init_text(&src, text);
    }
    out[0] = '\0';
    char buf[16];
    assert_true((size_t)size <= sizeof buf);
    while (tank_lines_read(&src, buf, size) != NULL) {
        strncat(out, buf, out_size - strlen(out) - 1);
        strncat(out, "|", out_size - strlen(out) - 1);
    }
    assert_false(tank_lines_failed(&src));
    *lines = src.line;
    *long_line = src.long_line;
    if (f != NULL) {
        assert_int_equal(fclose(f), 0);
    }
}

static void test_lines_counted_with_newlines_kept(void **state)
{
    (void)state;
    for (int stream = 0; stream < 2; stream++) {
        char out[128];
        unsigned lines = 0;
        unsigned long_line = 0;
        read_all("a\n\nbc\nlast", stream != 0, 16, out, sizeof out, &lines, &long_line);
        assert_string_equal(out, "a\n|\n|bc\n|last|");
        assert_int_equal(lines, 4);
        assert_int_equal(long_line, 0);
        read_all("", stream != 0, 16, out, sizeof out, &lines, &long_line);
        assert_string_equal(out, "");
        assert_int_equal(lines, 0);
    }
}

static void test_length_limit_and_skip(void **state)
{
    (void)state;
    for (int stream = 0; stream < 2; stream++) {
        char out[128];
        unsigned lines = 0;
        unsigned long_line = 0;
        /* Buffer of 5: 4 characters before the '\n' still fit (the '\n' is left out), also at the end. */
        read_all("abcd\nabc\nabcd", stream != 0, 5, out, sizeof out, &lines, &long_line);
        assert_string_equal(out, "abcd|abc\n|abcd|");
        assert_int_equal(lines, 3);
        assert_int_equal(long_line, 0);
        /* 5 characters do not: the line is cut, its rest skipped, the count stays right, the first long
         * line is the one remembered. */
        read_all("ok\nabcde\nxy\nabcdefgh\nz\n", stream != 0, 5, out, sizeof out, &lines, &long_line);
        assert_string_equal(out, "ok\n|abcd|xy\n|abcd|z\n|");
        assert_int_equal(lines, 5);
        assert_int_equal(long_line, 2);
    }
}

static void test_too_small_buffer(void **state)
{
    (void)state;
    tank_lines_t src;
    tank_lines_init_text(&src, "abc\n");
    char buf[1];
    assert_null(tank_lines_read(&src, buf, 1));
    assert_int_equal(src.line, 0);
}

/* Reading stops at the byte bound, also in the middle of a too-long line and for input that never ends
 * (the defect: a line without '\n' was skipped for ever, so /dev/zero hung every loader). */
static void test_byte_bound(void **state)
{
    (void)state;
    char buf[8];
    tank_lines_t src;
    tank_lines_init_text(&src, "ab\ncd\nef\n");
    src.max_bytes = 6;
    assert_non_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_non_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_string_equal(buf, "cd\n");
    assert_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_int_equal(tank_lines_stop(&src), TANK_LINES_TOO_BIG);
    assert_int_equal(src.stop_line, 3);
    char text[96];
    assert_string_equal(tank_lines_stop_text(&src, text, sizeof text),
                        "more than 6 bytes; allowed: at most 6 bytes");
    /* Exactly max_bytes bytes is the end, not a stop. */
    tank_lines_init_text(&src, "ab\ncd\n");
    src.max_bytes = 6;
    assert_non_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_non_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_int_equal(tank_lines_stop(&src), TANK_LINES_END);
    assert_string_equal(tank_lines_stop_text(&src, text, sizeof text), "");
    /* A long line whose rest passes the bound: the line is returned cut, then the stop. */
    tank_lines_init_text(&src, "0123456789abcdef\nnext\n");
    src.max_bytes = 12;
    assert_non_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_int_equal(src.long_line, 1);
    assert_int_equal(tank_lines_stop(&src), TANK_LINES_TOO_BIG);
    assert_int_equal(src.stop_line, 1);
    assert_null(tank_lines_read(&src, buf, (int)sizeof buf));

    /* /dev/zero: stops at the first byte, within the default bound. */
    FILE *f = fopen("/dev/zero", "r");
    assert_non_null(f);
    tank_lines_init_stream(&src, f);
    assert_int_equal(src.max_bytes, TANK_LINES_MAX_BYTES);
    assert_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_int_equal(tank_lines_stop(&src), TANK_LINES_BINARY);
    assert_int_equal(src.stop_line, 1);
    assert_int_equal(src.bytes, 0);
    assert_int_equal(fclose(f), 0);
}

/* Control characters but tab, CR and LF are not text: reading stops at them and says which one. */
static void test_binary_stops(void **state)
{
    (void)state;
    static const struct {
        const char *text;
        unsigned lines_read;
        unsigned char byte;
    } cases[] = {
        {"ok\n\x01x\n", 1, 0x01}, {"a\x1b[31m\n", 0, 0x1b}, {"\t\r\n\x7f", 1, 0x7f}, {"\x0c\n", 0, 0x0c}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char buf[16];
        tank_lines_t src;
        tank_lines_init_text(&src, cases[i].text);
        unsigned n = 0;
        while (tank_lines_read(&src, buf, (int)sizeof buf) != NULL) {
            n++;
        }
        assert_int_equal(n, cases[i].lines_read);
        assert_int_equal(tank_lines_stop(&src), TANK_LINES_BINARY);
        assert_int_equal(src.stop_line, cases[i].lines_read + 1u);
        char text[96];
        char want[96];
        (void)snprintf(want, sizeof want,
                       "control character 0x%02x (not a text file); allowed: text, tabs and line ends",
                       cases[i].byte);
        assert_string_equal(tank_lines_stop_text(&src, text, sizeof text), want);
    }
    /* UTF-8 is text. */
    char buf[16];
    tank_lines_t src;
    tank_lines_init_text(&src, "# \xc2\xb0"
                               "C\n");
    assert_non_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_null(tank_lines_read(&src, buf, (int)sizeof buf));
    assert_int_equal(tank_lines_stop(&src), TANK_LINES_END);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lines_counted_with_newlines_kept),
        cmocka_unit_test(test_length_limit_and_skip),
        cmocka_unit_test(test_too_small_buffer),
        cmocka_unit_test(test_byte_bound),
        cmocka_unit_test(test_binary_stops),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
