/*
 * bench-plant-model: one hour of plant time at a 10 ms sample period through the tank_model API, the
 * way the emulator's real-time and simulate paths drive it (set_inputs + advance every sample).
 *
 * Input: a deterministic pseudo-random staircase Qc in [0, 300] cm^3/s, a new step every 5 s (LCG,
 * seed given). Scenario "staircase" sets the same command every sample (CVODE restarts only at steps);
 * scenario "every-sample" adds a 1e-3 cm^3/s dither so the command changes at every sample, like a
 * controller output, forcing a CVodeReInit per sample.
 *
 * Prints one "key=value ..." line per integrator and scenario (run_bench.py parses it) and, with
 * --csv PREFIX, writes PREFIX_<integrator>.csv with t_s,qc_cm3s,h1_cm,h2_cm once per second of the
 * staircase scenario, for the comparison with scipy.
 */
#include <getopt.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "tank_model.h"

/* Levels once per second of plant time, for the accuracy figures. */
typedef struct {
    long n;
    double *h1, *h2;
} trajectory_t;

typedef struct {
    double hours, sample_s, segment_s, rtol, atol;
    uint32_t seed;
    const char *csv_prefix;
    int integrators; /* bit 0 BDF, bit 1 Adams */
} options_t;

static double now_s(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        perror("clock_gettime");
        exit(EXIT_FAILURE);
    }
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Numerical Recipes LCG; run_bench.py uses the same recurrence to rebuild the staircase. */
static double next_uniform(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return (double)(*s >> 8) / 16777216.0;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a;
    const double y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Runs one configuration. With ref == NULL it records into rec (the tight-tolerance reference);
 * otherwise it prints its figures including the largest level difference from ref. */
static int run(const options_t *o, tank_model_integrator_t integ, bool dither, double rtol, double atol,
               const trajectory_t *ref, trajectory_t *rec)
{
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    cfg.integrator = integ;
    cfg.rtol = rtol;
    cfg.atol_cm = atol;
    tank_model_t m;
    tank_model_status_t st = tank_model_init(&m, &cfg);
    if (st != TANK_MODEL_OK) {
        fprintf(stderr, "tank_model_init: %s: %s\n", tank_model_strerror(st), tank_model_last_error(&m));
        return 1;
    }
    const char *name = integ == TANK_MODEL_BDF_NEWTON_DENSE ? "bdf" : "adams";
    FILE *csv = NULL;
    if (o->csv_prefix != NULL && !dither) {
        char path[512];
        (void)snprintf(path, sizeof path, "%s_%s.csv", o->csv_prefix, ref == NULL ? "reference" : name);
        csv = fopen(path, "w");
        if (csv == NULL) {
            perror(path);
            tank_model_destroy(&m);
            return 1;
        }
        fprintf(csv, "t_s,qc_cm3s,h1_cm,h2_cm\n");
    }
    const long n = lround(o->hours * 3600.0 / o->sample_s);
    const long per_segment = lround(o->segment_s / o->sample_s);
    const long per_csv = lround(1.0 / o->sample_s);
    uint32_t seed = o->seed;
    double qc = 0.0;
    double max_err = 0.0;
    double *lat = malloc(sizeof(double) * (size_t)n);
    if (lat == NULL) {
        fprintf(stderr, "out of memory\n");
        tank_model_destroy(&m);
        return 1;
    }
    const double t0 = now_s();
    int rc = 0;
    for (long k = 0; k < n && rc == 0; k++) {
        if (k % per_segment == 0) {
            qc = 300.0 * next_uniform(&seed);
        }
        const double cmd = dither ? qc + 1e-3 * (double)(k % 2) : qc;
        if (k % per_csv == 0) {
            tank_model_state_t s;
            if (tank_model_state(&m, &s) != TANK_MODEL_OK) {
                rc = 1;
                break;
            }
            const long j = k / per_csv;
            if (ref == NULL && j < rec->n) {
                rec->h1[j] = s.h1_cm;
                rec->h2[j] = s.h2_cm;
            } else if (ref != NULL && j < ref->n) {
                max_err = fmax(max_err, fmax(fabs(s.h1_cm - ref->h1[j]), fabs(s.h2_cm - ref->h2[j])));
            }
            if (csv != NULL) {
                fprintf(csv, "%.6f,%.17g,%.17g,%.17g\n", s.t_s, qc, s.h1_cm, s.h2_cm);
            }
        }
        const double a = now_s();
        st = tank_model_set_inputs(&m, cmd, 0.0, 0.0);
        if (st == TANK_MODEL_OK) {
            st = tank_model_advance(&m, o->sample_s);
        }
        lat[k] = now_s() - a;
        if (st != TANK_MODEL_OK) {
            fprintf(stderr, "%s sample %ld: %s: %s\n", name, k, tank_model_strerror(st),
                    tank_model_last_error(&m));
            rc = 1;
        }
    }
    const double wall = now_s() - t0;
    tank_model_state_t s;
    tank_model_stats_t stats;
    if (rc == 0 && ref == NULL) {
        free(lat);
        tank_model_destroy(&m);
        if (csv != NULL && fclose(csv) != 0) {
            perror("fclose");
            return 1;
        }
        return 0;
    }
    qsort(lat, (size_t)n, sizeof(double), cmp_double);
    if (rc == 0 && tank_model_state(&m, &s) == TANK_MODEL_OK &&
        tank_model_stats(&m, &stats) == TANK_MODEL_OK) {
        if (csv != NULL) {
            fprintf(csv, "%.6f,%.17g,%.17g,%.17g\n", s.t_s, qc, s.h1_cm, s.h2_cm);
        }
        const double in = s.vol_pumped_cm3 + s.vol_disturbance1_cm3 + s.vol_disturbance2_cm3;
        const double out = s.vol_drained1_cm3 + s.vol_drained2_cm3 + s.vol_spilled1_cm3 + s.vol_spilled2_cm3;
        printf(
            "integrator=%s scenario=%s rtol=%.0e atol_cm=%.0e samples=%ld plant_s=%.1f wall_s=%.4f rtf=%.1f "
            "us_per_sample=%.3f p50_us=%.2f p99_us=%.2f p999_us=%.2f max_us=%.1f max_err_cm=%.3e steps=%llu "
            "rhs=%llu jac=%llu err_fails=%llu nonlin_iters=%llu "
            "nonlin_fails=%llu root_evals=%llu reinits=%llu overflows=%llu leaves=%llu "
            "balance_rel=%.3e h1_end=%.9f h2_end=%.9f\n",
            name, dither ? "every-sample" : "staircase", rtol, atol, n, s.t_s, wall, s.t_s / wall,
            1e6 * wall / (double)n, 1e6 * lat[n / 2], 1e6 * lat[n * 99 / 100], 1e6 * lat[n * 999 / 1000],
            1e6 * lat[n - 1], max_err, (unsigned long long)stats.steps, (unsigned long long)stats.rhs_evals,
            (unsigned long long)stats.jac_evals, (unsigned long long)stats.err_test_fails,
            (unsigned long long)stats.nonlin_iters, (unsigned long long)stats.nonlin_conv_fails,
            (unsigned long long)stats.root_fn_evals, (unsigned long long)stats.reinits,
            (unsigned long long)(stats.overflow_events[0] + stats.overflow_events[1]),
            (unsigned long long)stats.mode_leave_events,
            (in - out - s.vol_stored_change_cm3) / s.vol_pumped_cm3, s.h1_cm, s.h2_cm);
    } else if (rc == 0) {
        rc = 1;
    }
    if (csv != NULL && fclose(csv) != 0) {
        perror("fclose");
        rc = 1;
    }
    free(lat);
    tank_model_destroy(&m);
    return rc;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: bench-plant-model [--hours H] [--sample-s S] [--segment-s S] [--rtol R] [--atol-cm A]\n"
            "                         [--seed N] [--integrator bdf|adams|both] [--csv PREFIX]\n"
            "  --hours      plant time to simulate (default 1)\n"
            "  --sample-s   sample period, s (default 0.01)\n"
            "  --segment-s  staircase step length, s (default 5)\n"
            "  --rtol       CVODE relative tolerance (default 1e-6)\n"
            "  --atol-cm    CVODE absolute level tolerance, cm (default 1e-8)\n"
            "  --seed       LCG seed of the staircase (default 42)\n"
            "  --integrator which CVODE configuration(s) to run (default both)\n"
            "  --csv        write PREFIX_<integrator>.csv (1 s rows) for the scipy comparison\n");
}

static int parse_double(const char *s, double *out)
{
    char *end = NULL;
    const double v = strtod(s, &end);
    if (end == s || *end != '\0' || !isfinite(v) || v <= 0.0) {
        return -1;
    }
    *out = v;
    return 0;
}

int main(int argc, char **argv)
{
    options_t o = {1.0, 0.01, 5.0, 1e-6, 1e-8, 42u, NULL, 3};
    const struct option longs[] = {
        {"hours", required_argument, NULL, 'H'},
        {"sample-s", required_argument, NULL, 's'},
        {"segment-s", required_argument, NULL, 'g'},
        {"rtol", required_argument, NULL, 'r'},
        {"atol-cm", required_argument, NULL, 'a'},
        {"seed", required_argument, NULL, 'S'},
        {"integrator", required_argument, NULL, 'i'},
        {"csv", required_argument, NULL, 'c'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    int c = 0;
    while ((c = getopt_long(argc, argv, "", longs, NULL)) != -1) {
        int bad = 0;
        switch (c) {
        case 'H':
            bad = parse_double(optarg, &o.hours);
            break;
        case 's':
            bad = parse_double(optarg, &o.sample_s);
            break;
        case 'g':
            bad = parse_double(optarg, &o.segment_s);
            break;
        case 'r':
            bad = parse_double(optarg, &o.rtol);
            break;
        case 'a':
            bad = parse_double(optarg, &o.atol);
            break;
        case 'S': {
            char *end = NULL;
            o.seed = (uint32_t)strtoul(optarg, &end, 10);
            bad = end == optarg || *end != '\0' ? -1 : 0;
            break;
        }
        case 'i':
            o.integrators = strcmp(optarg, "bdf") == 0     ? 1
                            : strcmp(optarg, "adams") == 0 ? 2
                            : strcmp(optarg, "both") == 0  ? 3
                                                           : 0;
            bad = o.integrators == 0 ? -1 : 0;
            break;
        case 'c':
            o.csv_prefix = optarg;
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
        if (bad != 0) {
            fprintf(
                stderr,
                "bench-plant-model: bad value '%s' (allowed: a positive number; --integrator bdf, adams or "
                "both; --seed an integer)\n",
                optarg);
            return 2;
        }
    }
    trajectory_t ref = {lround(o.hours * 3600.0) + 1, NULL, NULL};
    ref.h1 = calloc((size_t)ref.n, sizeof(double));
    ref.h2 = calloc((size_t)ref.n, sizeof(double));
    if (ref.h1 == NULL || ref.h2 == NULL) {
        fprintf(stderr, "out of memory\n");
        free(ref.h1);
        free(ref.h2);
        return 1;
    }
    int rc = 0;
    for (int dither = 0; dither < 2 && rc == 0; dither++) {
        /* Reference for the accuracy column: BDF at rtol 1e-11, atol 1e-13 cm, same scenario. */
        rc |= run(&o, TANK_MODEL_BDF_NEWTON_DENSE, dither != 0, 1e-11, 1e-13, NULL, &ref);
        if (o.integrators & 1) {
            rc |= run(&o, TANK_MODEL_BDF_NEWTON_DENSE, dither != 0, o.rtol, o.atol, &ref, NULL);
        }
        if (o.integrators & 2) {
            rc |= run(&o, TANK_MODEL_ADAMS_FIXED_POINT, dither != 0, o.rtol, o.atol, &ref, NULL);
        }
    }
    free(ref.h1);
    free(ref.h2);
    return rc == 0 ? 0 : 1;
}
