#include "plant_simulate.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_host.h"
#include "plant_csv.h"
#include "tank_model.h"

typedef struct {
    double t_s;
    double q_cm3s;
} plant_simulate_row_t;

typedef struct {
    plant_simulate_row_t *rows;
    size_t n;
    size_t cap;
} plant_simulate_rows_t;

static bool plant_simulate_push(plant_simulate_rows_t *rows, double t_s, double q_cm3s)
{
    if (rows->n == rows->cap) {
        const size_t cap = rows->cap == 0 ? 256 : rows->cap * 2;
        plant_simulate_row_t *grown = realloc(rows->rows, cap * sizeof(*grown));
        if (grown == NULL) {
            return false;
        }
        rows->rows = grown;
        rows->cap = cap;
    }
    rows->rows[rows->n].t_s = t_s;
    rows->rows[rows->n].q_cm3s = q_cm3s;
    ++rows->n;
    return true;
}

static plant_simulate_status_t plant_simulate_read(FILE *in, const char *in_name, plant_simulate_rows_t *rows,
                                                   tank_error_t *err)
{
    plant_csv_reader_t reader;
    plant_csv_status_t st = plant_csv_reader_init(&reader, in, in_name, err);
    while (st == PLANT_CSV_OK) {
        double t = 0.0;
        double q = 0.0;
        st = plant_csv_next(&reader, &t, &q, err);
        if (st == PLANT_CSV_OK && !plant_simulate_push(rows, t, q)) {
            tank_error_set_at(err, in_name, 0, "out of memory after %zu rows", rows->n);
            return PLANT_SIMULATE_ERR_IO;
        }
    }
    if (st != PLANT_CSV_END) {
        return st == PLANT_CSV_ERR_IO ? PLANT_SIMULATE_ERR_IO : PLANT_SIMULATE_ERR_INPUT;
    }
    return PLANT_SIMULATE_OK;
}

typedef struct {
    tank_model_t model;
    fmu_host_t *fmu;    /* model.kind = fmu: the plant instead of model */
    plant_config_t cfg; /* run-time keys change here when events are applied */
    tank_config_events_t *events;
    const volatile sig_atomic_t *stop;
    double q_cmd_cm3s; /* command in force */
    double t_s;        /* time the model has reached */
    tank_error_t *err;
} plant_simulate_t;

static plant_simulate_status_t plant_simulate_failed(plant_simulate_t *sim, tank_model_status_t st,
                                                     const char *what, const char *detail)
{
    tank_error_set(sim->err, "plant model failed at t = %.6f s (%s): %s: %s", sim->t_s, what,
                   tank_model_strerror(st), detail);
    return PLANT_SIMULATE_ERR_MODEL;
}

static plant_simulate_status_t plant_simulate_fmu_failed(plant_simulate_t *sim, fmu_host_status_t st,
                                                         const char *what, const char *detail)
{
    tank_error_set(sim->err, "plant FMU failed at t = %.6f s (%s): %s: %s", sim->t_s, what,
                   fmu_host_strerror(st), detail);
    return PLANT_SIMULATE_ERR_MODEL;
}

static plant_simulate_status_t plant_simulate_command(plant_simulate_t *sim, double q_cm3s)
{
    sim->q_cmd_cm3s = q_cm3s;
    tank_error_t model_err;
    if (sim->fmu != NULL) {
        /* The builtin model's clamp to [0, model.qmax], so that both kinds see the same command. */
        const double qc = fmin(fmax(q_cm3s, 0.0), sim->cfg.model.qmax_cm3s);
        const fmu_host_status_t fst = fmu_host_set_inputs(sim->fmu, qc, sim->cfg.disturbance.qd1_cm3s,
                                                          sim->cfg.disturbance.qd2_cm3s, &model_err);
        return fst == FMU_HOST_OK ? PLANT_SIMULATE_OK
                                  : plant_simulate_fmu_failed(sim, fst, "new command", model_err.message);
    }
    const tank_model_status_t st = tank_model_set_inputs(&sim->model, q_cm3s, sim->cfg.disturbance.qd1_cm3s,
                                                         sim->cfg.disturbance.qd2_cm3s, &model_err);
    return st == TANK_MODEL_OK ? PLANT_SIMULATE_OK
                               : plant_simulate_failed(sim, st, "new command", model_err.message);
}

/* Applies the events due at t_us to the configuration, then hands the model its new inputs. */
static plant_simulate_status_t plant_simulate_events(plant_simulate_t *sim, uint64_t t_us)
{
    if (sim->events == NULL) {
        return PLANT_SIMULATE_OK;
    }
    bool any = false;
    const tank_config_event_t *ev;
    while ((ev = tank_config_events_due(sim->events, t_us)) != NULL) {
        tank_config_event_apply(ev, &sim->cfg);
        any = true;
    }
    if (!any) {
        return PLANT_SIMULATE_OK;
    }
    if (sim->fmu != NULL) {
        /* Outlet coefficients belong to the builtin model; an FMU gets the new disturbances only. */
        return plant_simulate_command(sim, sim->q_cmd_cm3s);
    }
    tank_error_t model_err;
    const tank_model_status_t st = tank_model_set_coefficients(
        &sim->model, sim->cfg.model.a1, sim->cfg.model.a2, sim->cfg.model.a3, &model_err);
    if (st != TANK_MODEL_OK) {
        return plant_simulate_failed(sim, st, "event", model_err.message);
    }
    return plant_simulate_command(sim, sim->q_cmd_cm3s);
}

/* Advances the model to t_s. stop_t_s is the time of the next input change (command row or event):
 * the integrator steps freely up to it and the samples before it are interpolated (tank_model.h). */
static plant_simulate_status_t plant_simulate_advance_to(plant_simulate_t *sim, double t_s, double stop_t_s)
{
    /* Command times that coincide with the model's time to round-off need no step. */
    if (t_s - sim->t_s > 1e-12 && sim->fmu != NULL) {
        tank_error_t fmu_err;
        const fmu_host_status_t fst = fmu_host_step(sim->fmu, t_s - sim->t_s, &fmu_err);
        if (fst != FMU_HOST_OK) {
            return plant_simulate_fmu_failed(sim, fst, "step", fmu_err.message);
        }
    } else if (t_s - sim->t_s > 1e-12) {
        tank_error_t model_err;
        const tank_model_status_t st =
            tank_model_advance_within(&sim->model, t_s - sim->t_s, stop_t_s, &model_err);
        if (st != TANK_MODEL_OK) {
            return plant_simulate_failed(sim, st, "advance", model_err.message);
        }
    }
    sim->t_s = t_s;
    return PLANT_SIMULATE_OK;
}

static plant_simulate_status_t plant_simulate_write(plant_simulate_t *sim, FILE *out, double t_s)
{
    tank_model_state_t s;
    tank_model_status_t st = TANK_MODEL_OK;
    if (sim->fmu != NULL) {
        fmu_host_outputs_t o;
        fmu_host_outputs(sim->fmu, &o);
        memset(&s, 0, sizeof(s));
        s.h1_cm = o.h1_cm;
        s.h2_cm = o.h2_cm;
        s.qc_cm3s = fmin(fmax(sim->q_cmd_cm3s, 0.0), sim->cfg.model.qmax_cm3s);
        s.qp_cm3s = o.has_qp ? o.qp_cm3s : s.qc_cm3s;
    } else {
        st = tank_model_state(&sim->model, &s);
    }
    if (st != TANK_MODEL_OK) {
        /* Only an uninitialised model has no state, and the status says all there is. */
        return plant_simulate_failed(sim, st, "state", "");
    }
    const plant_csv_state_t row = {
        .t_s = t_s,
        .h1_cm = s.h1_cm,
        .h2_cm = s.h2_cm,
        .q_pump_cm3s = s.qp_cm3s,
        .q12_cm3s = s.q12_cm3s,
        .spilled1_cm3 = s.vol_spilled1_cm3,
        .spilled2_cm3 = s.vol_spilled2_cm3,
        .q_cmd_cm3s = s.qc_cm3s,
        .qd1_cm3s = sim->cfg.disturbance.qd1_cm3s,
        .qd2_cm3s = sim->cfg.disturbance.qd2_cm3s,
        .overflow1 = s.overflow1,
        .overflow2 = s.overflow2,
        .dry1 = s.dry1,
        .dry2 = s.dry2,
    };
    if (plant_csv_write_state(out, &row) != PLANT_CSV_OK) {
        tank_error_set(sim->err, "cannot write the output at t = %.6f s", t_s);
        return PLANT_SIMULATE_ERR_IO;
    }
    return PLANT_SIMULATE_OK;
}

/* The time of the next input change after the current sample: the next command row, or the sample at
 * which the next configuration event is applied (events are applied at sample instants), or the end. */
static double next_change_s(const plant_simulate_t *sim, const plant_simulate_rows_t *rows, size_t next,
                            double t_end, double period_s)
{
    double t = next < rows->n ? rows->rows[next].t_s : t_end;
    if (sim->events != NULL && tank_config_events_pending(sim->events) > 0) {
        const double t_ev = (double)sim->events->items[sim->events->next].t_us / 1e6;
        t = fmin(t, ceil(t_ev / period_s - 1e-9) * period_s);
    }
    return t;
}

static plant_simulate_status_t plant_simulate_loop(plant_simulate_t *sim, const plant_simulate_rows_t *rows,
                                                   FILE *out)
{
    const uint64_t period_us = plant_config_period_us(&sim->cfg);
    const double t_end = rows->rows[rows->n - 1].t_s;
    const uint64_t n_samples = (uint64_t)floor(t_end * 1e6 / (double)period_us + 1e-9);
    size_t next = 1; /* first row not applied yet */
    const double period_s = (double)period_us / 1e6;
    plant_simulate_status_t st = plant_simulate_command(sim, rows->rows[0].q_cm3s);
    if (plant_csv_write_header(out) != PLANT_CSV_OK) {
        tank_error_set(sim->err, "cannot write the output header");
        return PLANT_SIMULATE_ERR_IO;
    }
    for (uint64_t k = 0; st == PLANT_SIMULATE_OK; ++k) {
        const double t_k = (double)(k * period_us) / 1e6;
        while (st == PLANT_SIMULATE_OK && next < rows->n && rows->rows[next].t_s <= t_k + 1e-12) {
            st = plant_simulate_command(sim, rows->rows[next++].q_cm3s);
        }
        if (st == PLANT_SIMULATE_OK) {
            st = plant_simulate_events(sim, k * period_us);
        }
        if (st == PLANT_SIMULATE_OK) {
            st = plant_simulate_write(sim, out, t_k);
        }
        if (k == n_samples) {
            break;
        }
        if (st == PLANT_SIMULATE_OK && sim->stop != NULL && *sim->stop != 0) {
            tank_error_set(sim->err, "stopped by a signal at t = %.6f s (rows up to it written)", t_k);
            st = PLANT_SIMULATE_STOPPED;
            break;
        }
        const double t_next = (double)((k + 1) * period_us) / 1e6;
        /* Commands that change between two sample instants take effect at their own time. */
        while (st == PLANT_SIMULATE_OK && next < rows->n && rows->rows[next].t_s < t_next - 1e-12) {
            st = plant_simulate_advance_to(sim, rows->rows[next].t_s, 0.0);
            if (st == PLANT_SIMULATE_OK) {
                st = plant_simulate_command(sim, rows->rows[next++].q_cm3s);
            }
        }
        if (st == PLANT_SIMULATE_OK) {
            st = plant_simulate_advance_to(sim, t_next, next_change_s(sim, rows, next, t_end, period_s));
        }
    }
    return st;
}

/* model.kind = fmu: opens the FMU; one that cannot vary its step size takes only command times on the
 * time.period grid (the integration stops at every command change). */
static plant_simulate_status_t plant_simulate_open_fmu(plant_simulate_t *sim,
                                                       const plant_simulate_rows_t *rows)
{
    fmu_host_config_t fcfg;
    plant_config_fmu(&sim->cfg, &fcfg);
    tank_error_t fmu_err;
    if (fmu_host_open(&sim->fmu, &fcfg, &fmu_err) != FMU_HOST_OK) {
        tank_error_set(sim->err, "model.fmu: %s", fmu_err.message);
        return PLANT_SIMULATE_ERR_CONFIG;
    }
    if (fmu_host_variable_step(sim->fmu)) {
        return PLANT_SIMULATE_OK;
    }
    for (size_t i = 0; i < rows->n; ++i) {
        const double k = rows->rows[i].t_s / fcfg.step_s;
        if (fabs(k - round(k)) > 1e-6) {
            tank_error_set(
                sim->err,
                "command at t = %g s: between two samples, but %s cannot vary its communication step "
                "size (canHandleVariableCommunicationStepSize = false); allowed: multiples of "
                "time.period = %g s",
                rows->rows[i].t_s, fmu_host_describe(sim->fmu), fcfg.step_s);
            return PLANT_SIMULATE_ERR_CONFIG;
        }
    }
    return PLANT_SIMULATE_OK;
}

plant_simulate_status_t plant_simulate_run(const plant_config_t *cfg, tank_config_events_t *events, FILE *in,
                                           const char *in_name, FILE *out, tank_model_stats_t *stats,
                                           const volatile sig_atomic_t *stop, tank_error_t *err)
{
    tank_error_clear(err);
    if (stats != NULL) {
        memset(stats, 0, sizeof(*stats));
    }
    plant_simulate_rows_t rows = {NULL, 0, 0};
    plant_simulate_status_t st = plant_simulate_read(in, in_name, &rows, err);
    if (st != PLANT_SIMULATE_OK) {
        free(rows.rows);
        return st;
    }
    static const plant_simulate_t zero;
    plant_simulate_t *sim = malloc(sizeof(*sim));
    if (sim == NULL) {
        free(rows.rows);
        tank_error_set(err, "out of memory");
        return PLANT_SIMULATE_ERR_IO;
    }
    *sim = zero;
    sim->cfg = *cfg;
    sim->events = events;
    sim->stop = stop;
    sim->err = err;
    tank_model_config_t model_cfg;
    plant_config_model(&sim->cfg, &model_cfg);
    tank_error_t model_err;
    if (sim->cfg.model.kind == PLANT_MODEL_FMU) {
        st = plant_simulate_open_fmu(sim, &rows);
        if (st == PLANT_SIMULATE_OK) {
            st = plant_simulate_loop(sim, &rows, out);
        }
    } else if (tank_model_init(&sim->model, &model_cfg, &model_err) != TANK_MODEL_OK) {
        tank_error_set(err, "model: %s", model_err.message);
        st = PLANT_SIMULATE_ERR_CONFIG;
    } else {
        st = plant_simulate_loop(sim, &rows, out);
        if (stats != NULL && tank_model_stats(&sim->model, stats) != TANK_MODEL_OK) {
            memset(stats, 0, sizeof(*stats));
        }
    }
    if ((st == PLANT_SIMULATE_OK || st == PLANT_SIMULATE_STOPPED) && fflush(out) != 0) {
        tank_error_set(err, "cannot write the output");
        st = PLANT_SIMULATE_ERR_IO;
    }
    tank_model_destroy(&sim->model);
    fmu_host_close(sim->fmu);
    free(sim);
    free(rows.rows);
    return st;
}
