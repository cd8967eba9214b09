/*
 * bench_algorithms: prints timing figures of the algorithm libraries (not a test; run_bench.py drives it and
 * compares with fuzzylite and scikit-fuzzy).
 *
 *   bench_algorithms steps --fis FILE [--n N] [--exact 0|1] [--settled 0|1]
 *       ns per pid_update and per fuzzy_pid_update (gain scheduling + PID) on a recorded-like trajectory:
 *       a step response (the default; the error often beyond E's range, one or two rules fire) or, with
 *       --settled 1, a level held at the setpoint within a few hundredths of a mm (E and CE near 0: four
 *       rules fire, as in most periods of a long run). fuzzy_pid_step_best_ns: the best of chunks of 500
 *       steps (the cost without preemption on a loaded machine); fuzzy_pid_step_ns: the mean.
 *   bench_algorithms eval --fis FILE --inputs FILE [--repeat R] [--resolution N] [--outputs FILE] [--exact
 * 0|1] ns per fuzzy_evaluate over the input vectors (one per line), repeated R times; writes the outputs
 *       (%.17g, one vector per line) for the engine comparison.
 * Output: "key value" lines on stdout.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fis.h"
#include "fuzzy.h"
#include "fuzzy_pid.h"
#include "pid.h"

#define MAX_VECTORS 200000

static double now_ns(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        perror("clock_gettime");
        exit(2);
    }
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static const char *opt(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 2; i + 1 < argc; i++) {
        if (strcmp(argv[i], name) == 0) {
            return argv[i + 1];
        }
    }
    return def;
}

static long opt_long(int argc, char **argv, const char *name, long def, long lo, long hi)
{
    const char *s = opt(argc, argv, name, NULL);
    if (s == NULL) {
        return def;
    }
    char *end = NULL;
    errno = 0;
    const long v = strtol(s, &end, 10);
    if (end == s || *end != '\0' || errno != 0 || v < lo || v > hi) {
        fprintf(stderr, "%s %s: expected an integer %ld..%ld\n", name, s, lo, hi);
        exit(2);
    }
    return v;
}

static void load(const char *path, fuzzy_config_t *cfg)
{
    tank_error_t err;
    if (path == NULL) {
        fprintf(stderr, "--fis FILE is required\n");
        exit(2);
    }
    if (fis_load_file(path, cfg, &err) != FIS_OK) {
        char text[TANK_ERROR_FILE_MAX + TANK_ERROR_MESSAGE_MAX + 16];
        fprintf(stderr, "%s\n", tank_error_format(&err, text, sizeof text));
        exit(2);
    }
}

/* A level at the setpoint 10 cm, wandering by +-0.03 mm with frame-step-sized noise. */
static double settled_level_at(long k)
{
    const double noise = (double)((k * 7919) % 11 - 5) * 1e-5;
    return 10.0 + 0.003 * sin(0.01 * (double)k) + noise;
}

/* A level trajectory like a step response with sensor noise, so branches are not all predicted. */
static double level_at(long k)
{
    const double t = (double)k * 0.01;
    const double noise = (double)((k * 7919) % 101 - 50) * 1e-4;
    return 9.0 + 1.0 - 1.0 / (1.0 + 0.05 * (double)(k % 6000) * 0.01) + 0.02 * (t - (double)(long)t) + noise;
}

static int run_steps(int argc, char **argv)
{
    static fuzzy_config_t fis;
    load(opt(argc, argv, "--fis", NULL), &fis);
    const long n = opt_long(argc, argv, "--n", 200000, 1000, 100000000);
    fis.defuzz_mode =
        opt_long(argc, argv, "--exact", 0, 0, 1) != 0 ? FUZZY_DEFUZZ_MODE_EXACT : FUZZY_DEFUZZ_MODE_SAMPLED;
    double (*level)(long) = opt_long(argc, argv, "--settled", 0, 0, 1) != 0 ? settled_level_at : level_at;

    pid_config_t pc;
    pid_default_config(&pc);
    static pid_controller_t pid;
    if (pid_init(&pid, &pc) != PID_OK || pid_reset(&pid, 10.0, 9.0, 95.64) != PID_OK) {
        fprintf(stderr, "pid init failed\n");
        return 2;
    }
    double sink = 0.0;
    double u = 0.0;
    double t0 = now_ns();
    for (long k = 0; k < n; k++) {
        if (pid_update(&pid, 10.0, level(k), &u) != PID_OK) {
            return 2;
        }
        sink += u;
    }
    const double pid_ns = (now_ns() - t0) / (double)n;

    fuzzy_pid_config_t fc;
    fuzzy_pid_default_config(&fc);
    fc.fis = &fis;
    static fuzzy_pid_t fz;
    tank_error_t ferr;
    if (fuzzy_pid_init(&fz, &fc, &ferr) != FUZZY_PID_OK) {
        fprintf(stderr, "fuzzy_pid init failed: %s\n", ferr.message);
        return 2;
    }
    const fuzzy_pid_status_t rst = fuzzy_pid_reset(&fz, 10.0, 9.0, 95.64);
    if (rst != FUZZY_PID_OK) {
        fprintf(stderr, "fuzzy_pid reset failed: %s\n", fuzzy_pid_strerror(rst));
        return 2;
    }
    const long nf = n / 10 > 1000 ? n / 10 : 1000;
    /* Timed in chunks too: on a shared machine the best chunk is the step's cost without preemption. */
    const long chunk = 500;
    double best_ns = 1e300;
    t0 = now_ns();
    double tc = t0;
    for (long k = 0; k < nf; k++) {
        if (fuzzy_pid_update(&fz, 10.0, level(k), &u, NULL) != FUZZY_PID_OK) {
            return 2;
        }
        sink += u;
        if ((k + 1) % chunk == 0) {
            const double t = now_ns();
            best_ns = (t - tc) / (double)chunk < best_ns ? (t - tc) / (double)chunk : best_ns;
            tc = t;
        }
    }
    const double fz_ns = (now_ns() - t0) / (double)nf;
    printf("pid_step_ns %.1f\n", pid_ns);
    printf("fuzzy_pid_step_ns %.1f\n", fz_ns);
    printf("fuzzy_pid_step_best_ns %.1f\n", best_ns);
    printf("fuzzy_pid_over_pid %.1f\n", fz_ns / pid_ns);
    printf("resolution %zu\n", fis.resolution);
    printf("exact %d\n", fis.defuzz_mode == FUZZY_DEFUZZ_MODE_EXACT ? 1 : 0);
    printf("settled %d\n", level == settled_level_at ? 1 : 0);
    printf("checksum %.6g\n", sink);
    return 0;
}

static int run_eval(int argc, char **argv)
{
    static fuzzy_config_t cfg;
    load(opt(argc, argv, "--fis", NULL), &cfg);
    cfg.resolution = (size_t)opt_long(argc, argv, "--resolution", FUZZY_DEFAULT_RESOLUTION,
                                      FUZZY_MIN_RESOLUTION, FUZZY_MAX_RESOLUTION);
    cfg.defuzz_mode =
        opt_long(argc, argv, "--exact", 0, 0, 1) != 0 ? FUZZY_DEFUZZ_MODE_EXACT : FUZZY_DEFUZZ_MODE_SAMPLED;
    const long repeat = opt_long(argc, argv, "--repeat", 10, 1, 1000000);
    static fuzzy_t f;
    tank_error_t ferr;
    if (fuzzy_init(&f, &cfg, &ferr) != FUZZY_OK) {
        fprintf(stderr, "%s\n", ferr.message);
        return 2;
    }
    const char *in_path = opt(argc, argv, "--inputs", NULL);
    FILE *in = in_path != NULL ? fopen(in_path, "r") : NULL;
    if (in == NULL) {
        fprintf(stderr, "--inputs FILE: cannot open %s\n", in_path != NULL ? in_path : "(missing)");
        return 2;
    }
    static double x[MAX_VECTORS][FUZZY_MAX_INPUTS];
    static double y[MAX_VECTORS][FUZZY_MAX_OUTPUTS];
    size_t n = 0;
    for (;;) {
        size_t i = 0;
        for (; i < cfg.num_inputs; i++) {
            if (fscanf(in, "%lf", &x[n][i]) != 1) {
                break;
            }
        }
        if (i == 0) {
            break;
        }
        if (i != cfg.num_inputs || ++n == MAX_VECTORS) {
            fprintf(stderr, "%s: vector %zu incomplete or too many vectors\n", in_path, n + 1);
            fclose(in);
            return 2;
        }
    }
    if (fclose(in) != 0 || n == 0) {
        fprintf(stderr, "%s: no input vectors\n", in_path);
        return 2;
    }
    const double t0 = now_ns();
    for (long r = 0; r < repeat; r++) {
        for (size_t k = 0; k < n; k++) {
            fuzzy_result_t res;
            if (fuzzy_evaluate(&f, x[k], cfg.num_inputs, &res) != FUZZY_OK) {
                fprintf(stderr, "vector %zu rejected\n", k + 1);
                return 2;
            }
            memcpy(y[k], res.outputs, sizeof y[k]);
        }
    }
    const double ns = (now_ns() - t0) / ((double)repeat * (double)n);
    const char *out_path = opt(argc, argv, "--outputs", NULL);
    if (out_path != NULL) {
        FILE *out = fopen(out_path, "w");
        if (out == NULL) {
            fprintf(stderr, "--outputs %s: cannot open\n", out_path);
            return 2;
        }
        for (size_t k = 0; k < n; k++) {
            for (size_t o = 0; o < cfg.num_outputs; o++) {
                fprintf(out, o == 0 ? "%.17g" : " %.17g", y[k][o]);
            }
            fputc('\n', out);
        }
        if (fclose(out) != 0) {
            fprintf(stderr, "--outputs %s: write failed\n", out_path);
            return 2;
        }
    }
    printf("vectors %zu\n", n);
    printf("resolution %zu\n", cfg.resolution);
    printf("fuzzy_eval_ns %.1f\n", ns);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "steps") == 0) {
        return run_steps(argc, argv);
    }
    if (argc >= 2 && strcmp(argv[1], "eval") == 0) {
        return run_eval(argc, argv);
    }
    fprintf(stderr,
            "usage: %s steps --fis FILE [--n N] [--exact 0|1] [--settled 0|1]\n"
            "       %s eval --fis FILE --inputs FILE [--repeat R] [--resolution N] [--outputs FILE] "
            "[--exact 0|1]\n",
            argv[0], argv[0]);
    return 2;
}
