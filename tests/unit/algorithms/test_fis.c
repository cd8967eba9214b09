/* .fis loader: the shipped file, a file using every supported feature, and many malformations (each must
 * name the right line and say what was expected). */
#include "test_util.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fis.h"

static const char GOOD[] = "[System]\n"
                           "Name='demo'\n"
                           "Type='mamdani'\n"
                           "Version=2.0\n"
                           "NumInputs=2\n"
                           "NumOutputs=2\n"
                           "NumRules=3\n"
                           "AndMethod='prod'\n"
                           "OrMethod='probor'\n"
                           "ImpMethod='prod'\n"
                           "AggMethod='sum'\n"
                           "DefuzzMethod='bisector'\n"
                           "\n"
                           "% a comment\n"
                           "[Input1]\n"
                           "Name='level'\n"
                           "Range=[0 30]\n"
                           "NumMFs=3\n"
                           "MF1='low':'trapmf',[0 0 5 10]\n"
                           "MF2='mid':'trimf',[5 15 25]\n"
                           "MF3='high':'gaussmf',[4 30]\n"
                           "\n"
                           "[Input2]\n"
                           "Name='rate'\n"
                           "Range=[-1, 1]\n"
                           "NumMFs=2\n"
                           "MF1='down':'trimf',[-1 -1 1]\n"
                           "MF2='up':'trimf',[-1 1 1]\n"
                           "\n"
                           "[Output1]\n"
                           "Name='flow'\n"
                           "Range=[0 300]\n"
                           "NumMFs=2\n"
                           "MF2='big':'trimf',[150 300 300]\n"
                           "MF1='small':'trimf',[0 0 150]\n"
                           "\n"
                           "[Output2]\n"
                           "Name='alarm'\n"
                           "Range=[0 1]\n"
                           "NumMFs=1\n"
                           "MF1='on':'trimf',[0 1 1]\n"
                           "\n"
                           "[Rules]\n"
                           "1 0, 2 0 (1) : 1\n"
                           "-1 2, 1 1 (0.5) : 2\n"
                           "3 -1, -2 0 (0.25) : 1\n";

static void test_good_file_every_feature(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    tank_error_t err;
    assert_int_equal(fis_parse_string(GOOD, &c, &err), FIS_OK);
    assert_string_equal(c.name, "demo");
    assert_int_equal(c.num_inputs, 2);
    assert_int_equal(c.num_outputs, 2);
    assert_int_equal(c.num_rules, 3);
    assert_int_equal(c.and_method, FUZZY_AND_PROD);
    assert_int_equal(c.or_method, FUZZY_OR_PROBOR);
    assert_int_equal(c.imp_method, FUZZY_IMP_PROD);
    assert_int_equal(c.agg_method, FUZZY_AGG_SUM);
    assert_int_equal(c.defuzz_method, FUZZY_DEFUZZ_BISECTOR);
    assert_int_equal(c.resolution, FUZZY_DEFAULT_RESOLUTION);
    assert_string_equal(c.inputs[0].name, "level");
    assert_double_near(c.inputs[0].max, 30.0, 0.0);
    assert_int_equal(c.inputs[0].mfs[0].kind, FUZZY_MF_TRAPEZOID);
    assert_double_near(c.inputs[0].mfs[0].params[3], 10.0, 0.0);
    assert_int_equal(c.inputs[0].mfs[2].kind, FUZZY_MF_GAUSSIAN);
    assert_double_near(c.inputs[0].mfs[2].params[0], 4.0, 0.0);
    assert_double_near(c.inputs[1].min, -1.0, 0.0); /* "[-1, 1]" with a comma */
    assert_string_equal(c.outputs[0].mfs[0].name, "small");
    assert_string_equal(c.outputs[0].mfs[1].name, "big"); /* MFs may come in any order */
    assert_int_equal(c.rules[0].antecedent[1], 0);
    assert_int_equal(c.rules[1].antecedent[0], -1);
    assert_int_equal(c.rules[1].connective, FUZZY_CONN_OR);
    assert_double_near(c.rules[1].weight, 0.5, 0.0);
    assert_int_equal(c.rules[2].consequent[0], -2);
    assert_double_near(c.rules[2].weight, 0.25, 0.0);
    static fuzzy_t f;
    assert_int_equal(fuzzy_init(&f, &c, NULL), FUZZY_OK);
}

static void test_shipped_fuzzy_pid_file(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    tank_error_t err;
    const fis_status_t st = fis_load_file(TANK_FIS_DIR "/fuzzy_pid.fis", &c, &err);
    if (st != FIS_OK) {
        fail_msg("fuzzy_pid.fis:%u: %s", err.line, err.message);
    }
    assert_string_equal(err.message, "");
    assert_int_equal(c.num_inputs, 2);
    assert_int_equal(c.num_outputs, 3);
    assert_int_equal(c.num_rules, 25);
    assert_string_equal(c.inputs[0].name, "E");
    assert_string_equal(c.inputs[1].name, "CE");
    assert_string_equal(c.outputs[0].name, "Kp");
    assert_string_equal(c.outputs[1].name, "Ki");
    assert_string_equal(c.outputs[2].name, "Kd");
    assert_int_equal(c.defuzz_method, FUZZY_DEFUZZ_CENTROID);
    /* Kp and Kd: the paper's Table III (output index = clamp(iE + iCE) on -2..2) for E >= 0; the rows
     * E < 0 mirror E > 0 (index = clamp(-iE - iCE)), so a falling step is braked like a rising one. */
    for (size_t r = 0; r < 25; r++) {
        const int ie = c.rules[r].antecedent[0] - 3;
        const int ice = c.rules[r].antecedent[1] - 3;
        int k = ie >= 0 ? ie + ice : -ie - ice;
        k = k < -2 ? -2 : (k > 2 ? 2 : k);
        assert_int_equal(c.rules[r].consequent[0], k + 3);
        assert_int_equal(c.rules[r].consequent[2], k + 3);
        assert_true(c.outputs[1].min > 0.0); /* Ki never scheduled to 0 */
    }
}

typedef struct {
    const char *what;
    const char *text;
    unsigned line;
    const char *needle;
} bad_case_t;

#define SYS                                                                                                  \
    "[System]\nName='x'\nType='mamdani'\nNumInputs=1\nNumOutputs=1\nNumRules=1\nAndMethod='min'\n"           \
    "OrMethod='max'\nImpMethod='min'\nAggMethod='max'\nDefuzzMethod='centroid'\n"
/* SYS is lines 1-11; SYS2 the same with NumRules=2. */
#define SYS2                                                                                                 \
    "[System]\nName='x'\nType='mamdani'\nNumInputs=1\nNumOutputs=1\nNumRules=2\nAndMethod='min'\n"           \
    "OrMethod='max'\nImpMethod='min'\nAggMethod='max'\nDefuzzMethod='centroid'\n"
#define IN1 "[Input1]\nName='a'\nRange=[0 1]\nNumMFs=1\nMF1='m':'trimf',[0 0.5 1]\n" /* 5 lines */
#define OUT1 "[Output1]\nName='b'\nRange=[0 1]\nNumMFs=1\nMF1='n':'trimf',[0 0.5 1]\n"
#define RULES "[Rules]\n1, 1 (1) : 1\n"

static const bad_case_t BAD[] = {
    {"empty file", "", 0, "no [System]"},
    {"content before System", "Name='x'\n[System]\n", 1, "outside any section"},
    {"section before System", "[Input1]\n", 1, "before [System]"},
    {"unknown section", SYS "[Foo]\n", 12, "unknown section"},
    {"unterminated header", SYS "[Input1\n", 12, "section header"},
    {"sugeno", "[System]\nType='sugeno'\n", 2, "only 'mamdani'"},
    {"unknown system key", "[System]\nColour='red'\n", 2, "unknown key 'Colour'"},
    {"bad method", "[System]\nAndMethod='avg'\n", 2, "'min', 'prod'"},
    {"unquoted method", "[System]\nDefuzzMethod=centroid\n", 2, "expected one of"},
    {"bad count", "[System]\nNumInputs=9\n", 2, "1..8"},
    {"count not a number", "[System]\nNumRules=many\n", 2, "integer"},
    {"missing NumRules", "[System]\nType='mamdani'\nNumInputs=1\nNumOutputs=1\n[Input1]\n", 1, "NumRules"},
    {"missing Type", "[System]\nNumInputs=1\nNumOutputs=1\nNumRules=1\n[Input1]\n", 1, "Type"},
    {"no equals sign", SYS "[Input1]\nName 'a'\n", 13, "Key=Value"},
    {"input index too big", SYS "[Input2]\n", 12, "Input1..Input1"},
    {"duplicate input", SYS IN1 "[Input1]\n", 17, "appears twice"},
    {"bad range", SYS "[Input1]\nName='a'\nRange=[1 0]\n", 14, "min < max"},
    {"range one number", SYS "[Input1]\nName='a'\nRange=[1]\n", 14, "[min max]"},
    {"MF before NumMFs", SYS "[Input1]\nName='a'\nMF1='m':'trimf',[0 1 2]\n", 14, "NumMFs must come first"},
    {"MF index beyond NumMFs", SYS "[Input1]\nNumMFs=1\nMF2='m':'trimf',[0 1 2]\n", 14, "MF1..MF1"},
    {"unknown MF type", SYS "[Input1]\nNumMFs=1\nMF1='m':'sigmf',[1 2]\n", 14, "'sigmf' not supported"},
    {"wrong parameter count", SYS "[Input1]\nNumMFs=1\nMF1='m':'trimf',[0 1]\n", 14,
     "takes 3 parameters, got 2"},
    {"unordered trimf", SYS "[Input1]\nNumMFs=1\nMF1='m':'trimf',[0 2 1]\n", 14, "non-decreasing"},
    {"gaussmf sigma 0", SYS "[Input1]\nNumMFs=1\nMF1='m':'gaussmf',[0 1]\n", 14, "sigma > 0"},
    {"parameter not a number", SYS "[Input1]\nNumMFs=1\nMF1='m':'trimf',[0 x 1]\n", 14, "[3 numbers]"},
    {"MF name unquoted", SYS "[Input1]\nNumMFs=1\nMF1=m:'trimf',[0 1 2]\n", 14, "quoted name"},
    {"MF defined twice", SYS "[Input1]\nNumMFs=1\nMF1='m':'trimf',[0 1 2]\nMF1='m':'trimf',[0 1 2]\n", 15,
     "defined twice"},
    {"unknown variable key", SYS "[Input1]\nWidth=3\n", 13, "unknown key 'Width'"},
    {"missing MF", SYS "[Input1]\nName='a'\nRange=[0 1]\nNumMFs=2\nMF1='m':'trimf',[0 0.5 1]\n" OUT1 RULES,
     12, "MF2 is missing"},
    {"missing output section", SYS IN1 RULES, 17, "[Output1] is missing"},
    {"missing input section at end", SYS OUT1, 0, "[Input1] is missing"},
    {"missing Range", SYS "[Input1]\nName='a'\nNumMFs=1\nMF1='m':'trimf',[0 0.5 1]\n" OUT1 RULES, 12,
     "Name, Range and NumMFs"},
    {"no rules section", SYS IN1 OUT1, 0, "no [Rules]"},
    {"too few rules", SYS IN1 OUT1 "[Rules]\n", 22, "0 rules but NumRules=1"},
    {"too many rules", SYS IN1 OUT1 RULES "1, 1 (1) : 1\n", 24, "more rules than NumRules"},
    {"rule index out of range", SYS IN1 OUT1 "[Rules]\n2, 1 (1) : 1\n", 23, "allowed -1..1"},
    {"rule output out of range", SYS IN1 OUT1 "[Rules]\n1, -3 (1) : 1\n", 23, "output 1 index -3"},
    {"rule without comma", SYS IN1 OUT1 "[Rules]\n1 1 (1) : 1\n", 23, "more than NumInputs"},
    {"rule missing weight", SYS IN1 OUT1 "[Rules]\n1, 1 : 1\n", 23, "output MF indices"},
    /* Both sides of a rule are read by one function: each message, word for word, for each side. */
    {"rule input not a number", SYS IN1 OUT1 "[Rules]\nx, 1 (1) : 1\n", 23,
     "rule 'x, 1 (1) : 1': expected 1 input MF indices then ','"},
    {"rule output not a number", SYS IN1 OUT1 "[Rules]\n1, x (1) : 1\n", 23,
     "rule '1, x (1) : 1': expected 1 output MF indices then '(weight)'"},
    {"rule too many outputs", SYS IN1 OUT1 "[Rules]\n1, 1 1 (1) : 1\n", 23,
     "rule '1, 1 1 (1) : 1': more than NumOutputs=1 output indices"},
    {"rule too many inputs", SYS IN1 OUT1 "[Rules]\n1 1, 1 (1) : 1\n", 23,
     "rule '1 1, 1 (1) : 1': more than NumInputs=1 input indices before ','"},
    {"rule no inputs", SYS IN1 OUT1 "[Rules]\n, 1 (1) : 1\n", 23,
     "rule ', 1 (1) : 1': 0 input indices, expected NumInputs=1"},
    {"rule no outputs", SYS IN1 OUT1 "[Rules]\n1, (1) : 1\n", 23,
     "rule '1, (1) : 1': 0 output indices, expected NumOutputs=1"},
    {"rule input index message", SYS IN1 OUT1 "[Rules]\n-2, 1 (1) : 1\n", 23,
     "rule '-2, 1 (1) : 1': input 1 index -2, allowed -1..1 (0 = not used)"},
    {"rule bad weight", SYS IN1 OUT1 "[Rules]\n1, 1 (2) : 1\n", 23, "weight in [0, 1]"},
    {"rule no close paren", SYS IN1 OUT1 "[Rules]\n1, 1 (1 : 1\n", 23, "')'"},
    {"rule no connective", SYS IN1 OUT1 "[Rules]\n1, 1 (1)\n", 23, "': 1' (AND)"},
    {"rule bad connective", SYS IN1 OUT1 "[Rules]\n1, 1 (1) : 3\n", 23, "1 (AND) or 2 (OR)"},
    {"rule all zero", SYS IN1 OUT1 "[Rules]\n0, 1 (1) : 1\n", 23, "at least one antecedent"},
    {"second System", SYS "[System]\n", 12, "second [System]"},
    /* Bad files that used to load (issue 11, defect 6). */
    {"range width overflows", SYS "[Input1]\nName='a'\nRange=[-1.7e308 1.7e308]\n", 14,
     "Range=[-1.7e308 1.7e308]: expected [min max] with min < max, both within +-1e+12"},
    {"range nan", SYS "[Input1]\nName='a'\nRange=[nan 1]\n", 14, "expected [min max]"},
    {"range inf", SYS "[Input1]\nName='a'\nRange=[0 inf]\n", 14, "expected [min max]"},
    {"MF parameter huge", SYS "[Input1]\nNumMFs=1\nMF1='m':'trimf',[-1e300 0 1e300]\n", 14,
     "MF1: 'trimf' parameters: allowed: each within +-1e+12, first < last (a width > 0)"},
    {"MF parameter inf", SYS "[Input1]\nNumMFs=1\nMF1='m':'gaussmf',[1 -inf]\n", 14, "[2 numbers]"},
    {"MF zero width", SYS "[Input1]\nNumMFs=1\nMF1='m':'trapmf',[0.5 0.5 0.5 0.5]\n", 14, "a width > 0"},
    {"gaussmf sigma huge", SYS "[Input1]\nNumMFs=1\nMF1='m':'gaussmf',[1e13 0]\n", 14, "within +-1e+12"},
    {"output MF outside its range",
     SYS IN1 "[Output1]\nName='b'\nRange=[0 1]\nNumMFs=1\nMF1='n':'trimf',[1 2 3]\n" RULES, 21,
     "[Output1] MF1 is zero everywhere in Range=[0 1] (line 19)"},
    {"input MF outside its range",
     SYS "[Input1]\nName='a'\nRange=[0 1]\nNumMFs=1\nMF1='m':'trimf',[-2 -1 0]\n" OUT1 RULES, 16,
     "[Input1] MF1 is zero everywhere in Range=[0 1]"},
    {"gaussmf far outside",
     SYS IN1 "[Output1]\nName='b'\nRange=[0 1]\nNumMFs=1\nMF1='n':'gaussmf',[0.1 1.5]\n" RULES, 21,
     "zero everywhere"},
    {"all rule weights 0", SYS IN1 OUT1 "[Rules]\n1, 1 (0) : 1\n", 22,
     "no rule of weight > 0 sets [Output1] 'b'"},
    {"NumMFs redefined",
     SYS "[Input1]\nName='a'\nRange=[0 1]\nNumMFs=2\nMF1='m':'trimf',[0 0.5 1]\nNumMFs=1\n", 17,
     "NumMFs given twice (first at line 15); allowed: each key once per section"},
    {"Range redefined", SYS "[Input1]\nRange=[0 1]\nRange=[0 2]\n", 14,
     "Range given twice (first at line 13)"},
    {"NumInputs redefined", SYS "NumInputs=2\n", 12, "NumInputs given twice (first at line 4)"},
    {"duplicate rule", SYS2 IN1 OUT1 "[Rules]\n1, 1 (1) : 1\n1, 1 (0.5) : 2\n", 24,
     "same antecedent as rule 1 (line 23)"},
    {"weight nan", SYS IN1 OUT1 "[Rules]\n1, 1 (nan) : 1\n", 23, "weight in [0, 1]"},
    {"control character", SYS "\x1b[2J\n", 12, "control character 0x1b (not a text file)"},
    {"name too long", "[System]\nName='abcdefghijklmnopqrstuvwxyz0123456789'\n", 2, "quoted name"},
};

static void test_malformed_files(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    for (size_t i = 0; i < sizeof BAD / sizeof BAD[0]; i++) {
        tank_error_t err = {.line = 99999};
        const fis_status_t st = fis_parse_string(BAD[i].text, &c, &err);
        if (st != FIS_ERR_PARSE || err.line != BAD[i].line || strstr(err.message, BAD[i].needle) == NULL ||
            err.file[0] != '\0') {
            fail_msg("case '%s': status %d file '%s' line %u message '%s'; expected no file, line %u "
                     "containing '%s'",
                     BAD[i].what, (int)st, err.file, err.line, err.message, BAD[i].line, BAD[i].needle);
        }
    }
    print_message("%zu malformed .fis cases rejected with the expected line and message\n",
                  sizeof BAD / sizeof BAD[0]);
}

static void test_minimal_good_and_long_line(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    tank_error_t err;
    assert_int_equal(fis_parse_string(SYS IN1 OUT1 RULES, &c, &err), FIS_OK);
    char text[FIS_MAX_LINE + 64];
    memset(text, 'x', sizeof text);
    memcpy(text, "[System]\n", 9);
    text[sizeof text - 1] = '\0';
    assert_int_equal(fis_parse_string(text, &c, &err), FIS_ERR_PARSE);
    assert_int_equal(err.line, 2);
    assert_non_null(strstr(err.message, "longer than"));
    /* The limit exactly: a comment line of FIS_MAX_LINE characters loads, one more character does not
     * (from text and from a stream alike, and the line numbers after a long line stay right). */
    static const char rest[] = SYS IN1 OUT1 RULES;
    static char edge[FIS_MAX_LINE + 2 + sizeof rest];
    for (size_t extra = 0; extra < 2; extra++) {
        const size_t n = FIS_MAX_LINE + extra;
        memset(edge, '%', n);
        edge[n] = '\n';
        memcpy(edge + n + 1, rest, sizeof rest);
        const fis_status_t want = extra == 0 ? FIS_OK : FIS_ERR_PARSE;
        assert_int_equal(fis_parse_string(edge, &c, &err), want);
        FILE *f = fmemopen(edge, strlen(edge), "r");
        assert_non_null(f);
        assert_int_equal(fis_parse_stream(f, &c, &err), want);
        assert_int_equal(fclose(f), 0);
        assert_int_equal(err.line, extra == 0 ? 0 : 1);
    }
}

static void test_defuzz_mode_key(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    tank_error_t err;
    assert_int_equal(fis_parse_string(SYS IN1 OUT1 RULES, &c, &err), FIS_OK);
    assert_int_equal(c.defuzz_mode, FUZZY_DEFUZZ_MODE_SAMPLED);
    assert_int_equal(fis_parse_string(SYS "DefuzzMode='exact'\n" IN1 OUT1 RULES, &c, &err), FIS_OK);
    assert_int_equal(c.defuzz_mode, FUZZY_DEFUZZ_MODE_EXACT);
    assert_int_equal(fis_parse_string(SYS "DefuzzMode='sampled'\n" IN1 OUT1 RULES, &c, &err), FIS_OK);
    assert_int_equal(c.defuzz_mode, FUZZY_DEFUZZ_MODE_SAMPLED);
    assert_int_equal(fis_parse_string(SYS "DefuzzMode='fast'\n" IN1 OUT1 RULES, &c, &err), FIS_ERR_PARSE);
    assert_int_equal(err.line, 12);
    assert_non_null(strstr(err.message, "DefuzzMode"));
    assert_non_null(strstr(err.message, "exact"));
}

static void test_io_errors(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    tank_error_t err;
    assert_int_equal(fis_load_file("/nonexistent/dir/x.fis", &c, &err), FIS_ERR_IO);
    assert_int_equal(err.line, 0);
    assert_string_equal(err.file, "/nonexistent/dir/x.fis");
    assert_int_equal(err.sys_errno, ENOENT);
    assert_non_null(strstr(err.message, "cannot open"));
    char text[TANK_ERROR_FILE_MAX + TANK_ERROR_MESSAGE_MAX + 16];
    assert_non_null(
        strstr(tank_error_format(&err, text, sizeof text), "/nonexistent/dir/x.fis: cannot open: "));
    /* A parse error of a file names the file and the line. */
    char path[] = "/tmp/test_fis_XXXXXX";
    const int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *bad = fdopen(fd, "w");
    assert_non_null(bad);
    assert_true(fputs("[System]\nType='sugeno'\n", bad) >= 0);
    assert_int_equal(fclose(bad), 0);
    assert_int_equal(fis_load_file(path, &c, &err), FIS_ERR_PARSE);
    assert_string_equal(err.file, path);
    assert_int_equal(err.line, 2);
    assert_int_equal(err.sys_errno, 0);
    assert_int_equal(unlink(path), 0);
    assert_string_equal(fis_strerror(FIS_ERR_PARSE), "malformed or unsupported .fis content");
    assert_string_equal(fis_strerror((fis_status_t)99), "unknown fis status");
    assert_int_equal(fis_parse_string(NULL, &c, &err), FIS_ERR_NULL);
    assert_int_equal(fis_load_file(NULL, &c, &err), FIS_ERR_NULL);
    /* Reading is bounded: /dev/zero (it used to hang), a directory. */
    assert_int_equal(fis_load_file("/dev/zero", &c, &err), FIS_ERR_PARSE);
    assert_string_equal(
        tank_error_format(&err, text, sizeof text),
        "/dev/zero:1: control character 0x00 (not a text file); allowed: text, tabs and line ends");
    assert_int_equal(fis_load_file("/", &c, &err), FIS_ERR_IO);
    assert_string_equal(tank_error_format(&err, text, sizeof text), "/: cannot read: Is a directory");
    FILE *f = fmemopen((void *)(uintptr_t)GOOD, sizeof GOOD - 1, "r");
    assert_non_null(f);
    assert_int_equal(fis_parse_stream(f, &c, &err), FIS_OK);
    assert_int_equal(fclose(f), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_good_file_every_feature), cmocka_unit_test(test_shipped_fuzzy_pid_file),
        cmocka_unit_test(test_malformed_files),         cmocka_unit_test(test_minimal_good_and_long_line),
        cmocka_unit_test(test_defuzz_mode_key),         cmocka_unit_test(test_io_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
