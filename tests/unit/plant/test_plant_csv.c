/* The command CSV of `tank-plant simulate`: good files and every kind of malformed one. */
#include "test_util.h"

#include <string.h>

#include "plant_csv.h"

static plant_csv_status_t read_all(const char *text, unsigned *rows, tank_error_t *err)
{
    FILE *f = fmemopen((void *)(uintptr_t)text, strlen(text), "r");
    assert_non_null(f);
    plant_csv_reader_t r;
    plant_csv_status_t st = plant_csv_reader_init(&r, f, "cmds.csv", err);
    *rows = 0;
    while (st == PLANT_CSV_OK) {
        double t = 0.0;
        double q = 0.0;
        st = plant_csv_next(&r, &t, &q, err);
        if (st == PLANT_CSV_OK) {
            ++*rows;
        }
    }
    fclose(f);
    return st;
}

static void test_good_file(void **state)
{
    (void)state;
    const char *text = "t,q_cmd\r\n0,95.64\r\n\n 2.5 , 120 \n2.5,0\n10,0";
    FILE *f = fmemopen((void *)(uintptr_t)text, strlen(text), "r");
    assert_non_null(f);
    plant_csv_reader_t r;
    tank_error_t err;
    assert_int_equal(plant_csv_reader_init(&r, f, "cmds.csv", &err), PLANT_CSV_OK);
    const double expected[4][2] = {{0.0, 95.64}, {2.5, 120.0}, {2.5, 0.0}, {10.0, 0.0}};
    for (unsigned k = 0; k < 4; ++k) {
        double t = -1.0;
        double q = -1.0;
        assert_int_equal(plant_csv_next(&r, &t, &q, &err), PLANT_CSV_OK);
        assert_double_near(t, expected[k][0], 0.0);
        assert_double_near(q, expected[k][1], 0.0);
    }
    double t;
    double q;
    assert_int_equal(plant_csv_next(&r, &t, &q, &err), PLANT_CSV_END);
    fclose(f);
}

static void expect_error(const char *text, plant_csv_status_t status, const char *msg)
{
    unsigned rows;
    tank_error_t err;
    assert_int_equal(read_all(text, &rows, &err), status);
    char shown[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
    assert_string_equal(tank_error_format(&err, shown, sizeof shown), msg);
    assert_string_equal(err.file, "cmds.csv");
    assert_true(err.line >= 1);
}

static void test_malformed(void **state)
{
    (void)state;
    expect_error("time,flow\n0,1\n", PLANT_CSV_ERR_HEADER,
                 "cmds.csv:1: bad header; expected the first line to be 't,q_cmd'");
    expect_error("", PLANT_CSV_ERR_HEADER, "cmds.csv:1: bad header; expected the first line to be 't,q_cmd'");
    expect_error("t,q_cmd\n", PLANT_CSV_ERR_EMPTY,
                 "cmds.csv:1: no command rows after the header; expected 't,q_cmd' rows");
    expect_error("t,q_cmd\n0,1\n1,abc\n", PLANT_CSV_ERR_SYNTAX,
                 "cmds.csv:3: not a number; expected two comma-separated numbers 't,q_cmd'");
    expect_error("t,q_cmd\n0,1\n1;2\n", PLANT_CSV_ERR_SYNTAX,
                 "cmds.csv:3: expected two comma-separated numbers 't,q_cmd'");
    expect_error("t,q_cmd\n0,1,2\n", PLANT_CSV_ERR_SYNTAX,
                 "cmds.csv:2: expected two comma-separated numbers 't,q_cmd'");
    expect_error("t,q_cmd\n0,1\n2,1\n1.5,1\n", PLANT_CSV_ERR_TIME,
                 "cmds.csv:4: t = 1.5 s is before the previous row's 2 s; t must not decrease");
    expect_error("t,q_cmd\n1,1\n", PLANT_CSV_ERR_TIME,
                 "cmds.csv:2: t = 1 s: the first row must be at t = 0 s");
    expect_error("t,q_cmd\n0,1\nnan,1\n", PLANT_CSV_ERR_TIME,
                 "cmds.csv:3: t = nan s: expected a finite time >= 0 s");
    expect_error("t,q_cmd\n0,-3\n", PLANT_CSV_ERR_COMMAND,
                 "cmds.csv:2: q_cmd = -3 cm^3/s: expected a finite flow >= 0 cm^3/s");
    expect_error("t,q_cmd\n0,1\n\n5,NaN\n", PLANT_CSV_ERR_COMMAND,
                 "cmds.csv:4: q_cmd = nan cm^3/s: expected a finite flow >= 0 cm^3/s");
}

static void test_writer(void **state)
{
    (void)state;
    char buf[512];
    FILE *f = fmemopen(buf, sizeof(buf), "w");
    assert_non_null(f);
    assert_int_equal(plant_csv_write_header(f), PLANT_CSV_OK);
    const plant_csv_state_t s = {
        .t_s = 0.01, .h1_cm = 13.6, .h2_cm = 9.0, .q_pump_cm3s = 95.64, .overflow2 = true};
    assert_int_equal(plant_csv_write_state(f, &s), PLANT_CSV_OK);
    fclose(f);
    assert_string_equal(buf,
                        "t,h1,h2,q_pump,q12,spilled1,spilled2,q_cmd,qd1,qd2,overflow1,overflow2,dry1,dry2\n"
                        "0.01,13.6,9,95.640000000000001,0,0,0,0,0,0,0,1,0,0\n");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_good_file),
        cmocka_unit_test(test_malformed),
        cmocka_unit_test(test_writer),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
