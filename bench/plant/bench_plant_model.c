/*
 * bench-plant-model: one hour of plant time through the tank_model API, the way the emulator's
 * real-time and simulate paths drive it (set_inputs + advance every sample).
 *
 * Input: a deterministic pseudo-random staircase Qc in [0, 300] cm^3/s, a new step every 5 s (LCG,
 * seed given); no disturbances, default Table I plant (the tanks overflow now and then).
 * Scenarios:
 *   staircase     10 ms samples, the same command every sample: CVODE restarts only at the 5 s steps;
 *   every-sample  10 ms samples, a 1e-3 cm^3/s dither makes the command change at every sample, as a
 *                 controller output does: a CVodeReInit per sample;
 *   1s-samples    1 s samples (the scipy comparison's output grid), restarts only at the 5 s steps.
 * The accuracy column is the largest level difference at whole seconds from a reference run of the
 * same scenario with BDF at rtol 1e-11, atol 1e-13 cm.
 *
 * Prints one "key=value ..." line per integrator and scenario (run_bench.py parses it) and, with
 * --csv PREFIX, writes PREFIX_<reference|bdf|adams>.csv (t_s,qc_cm3s,h1_cm,h2_cm once per second of the
 * staircase scenario) for the comparison with scipy.
 */
#include <getopt.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "tank_model.h"

/* Levels once per second of plant time. */
typedef struct {
    long n;
    double *h1, *h2;
} trajectory_t;

typedef struct {
    double hours, sample_s, segment_s, rtol, atol;
    uint32_t seed;
    const char *csv_prefix;
    int integrators; /* bit 0 BDF, bit 1 Adams */
    int repeat;      /* runs per configuration; the fastest wall time is reported */
} options_t;

typedef struct {
    const char *name;
    double sample_s;
    bool dither;
} scenario_t;

typedef struct {
    double wall_s, max_err_cm;
    double p50_us, p99_us, p999_us, max_us;
    tank_model_state_t state;
    tank_model_stats_t stats;
} result_t;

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

/* One simulation. Records levels per second into rec (if not NULL), compares with ref (if not NULL),
 * writes csv (if not NULL). lat holds one latency per sample. Returns 0 on success. */
static int simulate(const options_t *o, const scenario_t *sc, tank_model_integrator_t integ, double rtol,
                    double atol, const trajectory_t *ref, trajectory_t *rec, FILE *csv, double *lat,
                    result_t *res)
{
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    cfg.integrator = integ;
    cfg.rtol = rtol;
    cfg.atol_cm = atol;
    tank_model_t m;
    tank_error_t err;
    tank_model_status_t st = tank_model_init(&m, &cfg, &err);
    if (st != TANK_MODEL_OK) {
        fprintf(stderr, "tank_model_init: %s: %s\n", tank_model_strerror(st), err.message);
        return 1;
    }
    const long n = lround(o->hours * 3600.0 / sc->sample_s);
    const long per_segment = lround(o->segment_s / sc->sample_s);
    const long per_second = lround(1.0 / sc->sample_s);
    uint32_t seed = o->seed;
    double qc = 0.0;
    res->max_err_cm = 0.0;
    int rc = 0;
    const double t0 = now_s();
    for (long k = 0; k <= n && rc == 0; k++) {
        if (k % per_second == 0) {
            tank_model_state_t s;
            if (tank_model_state(&m, &s) != TANK_MODEL_OK) {
                rc = 1;
                break;
            }
            const long j = k / per_second;
            if (rec != NULL && j < rec->n) {
                rec->h1[j] = s.h1_cm;
                rec->h2[j] = s.h2_cm;
            }
            if (ref != NULL && j < ref->n) {
                res->max_err_cm =
                    fmax(res->max_err_cm, fmax(fabs(s.h1_cm - ref->h1[j]), fabs(s.h2_cm - ref->h2[j])));
            }
            if (csv != NULL) {
                fprintf(csv, "%.6f,%.17g,%.17g,%.17g\n", s.t_s, qc, s.h1_cm, s.h2_cm);
            }
        }
        if (k == n) {
            break;
        }
        if (k % per_segment == 0) {
            qc = 300.0 * next_uniform(&seed);
        }
        const double cmd = sc->dither ? qc + 1e-3 * (double)(k % 2) : qc;
        const double a = now_s();
        st = tank_model_set_inputs(&m, cmd, 0.0, 0.0, &err);
        if (st == TANK_MODEL_OK) {
            st = tank_model_advance(&m, sc->sample_s, &err);
        }
        lat[k] = now_s() - a;
        if (st != TANK_MODEL_OK) {
            fprintf(stderr, "sample %ld: %s: %s\n", k, tank_model_strerror(st), err.message);
            rc = 1;
        }
    }
    res->wall_s = now_s() - t0;
    if (rc == 0 && (tank_model_state(&m, &res->state) != TANK_MODEL_OK ||
                    tank_model_stats(&m, &res->stats) != TANK_MODEL_OK)) {
        rc = 1;
    }
    tank_model_destroy(&m);
    if (rc == 0) {
        qsort(lat, (size_t)n, sizeof(double), cmp_double);
        res->p50_us = 1e6 * lat[n / 2];
        res->p99_us = 1e6 * lat[n * 99 / 100];
        res->p999_us = 1e6 * lat[n * 999 / 1000];
        res->max_us = 1e6 * lat[n - 1];
    }
    return rc;
}

static FILE *open_csv(const options_t *o, const char *which)
{
    char path[512];
    (void)snprintf(path, sizeof path, "%s_%s.csv", o->csv_prefix, which);
    FILE *f = fopen(path, "w");
    if (f == NULL) {
        perror(path);
        return NULL;
    }
    fprintf(f, "t_s,qc_cm3s,h1_cm,h2_cm\n");
    return f;
}

static void print_result(const scenario_t *sc, const char *name, double rtol, double atol, const result_t *r)
{
    const tank_model_state_t *s = &r->state;
    const tank_model_stats_t *st = &r->stats;
    const double in = s->vol_pumped_cm3 + s->vol_disturbance1_cm3 + s->vol_disturbance2_cm3;
    const double out = s->vol_drained1_cm3 + s->vol_drained2_cm3 + s->vol_spilled1_cm3 + s->vol_spilled2_cm3;
    printf(
        "integrator=%s scenario=%s rtol=%.0e atol_cm=%.0e sample_s=%g plant_s=%.1f wall_s=%.4f rtf=%.1f "
        "us_per_sample=%.3f p50_us=%.2f p99_us=%.2f p999_us=%.2f max_us=%.1f max_err_cm=%.3e steps=%llu "
        "rhs=%llu jac=%llu err_fails=%llu nonlin_iters=%llu nonlin_fails=%llu root_evals=%llu reinits=%llu "
        "overflows=%llu leaves=%llu balance_rel=%.3e\n",
        name, sc->name, rtol, atol, sc->sample_s, s->t_s, r->wall_s, s->t_s / r->wall_s,
        1e6 * r->wall_s * sc->sample_s / s->t_s, r->p50_us, r->p99_us, r->p999_us, r->max_us, r->max_err_cm,
        (unsigned long long)st->steps, (unsigned long long)st->rhs_evals, (unsigned long long)st->jac_evals,
        (unsigned long long)st->err_test_fails, (unsigned long long)st->nonlin_iters,
        (unsigned long long)st->nonlin_conv_fails, (unsigned long long)st->root_fn_evals,
        (unsigned long long)st->reinits,
        (unsigned long long)(st->overflow_events[0] + st->overflow_events[1]),
        (unsigned long long)st->mode_leave_events, (in - out - s->vol_stored_change_cm3) / s->vol_pumped_cm3);
}

static int run_scenario(const options_t *o, const scenario_t *sc, trajectory_t *ref, double *lat)
{
    result_t r;
    /* The reference trajectory depends on the input only, so 1s-samples reuses staircase's. */
    if (strcmp(sc->name, "1s-samples") != 0) {
        FILE *csv = o->csv_prefix != NULL && !sc->dither ? open_csv(o, "reference") : NULL;
        if (o->csv_prefix != NULL && !sc->dither && csv == NULL) {
            return 1;
        }
        int rc = simulate(o, sc, TANK_MODEL_BDF_NEWTON_DENSE, 1e-11, 1e-13, NULL, ref, csv, lat, &r);
        if (csv != NULL && fclose(csv) != 0) {
            rc = 1;
        }
        if (rc != 0) {
            return rc;
        }
    }
    const tank_model_integrator_t integs[2] = {TANK_MODEL_BDF_NEWTON_DENSE, TANK_MODEL_ADAMS_FIXED_POINT};
    const char *names[2] = {"bdf", "adams"};
    for (int i = 0; i < 2; i++) {
        if ((o->integrators & (1 << i)) == 0) {
            continue;
        }
        result_t best = {0};
        for (int rep = 0; rep < o->repeat; rep++) {
            const bool write = rep == 0 && o->csv_prefix != NULL && strcmp(sc->name, "staircase") == 0;
            FILE *csv = write ? open_csv(o, names[i]) : NULL;
            if (write && csv == NULL) {
                return 1;
            }
            int rc = simulate(o, sc, integs[i], o->rtol, o->atol, ref, NULL, csv, lat, &r);
            if (csv != NULL && fclose(csv) != 0) {
                rc = 1;
            }
            if (rc != 0) {
                return rc;
            }
            if (rep == 0 || r.wall_s < best.wall_s) {
                best = r;
            }
        }
        print_result(sc, names[i], o->rtol, o->atol, &best);
    }
    return 0;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: bench-plant-model [--hours H] [--sample-s S] [--segment-s S] [--rtol R] [--atol-cm A]\n"
            "                         [--seed N] [--integrator bdf|adams|both] [--repeat N] [--csv PREFIX]\n"
            "  --hours      plant time to simulate (default 1)\n"
            "  --sample-s   sample period, s (default 0.01)\n"
            "  --segment-s  staircase step length, s (default 5)\n"
            "  --rtol       CVODE relative tolerance (default 1e-8, the model's default)\n"
            "  --atol-cm    CVODE absolute level tolerance, cm (default 1e-10)\n"
            "  --seed       LCG seed of the staircase (default 42)\n"
            "  --integrator which CVODE configuration(s) to run (default both)\n"
            "  --repeat     runs per configuration, fastest reported (default 3)\n"
            "  --csv        write PREFIX_<reference|bdf|adams>.csv (1 s rows) for the scipy comparison\n");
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
    options_t o = {1.0, 0.01, 5.0, 1e-8, 1e-10, 42u, NULL, 3, 3};
    const struct option longs[] = {
        {"hours", required_argument, NULL, 'H'},
        {"sample-s", required_argument, NULL, 's'},
        {"segment-s", required_argument, NULL, 'g'},
        {"rtol", required_argument, NULL, 'r'},
        {"atol-cm", required_argument, NULL, 'a'},
        {"seed", required_argument, NULL, 'S'},
        {"integrator", required_argument, NULL, 'i'},
        {"csv", required_argument, NULL, 'c'},
        {"repeat", required_argument, NULL, 'R'},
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
        case 'R': {
            char *end = NULL;
            const long v = strtol(optarg, &end, 10);
            bad = end == optarg || *end != '\0' || v < 1 || v > 100 ? -1 : 0;
            o.repeat = (int)v;
            break;
        }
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
                "both; --seed an integer; --repeat 1..100)\n",
                optarg);
            return 2;
        }
    }
    const double per_seg = o.segment_s / o.sample_s;
    const double per_sec = 1.0 / o.sample_s;
    if (fabs(per_seg - round(per_seg)) > 1e-6 || fabs(per_sec - round(per_sec)) > 1e-6 || o.sample_s > 1.0 ||
        fabs(o.segment_s - round(o.segment_s)) > 1e-9) {
        fprintf(
            stderr,
            "bench-plant-model: --sample-s must divide 1 s and --segment-s (a whole number of seconds)\n");
        return 2;
    }
    trajectory_t ref = {lround(o.hours * 3600.0) + 1, NULL, NULL};
    ref.h1 = calloc((size_t)ref.n, sizeof(double));
    ref.h2 = calloc((size_t)ref.n, sizeof(double));
    double *lat = malloc(sizeof(double) * (size_t)(lround(o.hours * 3600.0 / o.sample_s) + 1));
    int rc = 0;
    if (ref.h1 == NULL || ref.h2 == NULL || lat == NULL) {
        fprintf(stderr, "out of memory\n");
        rc = 1;
    }
    const scenario_t scenarios[] = {
        {"staircase", o.sample_s, false},
        {"1s-samples", 1.0, false},
        {"every-sample", o.sample_s, true},
    };
    for (size_t i = 0; i < sizeof scenarios / sizeof scenarios[0] && rc == 0; i++) {
        rc = run_scenario(&o, &scenarios[i], &ref, lat);
    }
    free(lat);
    free(ref.h1);
    free(ref.h2);
    return rc == 0 ? 0 : 1;
}
