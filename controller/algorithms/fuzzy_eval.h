/*
 * fuzzy_eval: the `tank-controller fuzzy-eval --fis FILE` tool, as a library function so that the
 * controller's main dispatches to it and tests run it in-process on memory streams.
 *
 * Reads input vectors from `in`, one per line, numbers separated by spaces and/or commas in the FIS input
 * order; blank lines and lines starting with '#' are skipped. For each vector prints the crisp outputs in
 * FIS output order, space-separated, %.9g, one line. A bad line (wrong count, not a number, not finite, too
 * long) is reported on `err` as "line N: <problem>" and skipped; inputs outside their range are clamped
 * and reported as a warning; a vector for which no rule fires prints the mid-range for that output and a
 * warning. Exit status: 0 all lines good, 1 some line was bad, 2 usage error or the .fis file did not load.
 */
#ifndef TANK_FUZZY_EVAL_H
#define TANK_FUZZY_EVAL_H

#include <stdio.h>

#define FUZZY_EVAL_MAX_LINE 4096

/* argv[0] is the command name (e.g. "fuzzy-eval"); options: --fis FILE (required), --resolution N,
 * --exact, --digits N, --help. Writes only to out and err. */
int fuzzy_eval_main(int argc, char **argv, FILE *in, FILE *out, FILE *err);

#endif
