/* CMocka tests of tank_error: the three ways to set a failure, truncation, NULL handling and the text. */
#include "tank_error.h"

#include "../test_util.h"

#include <errno.h>
#include <string.h>

static void test_set_clears_file_and_line(void **state)
{
    (void)state;
    tank_error_t e;
    tank_error_set_at(&e, "a.ini", 7, "bad key '%s'", "x");
    tank_error_set(&e, "no %s", "bus");
    assert_string_equal(e.file, "");
    assert_int_equal(e.line, 0);
    assert_int_equal(e.sys_errno, 0);
    assert_string_equal(e.message, "no bus");
    char buf[64];
    assert_string_equal(tank_error_format(&e, buf, sizeof buf), "no bus");
}

static void test_set_at_formats_file_and_line(void **state)
{
    (void)state;
    tank_error_t e;
    char buf[128];
    tank_error_set_at(&e, "cfg/controller.ini", 12, "kp = %s: not a number", "abc");
    assert_string_equal(tank_error_format(&e, buf, sizeof buf),
                        "cfg/controller.ini:12: kp = abc: not a number");
    tank_error_set_at(&e, "rules.fis", 0, "no [System] section");
    assert_string_equal(tank_error_format(&e, buf, sizeof buf), "rules.fis: no [System] section");
    tank_error_set_at(&e, NULL, 3, "stdin line");
    assert_string_equal(tank_error_format(&e, buf, sizeof buf), "stdin line");
}

static void test_set_errno_appends_the_system_text(void **state)
{
    (void)state;
    tank_error_t e;
    tank_error_set_errno(&e, ENOENT, "cannot open '%s'", "x.csv");
    assert_int_equal(e.sys_errno, ENOENT);
    char want[128];
    (void)snprintf(want, sizeof want, "cannot open 'x.csv': %s", strerror(ENOENT));
    assert_string_equal(e.message, want);
}

static void test_locate_keeps_message_and_errno(void **state)
{
    (void)state;
    tank_error_t e;
    tank_error_set_errno(&e, EIO, "read failed");
    tank_error_locate(&e, "log.txt", 9);
    assert_int_equal(e.sys_errno, EIO);
    assert_int_equal(e.line, 9);
    char want[128];
    char buf[128];
    (void)snprintf(want, sizeof want, "log.txt:9: read failed: %s", strerror(EIO));
    assert_string_equal(tank_error_format(&e, buf, sizeof buf), want);
    tank_error_locate(&e, NULL, 0);
    assert_string_equal(e.file, "");
    assert_int_equal(e.line, 0);
    tank_error_locate(NULL, "x", 1);
}

static void test_long_texts_are_truncated_and_terminated(void **state)
{
    (void)state;
    static char longtext[2 * TANK_ERROR_MESSAGE_MAX];
    memset(longtext, 'a', sizeof longtext - 1);
    longtext[sizeof longtext - 1] = '\0';
    tank_error_t e;
    tank_error_set_at(&e, longtext, 1, "%s", longtext);
    assert_int_equal(strlen(e.message), TANK_ERROR_MESSAGE_MAX - 1);
    assert_int_equal(strlen(e.file), TANK_ERROR_FILE_MAX - 1);
    char small[8];
    assert_string_equal(tank_error_format(&e, small, sizeof small), "aaaaaaa");
    assert_ptr_equal(tank_error_format(&e, small, 0), small);
}

static void test_null_error_is_ignored(void **state)
{
    (void)state;
    tank_error_clear(NULL);
    tank_error_set(NULL, "x");
    tank_error_set_at(NULL, "f", 1, "x");
    tank_error_set_errno(NULL, EIO, "x");
    tank_error_t e;
    tank_error_set(&e, "x");
    tank_error_clear(&e);
    assert_string_equal(e.message, "");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_set_clears_file_and_line),
        cmocka_unit_test(test_set_at_formats_file_and_line),
        cmocka_unit_test(test_set_errno_appends_the_system_text),
        cmocka_unit_test(test_locate_keeps_message_and_errno),
        cmocka_unit_test(test_long_texts_are_truncated_and_terminated),
        cmocka_unit_test(test_null_error_is_ignored),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
