#include "plant_csv.h"

#include "tank_fmt.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Reads one line without its newline into buf. Returns 1 for a line, 0 at end of file, -1 for a line that
 * does not fit (the rest of it is consumed), -2 for a read error. */
static int plant_csv_read_line(plant_csv_reader_t *self, char *buf, size_t size)
{
    if (fgets(buf, (int)size, self->in) == NULL) {
        return ferror(self->in) ? -2 : 0;
    }
    ++self->line;
    size_t len = strlen(buf);
    if (len > 0 && buf[len - 1] == '\n') {
        buf[--len] = '\0';
    } else if (!feof(self->in)) {
        int c;
        while ((c = fgetc(self->in)) != EOF && c != '\n') {
        }
        return -1;
    }
    if (len > 0 && buf[len - 1] == '\r') {
        buf[--len] = '\0';
    }
    return 1;
}

static char *plant_csv_trim(char *s)
{
    while (isspace((unsigned char)*s)) {
        ++s;
    }
    size_t len = strlen(s);
    while (len > 0 && isspace((unsigned char)s[len - 1])) {
        s[--len] = '\0';
    }
    return s;
}

/* Parses a whole field as a number: strtod must consume all of it (blanks around are allowed). */
static bool plant_csv_number(char *field, double *out)
{
    char *s = plant_csv_trim(field);
    if (*s == '\0') {
        return false;
    }
    char *end = NULL;
    errno = 0;
    const double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE) {
        return false;
    }
    *out = v;
    return true;
}

plant_csv_status_t plant_csv_reader_init(plant_csv_reader_t *self, FILE *in, const char *name,
                                         tank_error_t *err)
{
    memset(self, 0, sizeof(*self));
    self->in = in;
    self->name = name;
    tank_error_clear(err);
    char buf[PLANT_CSV_LINE_MAX];
    const int r = plant_csv_read_line(self, buf, sizeof(buf));
    if (r == -2) {
        tank_error_set_at(err, name, 0, "read error");
        return PLANT_CSV_ERR_IO;
    }
    if (r == 1) {
        char *fields = plant_csv_trim(buf);
        char *comma = strchr(fields, ',');
        if (comma != NULL) {
            *comma = '\0';
            if (strcmp(plant_csv_trim(fields), "t") == 0 && strcmp(plant_csv_trim(comma + 1), "q_cmd") == 0) {
                return PLANT_CSV_OK;
            }
        }
    }
    tank_error_set_at(err, name, 1, "bad header; expected the first line to be 't,q_cmd'");
    return PLANT_CSV_ERR_HEADER;
}

plant_csv_status_t plant_csv_next(plant_csv_reader_t *self, double *t_s, double *q_cmd_cm3s,
                                  tank_error_t *err)
{
    char buf[PLANT_CSV_LINE_MAX];
    for (;;) {
        const int r = plant_csv_read_line(self, buf, sizeof(buf));
        if (r == -2) {
            tank_error_set_at(err, self->name, self->line + 1u, "read error");
            return PLANT_CSV_ERR_IO;
        }
        if (r == 0) {
            if (self->rows == 0) {
                tank_error_set_at(err, self->name, self->line,
                                  "no command rows after the header; expected 't,q_cmd' rows");
                return PLANT_CSV_ERR_EMPTY;
            }
            return PLANT_CSV_END;
        }
        if (r == -1) {
            tank_error_set_at(err, self->name, self->line, "line longer than %d characters",
                              PLANT_CSV_LINE_MAX - 2);
            return PLANT_CSV_ERR_SYNTAX;
        }
        if (*plant_csv_trim(buf) != '\0') {
            break;
        }
    }
    char *comma = strchr(buf, ',');
    double t = 0.0;
    double q = 0.0;
    if (comma == NULL || strchr(comma + 1, ',') != NULL) {
        tank_error_set_at(err, self->name, self->line, "expected two comma-separated numbers 't,q_cmd'");
        return PLANT_CSV_ERR_SYNTAX;
    }
    *comma = '\0';
    if (!plant_csv_number(buf, &t) || !plant_csv_number(comma + 1, &q)) {
        tank_error_set_at(err, self->name, self->line,
                          "not a number; expected two comma-separated numbers 't,q_cmd'");
        return PLANT_CSV_ERR_SYNTAX;
    }
    if (!isfinite(t) || t < 0.0) {
        tank_error_set_at(err, self->name, self->line, "t = %g s: expected a finite time >= 0 s", t);
        return PLANT_CSV_ERR_TIME;
    }
    if (self->rows == 0 && t > 0.0) { /* t >= 0 here */
        tank_error_set_at(err, self->name, self->line, "t = %g s: the first row must be at t = 0 s", t);
        return PLANT_CSV_ERR_TIME;
    }
    if (self->rows > 0 && t < self->last_t_s) {
        tank_error_set_at(err, self->name, self->line,
                          "t = %g s is before the previous row's %g s; t must not decrease", t,
                          self->last_t_s);
        return PLANT_CSV_ERR_TIME;
    }
    if (!isfinite(q) || q < 0.0) {
        tank_error_set_at(err, self->name, self->line,
                          "q_cmd = %g cm^3/s: expected a finite flow >= 0 cm^3/s", q);
        return PLANT_CSV_ERR_COMMAND;
    }
    self->last_t_s = t;
    ++self->rows;
    *t_s = t;
    *q_cmd_cm3s = q;
    return PLANT_CSV_OK;
}

plant_csv_status_t plant_csv_write_header(FILE *out)
{
    if (fputs("t,h1,h2,q_pump,q12,spilled1,spilled2,q_cmd,qd1,qd2,overflow1,overflow2,dry1,dry2\n", out) <
        0) {
        return PLANT_CSV_ERR_IO;
    }
    return PLANT_CSV_OK;
}

plant_csv_status_t plant_csv_write_state(FILE *out, const plant_csv_state_t *s)
{
    /* tank_fmt_g writes what "%.12g" and "%.17g" would (the same bytes as a single fprintf of the row),
     * at a fraction of printf's cost: a one-hour simulate writes 360 001 rows of ten numbers. */
    const double values[10] = {s->t_s,          s->h1_cm,        s->h2_cm,      s->q_pump_cm3s, s->q12_cm3s,
                               s->spilled1_cm3, s->spilled2_cm3, s->q_cmd_cm3s, s->qd1_cm3s,    s->qd2_cm3s};
    char row[10 * TANK_FMT_G_MIN + 32];
    size_t n = 0;
    for (size_t i = 0; i < 10; i++) {
        const int len = tank_fmt_g(row + n, sizeof row - n, values[i], i == 0 ? 12 : 17);
        if (len < 0) {
            return PLANT_CSV_ERR_IO;
        }
        n += (size_t)len;
        row[n++] = ',';
    }
    const bool flags[4] = {s->overflow1, s->overflow2, s->dry1, s->dry2};
    for (size_t i = 0; i < 4; i++) {
        row[n++] = flags[i] ? '1' : '0';
        row[n++] = i == 3 ? '\n' : ',';
    }
    return fwrite(row, 1, n, out) == n ? PLANT_CSV_OK : PLANT_CSV_ERR_IO;
}
