/* fuzzy_eval_main in-process on memory streams: good lines, bad lines (reported with their number, the run
 * continues, status 1), warnings, options and a bad .fis file. */
#include "test_util.h"

#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fis.h"
#include "fuzzy.h"
#include "fuzzy_eval.h"

#define FIS_PATH TANK_FIS_DIR "/fuzzy_pid.fis"

typedef struct {
    int rc;
    char *out;
    char *err;
} run_t;

static run_t run(const char *input, int argc, const char **argv)
{
    run_t r = {0};
    size_t out_len = 0;
    size_t err_len = 0;
    FILE *in = fmemopen((void *)(uintptr_t)input, strlen(input), "r");
    FILE *out = open_memstream(&r.out, &out_len);
    FILE *err = open_memstream(&r.err, &err_len);
    assert_non_null(in);
    assert_non_null(out);
    assert_non_null(err);
    r.rc = fuzzy_eval_main(argc, (char **)(uintptr_t)argv, in, out, err);
    assert_int_equal(fclose(in), 0);
    assert_int_equal(fclose(out), 0);
    assert_int_equal(fclose(err), 0);
    return r;
}

static void run_free(run_t *r)
{
    free(r->out);
    free(r->err);
}

static void expect_line(const char *line, const double *want, size_t n)
{
    const char *s = line;
    for (size_t i = 0; i < n; i++) {
        char *end = NULL;
        const double v = strtod(s, &end);
        assert_true(end != s);
        assert_double_near(v, want[i], 1e-8 * fmax(1.0, fabs(want[i]))); /* %.9g */
        s = end;
    }
}

static void test_good_and_bad_lines(void **state)
{
    (void)state;
    static fuzzy_config_t cfg;
    static fuzzy_t f;
    tank_error_t ferr;
    assert_int_equal(fis_load_file(FIS_PATH, &cfg, &ferr), FIS_OK);
    assert_int_equal(fuzzy_init(&f, &cfg, NULL), FUZZY_OK);
    const char *argv[] = {"fuzzy-eval", "--fis", FIS_PATH};
    run_t r = run("0 0\n"
                  "0.25, -0.05\n"
                  "abc 1\n"
                  "1 2 3\n"
                  "\n"
                  "# comment\n"
                  "   -0.5\t0.1\n"
                  "nan 0\n"
                  "5 0\n",
                  3, argv);
    assert_int_equal(r.rc, 1);
    const double in[4][2] = {{0.0, 0.0}, {0.25, -0.05}, {-0.5, 0.1}, {5.0, 0.0}};
    char *line = r.out;
    for (size_t k = 0; k < 4; k++) {
        fuzzy_result_t res;
        assert_int_equal(fuzzy_evaluate(&f, in[k], 2, &res), FUZZY_OK);
        assert_non_null(line);
        expect_line(line, res.outputs, 3);
        line = strchr(line, '\n');
        assert_non_null(line);
        line++;
    }
    assert_string_equal(line, "");
    assert_non_null(strstr(r.err, "line 3: 'abc' is not a number"));
    assert_non_null(strstr(r.err, "line 4: expected 2 numbers (one per FIS input), got 3"));
    assert_non_null(strstr(r.err, "line 8: value 1 is not a finite number"));
    assert_non_null(strstr(r.err, "line 9: warning: input 1 (E) = 5 outside [-0.5 0.5], clamped"));
    assert_null(strstr(r.err, "line 1:"));
    run_free(&r);

    r = run("0 0\n0.1 0.1", 3, argv); /* last line without newline */
    assert_int_equal(r.rc, 0);
    assert_string_equal(r.err, "");
    assert_non_null(strchr(strchr(r.out, '\n') + 1, '\n'));
    run_free(&r);
}

static void write_file(char *path, const char *text)
{
    const int fd = mkstemp(path);
    assert_true(fd >= 0);
    const size_t n = strlen(text);
    assert_int_equal(write(fd, text, n), (ssize_t)n);
    assert_int_equal(close(fd), 0);
}

static void test_no_rule_warning(void **state)
{
    (void)state;
    char path[] = "/tmp/test_alg_fuzzy_eval_XXXXXX";
    write_file(path, "[System]\nName='gap'\nType='mamdani'\nNumInputs=1\nNumOutputs=1\nNumRules=1\n"
                     "[Input1]\nName='x'\nRange=[0 1]\nNumMFs=1\nMF1='low':'trimf',[0 0.2 0.4]\n"
                     "[Output1]\nName='y'\nRange=[0 10]\nNumMFs=1\nMF1='a':'trimf',[0 2 4]\n"
                     "[Rules]\n1, 1 (1) : 1\n");
    const char *argv[] = {"fuzzy-eval", "--fis", path, "--resolution", "1001"};
    run_t r = run("0.8\n0.2\n", 5, argv);
    assert_int_equal(r.rc, 0);
    assert_non_null(strstr(r.err, "line 1: warning: no rule fired for output 1 (y); output is mid-range 5"));
    assert_true(strncmp(r.out, "5\n2\n", 4) == 0);
    run_free(&r);
    assert_int_equal(unlink(path), 0);
}

static void test_exact_option(void **state)
{
    (void)state;
    char path[] = "/tmp/test_alg_fuzzy_eval_XXXXXX";
    write_file(path, "[System]\nName='tri'\nType='mamdani'\nNumInputs=1\nNumOutputs=1\nNumRules=1\n"
                     "[Input1]\nName='x'\nRange=[0 1]\nNumMFs=1\nMF1='all':'trapmf',[-1 -1 2 2]\n"
                     "[Output1]\nName='y'\nRange=[0 10]\nNumMFs=1\nMF1='a':'trimf',[0 0 3]\n"
                     "[Rules]\n1, 1 (1) : 1\n");
    /* The triangle's centroid is exactly 1; MATLAB's 101-point grid gives 1.0303... */
    const char *exact[] = {"fuzzy-eval", "--fis", path, "--exact"};
    run_t r = run("0.5\n", 4, exact);
    assert_int_equal(r.rc, 0);
    assert_string_equal(r.out, "1\n");
    run_free(&r);
    const char *sampled[] = {"fuzzy-eval", "--fis", path};
    r = run("0.5\n", 3, sampled);
    assert_int_equal(r.rc, 0);
    assert_true(strcmp(r.out, "1\n") != 0);
    run_free(&r);
    assert_int_equal(unlink(path), 0);
    char gpath[] = "/tmp/test_alg_fuzzy_eval_XXXXXX";
    write_file(gpath, "[System]\nName='g'\nType='mamdani'\nNumInputs=1\nNumOutputs=1\nNumRules=1\n"
                      "[Input1]\nName='x'\nRange=[0 1]\nNumMFs=1\nMF1='all':'trapmf',[-1 -1 2 2]\n"
                      "[Output1]\nName='y'\nRange=[0 10]\nNumMFs=1\nMF1='a':'gaussmf',[1 5]\n"
                      "[Rules]\n1, 1 (1) : 1\n");
    const char *gauss[] = {"fuzzy-eval", "--fis", gpath, "--exact"};
    r = run("0.5\n", 4, gauss);
    assert_int_equal(r.rc, 2);
    assert_non_null(strstr(r.err, "gaussmf"));
    run_free(&r);
    assert_int_equal(unlink(gpath), 0);
}

/* The fast output formatting must print what printf's %.*g prints: each --digits D output against
 * snprintf of the same value read back from the --digits 17 run (which printf formats itself). */
static void test_digits_match_printf(void **state)
{
    (void)state;
    enum { N = 3000 };
    static char input[N * 40];
    size_t pos = 0;
    srand(5);
    for (int i = 0; i < N; i++) {
        const double e = 1.2 * rand() / RAND_MAX - 0.6;
        const double ce = 0.24 * rand() / RAND_MAX - 0.12;
        pos += (size_t)snprintf(input + pos, sizeof input - pos, "%.6f %.6f\n", e, ce);
    }
    const char *full[] = {"fuzzy-eval", "--fis", FIS_PATH, "--digits", "17"};
    run_t ref = run(input, 5, full);
    assert_int_equal(ref.rc, 0);
    static const char *const digit_args[] = {"1", "3", "6", "9", "12", "15"};
    for (size_t d = 0; d < sizeof digit_args / sizeof digit_args[0]; d++) {
        const char *argv[] = {"fuzzy-eval", "--fis", FIS_PATH, "--digits", digit_args[d]};
        run_t r = run(input, 5, argv);
        assert_int_equal(r.rc, 0);
        const int digits = atoi(digit_args[d]);
        const char *a = ref.out;
        const char *b = r.out;
        for (int k = 0; k < 3 * N; k++) {
            char *end = NULL;
            const double v = strtod(a, &end);
            assert_true(end != a);
            a = end;
            char want[64];
            snprintf(want, sizeof want, "%.*g", digits, v);
            while (*b == ' ' || *b == '\n') {
                b++;
            }
            const size_t len = strcspn(b, " \n");
            if (len != strlen(want) || strncmp(b, want, len) != 0) {
                fail_msg("--digits %d: value %.17g printed as '%.*s', printf gives '%s'", digits, v, (int)len,
                         b, want);
            }
            b += len;
        }
        run_free(&r);
    }
    run_free(&ref);
}

static void test_options_and_bad_fis(void **state)
{
    (void)state;
    const char *help[] = {"fuzzy-eval", "--help"};
    run_t r = run("", 2, help);
    assert_int_equal(r.rc, 0);
    assert_non_null(strstr(r.out, "--fis FILE"));
    run_free(&r);

    const char *none[] = {"fuzzy-eval"};
    r = run("", 1, none);
    assert_int_equal(r.rc, 2);
    assert_non_null(strstr(r.err, "--fis FILE is required"));
    run_free(&r);

    const char *unknown[] = {"fuzzy-eval", "--fis", FIS_PATH, "--bogus"};
    r = run("", 4, unknown);
    assert_int_equal(r.rc, 2);
    assert_non_null(strstr(r.err, "unknown or incomplete option '--bogus'"));
    run_free(&r);

    const char *res[] = {"fuzzy-eval", "--fis", FIS_PATH, "--resolution", "2"};
    r = run("", 5, res);
    assert_int_equal(r.rc, 2);
    assert_non_null(strstr(r.err, "--resolution 2"));
    run_free(&r);

    char path[] = "/tmp/test_alg_fuzzy_eval_XXXXXX";
    write_file(path, "[System]\nName='x'\nType='mamdani'\nNumInputs=1\nNumOutputs=1\nNumRules=1\n[Input1]\n"
                     "Range=[0 1 2]\n");
    const char *bad[] = {"fuzzy-eval", "--fis", path};
    r = run("0\n", 3, bad);
    assert_int_equal(r.rc, 2);
    char want[128];
    snprintf(want, sizeof want, "%s:8: Range=[0 1 2]: expected [min max]", path);
    assert_non_null(strstr(r.err, want));
    run_free(&r);
    assert_int_equal(unlink(path), 0);

    const char *missing[] = {"fuzzy-eval", "--fis", "/nonexistent.fis"};
    r = run("0\n", 3, missing);
    assert_int_equal(r.rc, 2);
    assert_non_null(strstr(r.err, "cannot open"));
    run_free(&r);
}

static void test_overlong_line(void **state)
{
    (void)state;
    static char input[FUZZY_EVAL_MAX_LINE * 2 + 32];
    memset(input, '1', FUZZY_EVAL_MAX_LINE * 2);
    snprintf(input + FUZZY_EVAL_MAX_LINE * 2, 32, "\n0 0\n");
    const char *argv[] = {"fuzzy-eval", "--fis", FIS_PATH};
    run_t r = run(input, 3, argv);
    assert_int_equal(r.rc, 1);
    assert_non_null(strstr(r.err, "line 1: longer than"));
    assert_non_null(strchr(r.out, '\n')); /* line 2 still evaluated */
    assert_null(strstr(r.err, "line 2"));
    run_free(&r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_good_and_bad_lines),  cmocka_unit_test(test_no_rule_warning),
        cmocka_unit_test(test_exact_option),        cmocka_unit_test(test_digits_match_printf),
        cmocka_unit_test(test_options_and_bad_fis), cmocka_unit_test(test_overlong_line),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
