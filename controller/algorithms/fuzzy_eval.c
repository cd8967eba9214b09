#include "fuzzy_eval.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

#include "fis.h"
#include "fuzzy.h"
#include "tank_fmt.h"

static void usage(FILE *f, const char *prog)
{
    fprintf(
        f,
        "usage: %s --fis FILE [--resolution N] [--exact]\n"
        "Evaluates a Mamdani .fis file on input vectors read from stdin.\n"
        "  --fis FILE        MATLAB .fis file to load (required)\n"
        "  --resolution N    defuzzification sample points, %d..%d (default %d, as MATLAB)\n"
        "  --exact           integrate the aggregated polygon exactly instead of sampling it (trimf/trapmf\n"
        "                    outputs, max or sum aggregation, centroid or bisector; as DefuzzMode='exact')\n"
        "  --help            this text\n"
        "Input: one vector per line, numbers separated by spaces or commas, in FIS input order.\n"
        "Output: the crisp outputs, space-separated, in FIS output order, one line per vector.\n"
        "Bad lines are reported on stderr with their number and skipped; exit status 1 if any.\n",
        prog, FUZZY_MIN_RESOLUTION, FUZZY_MAX_RESOLUTION, FUZZY_DEFAULT_RESOLUTION);
}

/* Outcome of parsing one input line. */
typedef enum {
    VECTOR_OK = 0,
    VECTOR_ERR_NOT_A_NUMBER, /* a token strtod does not read completely */
    VECTOR_ERR_NOT_FINITE,   /* inf, nan or out of double range */
    VECTOR_ERR_COUNT,        /* not one number per FIS input */
} vector_status_t;

/* Parses the numbers of input line `lineno` (1-based) into v[0..want-1] and the count found into *got. On
 * failure err (may be NULL) holds the line number and what is wrong with it (no file: the lines come from
 * a stream). */
static vector_status_t parse_vector_line(char *line, unsigned lineno, double *v, size_t want, size_t *got,
                                         tank_error_t *err)
{
    size_t n = 0;
    char *s = line;
    for (;;) {
        while (isspace((unsigned char)*s) || *s == ',') {
            s++;
        }
        if (*s == '\0') {
            break;
        }
        char *end = NULL;
        errno = 0;
        const double x = strtod(s, &end);
        if (end == s || (*end != '\0' && *end != ',' && !isspace((unsigned char)*end))) {
            char *tok_end = s;
            while (*tok_end != '\0' && *tok_end != ',' && !isspace((unsigned char)*tok_end)) {
                tok_end++;
            }
            *tok_end = '\0';
            tank_error_set_at(err, NULL, lineno, "'%s' is not a number", s);
            return VECTOR_ERR_NOT_A_NUMBER;
        }
        if (!isfinite(x) || errno == ERANGE) {
            tank_error_set_at(err, NULL, lineno, "value %zu is not a finite number", n + 1);
            return VECTOR_ERR_NOT_FINITE;
        }
        if (n < want) {
            v[n] = x;
        }
        n++;
        s = end;
    }
    *got = n;
    if (n != want) {
        tank_error_set_at(err, NULL, lineno, "expected %zu numbers (one per FIS input), got %zu", want, n);
        return VECTOR_ERR_COUNT;
    }
    return VECTOR_OK;
}

int fuzzy_eval_main(int argc, char **argv, FILE *in, FILE *out, FILE *err)
{
    const char *prog = argc > 0 && argv[0] != NULL ? argv[0] : "fuzzy-eval";
    const char *fis_path = NULL;
    size_t resolution = FUZZY_DEFAULT_RESOLUTION;
    bool exact = false;
    int digits = 9;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(out, prog);
            return 0;
        }
        if (strcmp(argv[i], "--fis") == 0 && i + 1 < argc) {
            fis_path = argv[++i];
        } else if (strcmp(argv[i], "--exact") == 0) {
            exact = true;
        } else if (strcmp(argv[i], "--digits") == 0 && i + 1 < argc) {
            char *end = NULL;
            errno = 0;
            const long d = strtol(argv[++i], &end, 10);
            if (end == argv[i] || *end != '\0' || errno != 0 || d < 1 || d > 17) {
                fprintf(err, "%s: --digits %s: expected an integer 1..17\n", prog, argv[i]);
                return 2;
            }
            digits = (int)d;
        } else if (strcmp(argv[i], "--resolution") == 0 && i + 1 < argc) {
            char *end = NULL;
            errno = 0;
            const long r = strtol(argv[++i], &end, 10);
            if (end == argv[i] || *end != '\0' || errno != 0 || r < FUZZY_MIN_RESOLUTION ||
                r > FUZZY_MAX_RESOLUTION) {
                fprintf(err, "%s: --resolution %s: expected an integer %d..%d\n", prog, argv[i],
                        FUZZY_MIN_RESOLUTION, FUZZY_MAX_RESOLUTION);
                return 2;
            }
            resolution = (size_t)r;
        } else {
            fprintf(err, "%s: unknown or incomplete option '%s'\n", prog, argv[i]);
            usage(err, prog);
            return 2;
        }
    }
    if (fis_path == NULL) {
        fprintf(err, "%s: --fis FILE is required\n", prog);
        usage(err, prog);
        return 2;
    }

    fuzzy_config_t cfg;
    tank_error_t ferr;
    char text[TANK_ERROR_FILE_MAX + TANK_ERROR_MESSAGE_MAX + 16];
    if (fis_load_file(fis_path, &cfg, &ferr) != FIS_OK) {
        /* A NULL argument cannot happen here (fis_path is set), so err has the file and the message. */
        fprintf(err, "%s\n", tank_error_format(&ferr, text, sizeof text));
        return 2;
    }
    cfg.resolution = resolution;
    if (exact) {
        cfg.defuzz_mode = FUZZY_DEFUZZ_MODE_EXACT;
    }
    fuzzy_t engine; /* about 125 kB with its tables: a command's stack has room */
    if (fuzzy_init(&engine, &cfg, &ferr) != FUZZY_OK) {
        fprintf(err, "%s: %s\n", fis_path, ferr.message);
        return 2;
    }

    char line[FUZZY_EVAL_MAX_LINE];
    long lineno = 0;
    bool bad = false;
    bool skipping = false; /* inside an over-long line */
    while (fgets(line, sizeof line, in) != NULL) {
        const size_t len = strlen(line);
        const bool complete = len > 0 && line[len - 1] == '\n';
        if (skipping) {
            skipping = !complete;
            continue;
        }
        lineno++;
        if (!complete && !feof(in)) {
            fprintf(err, "line %ld: longer than %d characters\n", lineno, FUZZY_EVAL_MAX_LINE - 2);
            bad = true;
            skipping = true;
            continue;
        }
        char *s = line;
        while (isspace((unsigned char)*s)) {
            s++;
        }
        if (*s == '\0' || *s == '#') {
            continue;
        }
        double x[FUZZY_MAX_INPUTS];
        size_t got = 0;
        tank_error_t line_err;
        if (parse_vector_line(s, (unsigned)lineno, x, cfg.num_inputs, &got, &line_err) != VECTOR_OK) {
            fprintf(err, "line %u: %s\n", line_err.line, line_err.message);
            bad = true;
            continue;
        }
        fuzzy_result_t res;
        if (fuzzy_evaluate(&engine, x, cfg.num_inputs, &res) != FUZZY_OK) {
            fprintf(err, "line %ld: inputs rejected by the engine\n", lineno);
            bad = true;
            continue;
        }
        for (size_t i = 0; i < cfg.num_inputs; i++) {
            if (res.clamped_mask & (1u << i)) {
                fprintf(err, "line %ld: warning: input %zu (%s) = %g outside [%g %g], clamped\n", lineno,
                        i + 1, cfg.inputs[i].name, x[i], cfg.inputs[i].min, cfg.inputs[i].max);
            }
        }
        for (size_t o = 0; o < cfg.num_outputs; o++) {
            if (res.no_rule_mask & (1u << o)) {
                fprintf(err, "line %ld: warning: no rule fired for output %zu (%s); output is mid-range %g\n",
                        lineno, o + 1, cfg.outputs[o].name, res.outputs[o]);
            }
            char num[TANK_FMT_G_MIN];
            /* printf's %.*g, byte for byte, without its exact decimal conversion in the common case. */
            const int num_len = tank_fmt_g(num, sizeof num, res.outputs[o], digits);
            if (o > 0) {
                fputc(' ', out);
            }
            fwrite(num, 1, (size_t)num_len, out);
        }
        fputc('\n', out);
    }
    if (ferror(in)) {
        fprintf(err, "%s: read error on input\n", prog);
        return 1;
    }
    if (fflush(out) != 0) {
        fprintf(err, "%s: write error on output\n", prog);
        return 1;
    }
    return bad ? 1 : 0;
}
