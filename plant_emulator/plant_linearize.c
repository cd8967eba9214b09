/* `tank-plant linearize`: report of tank_linearize for the configured rig (plant_linearize.h). */
#include "plant_linearize.h"

#include <math.h>

#include "tank_linearize.h"

/* Write errors are not checked call by call: fflush and ferror at the end catch any of them.
 * Enough digits that a reader recomputes the figures; %.10g never prints a NaN here (all finite). */
#define NUM "%.10g"

static void json_row(FILE *out, const double *row, int n)
{
    fputc('[', out);
    for (int j = 0; j < n; j++) {
        fprintf(out, "%s" NUM, j > 0 ? ", " : "", row[j]);
    }
    fputc(']', out);
}

static void json_tf(FILE *out, const char *name, const tank_linearize_tf_t *tf, bool last)
{
    fprintf(out, "    \"%s\": {\"num\": ", name);
    json_row(out, tf->num, tf->num_degree + 1);
    fputs(", \"den\": ", out);
    json_row(out, tf->den, tf->den_degree + 1);
    fprintf(out, ", \"dc_gain\": " NUM "}%s\n", tank_linearize_dc_gain(tf), last ? "" : ",");
}

static void write_json(FILE *out, const tank_linearization_t *lin, const plant_config_t *cfg)
{
    fprintf(out, "{\n  \"h2_cm\": " NUM ",\n  \"h1_cm\": " NUM ",\n  \"qp_cm3s\": " NUM ",\n", lin->h2_cm,
            lin->h1_cm, lin->qp_cm3s);
    fputs("  \"states\": [\"h1\", \"h2\", \"qp\"],\n  \"inputs\": [\"q_cmd\", \"qd1\", \"qd2\"],\n"
          "  \"outputs\": [\"h1\", \"h2\"],\n",
          out);
    fputs("  \"A\": [", out);
    for (int i = 0; i < TANK_LINEARIZE_N_STATE; i++) {
        fputs(i > 0 ? ", " : "", out);
        json_row(out, lin->a[i], TANK_LINEARIZE_N_STATE);
    }
    fputs("],\n  \"B\": [", out);
    for (int i = 0; i < TANK_LINEARIZE_N_STATE; i++) {
        fputs(i > 0 ? ", " : "", out);
        json_row(out, lin->b[i], TANK_LINEARIZE_N_INPUT);
    }
    fputs("],\n  \"C\": [", out);
    for (int i = 0; i < TANK_LINEARIZE_N_OUTPUT; i++) {
        fputs(i > 0 ? ", " : "", out);
        json_row(out, lin->c[i], TANK_LINEARIZE_N_STATE);
    }
    fputs("],\n  \"D\": [", out);
    for (int i = 0; i < TANK_LINEARIZE_N_OUTPUT; i++) {
        fputs(i > 0 ? ", " : "", out);
        json_row(out, lin->d[i], TANK_LINEARIZE_N_INPUT);
    }
    fputs("],\n  \"tf\": {\n", out);
    json_tf(out, "q_cmd->h2", &lin->q_cmd_h2, false);
    json_tf(out, "q_cmd->h1", &lin->q_cmd_h1, false);
    json_tf(out, "qd2->h2", &lin->qd2_h2, false);
    json_tf(out, "qp->h2", &lin->qp_h2, true);
    fputs("  },\n  \"poles\": ", out);
    json_row(out, lin->poles, TANK_LINEARIZE_N_STATE);
    double tau[TANK_LINEARIZE_N_STATE];
    for (int i = 0; i < TANK_LINEARIZE_N_STATE; i++) {
        tau[i] = -1.0 / lin->poles[i];
    }
    fputs(",\n  \"time_constants_s\": ", out);
    json_row(out, tau, TANK_LINEARIZE_N_STATE);
    fprintf(out,
            ",\n  \"dc_gain_h2_cm_per_cm3s\": " NUM ",\n  \"pump_lag_s\": " NUM ",\n  \"qmax_cm3s\": " NUM
            ",\n  \"sensor_delay_s\": " NUM ",\n  \"sample_period_s\": " NUM ",\n",
            tank_linearize_dc_gain(&lin->q_cmd_h2), cfg->model.tc_s, cfg->model.qmax_cm3s,
            cfg->level2.delay_s, cfg->time.period_s);
    const tank_linearize_paper_t *p = &lin->paper;
    fprintf(out,
            "  \"paper\": {\"tau1_s\": " NUM ", \"tau2_s\": " NUM ", \"k1\": " NUM ", \"k2\": " NUM
            ", \"k12\": " NUM ", \"k21\": " NUM "}\n}\n",
            p->tau1_s, p->tau2_s, p->k1_s_cm2, p->k2_s_cm2, p->k12, p->k21);
}

static void text_poly(FILE *out, const double *c, int degree)
{
    for (int i = 0; i <= degree; i++) {
        const int power = degree - i;
        const double v = c[i];
        if (i > 0) {
            fputs(v < 0.0 ? " - " : " + ", out);
        } else if (v < 0.0) {
            fputc('-', out);
        }
        fprintf(out, "%.6g", fabs(v));
        if (power > 1) {
            fprintf(out, " s^%d", power);
        } else if (power == 1) {
            fputs(" s", out);
        }
    }
}

static void text_tf(FILE *out, const char *name, const tank_linearize_tf_t *tf)
{
    fprintf(out, "  %-10s (", name);
    text_poly(out, tf->num, tf->num_degree);
    fputs(") / (", out);
    text_poly(out, tf->den, tf->den_degree);
    fprintf(out, ")   DC gain %.6g cm per cm^3/s\n", tank_linearize_dc_gain(tf));
}

static void text_matrix(FILE *out, const char *name, const double *m, int rows, int cols)
{
    for (int i = 0; i < rows; i++) {
        fprintf(out, "  %s %s [", i == 0 ? name : " ", i == 0 ? "=" : " ");
        for (int j = 0; j < cols; j++) {
            fprintf(out, " %12.6g", m[i * cols + j]);
        }
        fputs(" ]\n", out);
    }
}

static void write_text(FILE *out, const tank_linearization_t *lin, const plant_config_t *cfg)
{
    fprintf(out,
            "Operating point (no disturbance flow): H2 = %.6g cm, H1 = H2 (1 + (a2/a3)^2) = %.6g cm,\n"
            "  Qp = a1 sqrt(H1) + a2 sqrt(H2) = %.6g cm^3/s (pump limit %g cm^3/s, lag Tc = %g s)\n",
            lin->h2_cm, lin->h1_cm, lin->qp_cm3s, cfg->model.qmax_cm3s, cfg->model.tc_s);
    fputs("States x = (h1 cm, h2 cm, qp cm^3/s), inputs u = (q_cmd, qd1, qd2) cm^3/s, outputs y = (h1, h2) "
          "cm,\n"
          "deviations from the operating point: dx/dt = A x + B u, y = C x + D u\n",
          out);
    text_matrix(out, "A", &lin->a[0][0], TANK_LINEARIZE_N_STATE, TANK_LINEARIZE_N_STATE);
    text_matrix(out, "B", &lin->b[0][0], TANK_LINEARIZE_N_STATE, TANK_LINEARIZE_N_INPUT);
    text_matrix(out, "C", &lin->c[0][0], TANK_LINEARIZE_N_OUTPUT, TANK_LINEARIZE_N_STATE);
    text_matrix(out, "D", &lin->d[0][0], TANK_LINEARIZE_N_OUTPUT, TANK_LINEARIZE_N_INPUT);
    fputs("Transfer functions:\n", out);
    text_tf(out, "q_cmd->h2", &lin->q_cmd_h2);
    text_tf(out, "q_cmd->h1", &lin->q_cmd_h1);
    text_tf(out, "qd2->h2", &lin->qd2_h2);
    text_tf(out, "qp->h2", &lin->qp_h2);
    fputs("Poles (1/s) and time constants:", out);
    for (int i = 0; i < TANK_LINEARIZE_N_STATE; i++) {
        fprintf(out, "  %.6g (%.4g s)", lin->poles[i], -1.0 / lin->poles[i]);
    }
    const tank_linearize_paper_t *p = &lin->paper;
    fprintf(out,
            "\nPaper eq. (21)-(23) at this point: tau1 = %.5g s, tau2 = %.5g s, K1 = %.5g, K2 = %.5g, K12 = "
            "%.5g, "
            "K21 = %.5g\n",
            p->tau1_s, p->tau2_s, p->k1_s_cm2, p->k2_s_cm2, p->k12, p->k21);
    fprintf(out, "Tank-2 sensor delay (level2.delay) %g s, plant period %g s: not part of the model above.\n",
            cfg->level2.delay_s, cfg->time.period_s);
}

plant_linearize_status_t plant_linearize_report(const plant_config_t *cfg, double h2_cm, bool json, FILE *out,
                                                tank_error_t *err)
{
    tank_model_config_t model;
    plant_config_model(cfg, &model);
    tank_linearization_t lin;
    if (tank_linearize(&model, h2_cm, &lin, err) != TANK_LINEARIZE_OK) {
        return PLANT_LINEARIZE_ERR_POINT;
    }
    if (json) {
        write_json(out, &lin, cfg);
    } else {
        write_text(out, &lin, cfg);
    }
    if (fflush(out) != 0 || ferror(out)) {
        tank_error_set(err, "writing the linearisation failed");
        return PLANT_LINEARIZE_ERR_IO;
    }
    return PLANT_LINEARIZE_OK;
}
