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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lines_counted_with_newlines_kept),
        cmocka_unit_test(test_length_limit_and_skip),
        cmocka_unit_test(test_too_small_buffer),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
