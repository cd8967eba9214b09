/*
 * plant_csv: the command file of `tank-plant simulate` (CMDS.csv) and the rows of its output (STATES.csv).
 *
 * Command file: first line exactly "t,q_cmd" (surrounding blanks and a CR are ignored), then one
 * "T,Q" row per line: T in s (finite, >= 0, the first row's T must be 0, never decreasing), Q the
 * commanded pump flow in cm^3/s (finite, >= 0). Empty lines are skipped. Each command holds from its T
 * until the next row's T; the last row's T ends the run.
 *
 * Errors: the status, and the caller's tank_error_t (may be NULL) with the file name, the 1-based line and a
 * message that names the problem and what is allowed. No allocation; the caller owns the FILE.
 */
#ifndef TANK_PLANT_CSV_H
#define TANK_PLANT_CSV_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "tank_error.h"

#define PLANT_CSV_LINE_MAX 256

typedef enum {
    PLANT_CSV_OK = 0,
    PLANT_CSV_END,    /* no more rows */
    PLANT_CSV_ERR_IO, /* read or write error */
    PLANT_CSV_ERR_HEADER,
    PLANT_CSV_ERR_SYNTAX,  /* not two comma-separated numbers, or a line too long */
    PLANT_CSV_ERR_TIME,    /* T negative, not finite, decreasing, or the first T is not 0 */
    PLANT_CSV_ERR_COMMAND, /* Q negative or not finite */
    PLANT_CSV_ERR_EMPTY,   /* no row after the header */
} plant_csv_status_t;

typedef struct {
    FILE *in;
    const char *name;
    unsigned line; /* line number of the last line read */
    unsigned rows; /* rows returned */
    double last_t_s;
} plant_csv_reader_t;

/* Reads and checks the header. name is used in messages and must outlive the reader. */
plant_csv_status_t plant_csv_reader_init(plant_csv_reader_t *self, FILE *in, const char *name,
                                         tank_error_t *err);

/* Next row into *t_s, *q_cmd_cm3s: PLANT_CSV_OK, PLANT_CSV_END after the last row (PLANT_CSV_ERR_EMPTY
 * if there was none), or an error with the line number in err. */
plant_csv_status_t plant_csv_next(plant_csv_reader_t *self, double *t_s, double *q_cmd_cm3s,
                                  tank_error_t *err);

/* One output row (STATES.csv). */
typedef struct {
    double t_s;
    double h1_cm, h2_cm;
    double q_pump_cm3s;
    double q12_cm3s;
    double spilled1_cm3, spilled2_cm3;
    double q_cmd_cm3s;
    double qd1_cm3s, qd2_cm3s;
    bool overflow1, overflow2, dry1, dry2;
} plant_csv_state_t;

/* Writes the STATES.csv header line. Returns PLANT_CSV_OK or PLANT_CSV_ERR_IO. */
plant_csv_status_t plant_csv_write_header(FILE *out);

/* Writes one row: t with 12 significant digits (us resolution), the rest with 17 so a reader gets the doubles
 * back exactly. */
plant_csv_status_t plant_csv_write_state(FILE *out, const plant_csv_state_t *state);

#endif
