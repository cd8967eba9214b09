/*
 * fis: loads the MATLAB Fuzzy Logic Toolbox .fis text format (Mamdani subset) into a fuzzy_config_t.
 *
 * Accepted:
 *   [System]  Name='..'  Type='mamdani'  Version=..(ignored)  NumInputs=n  NumOutputs=n  NumRules=n
 *             AndMethod='min'|'prod'  OrMethod='max'|'probor'  ImpMethod='min'|'prod'
 *             AggMethod='max'|'sum'|'probor'  DefuzzMethod='centroid'|'bisector'|'mom'|'som'|'lom'
 *             DefuzzMode='sampled'|'exact' (optional, tankhil's extension, not MATLAB's: sampled, the
 *             default, is MATLAB's quadrature; exact integrates the aggregated polygon, fuzzy.h)
 *   [InputN] / [OutputN]  Name='..'  Range=[min max]  NumMFs=n
 *             MFk='name':'trimf',[a b c]  |  'trapmf',[a b c d]  |  'gaussmf',[sigma c]
 *   [Rules]   one rule a line: "i1 i2 ... , o1 o2 ... (weight) : connective" with MF indices (0 = not used,
 *             negative = NOT), weight in [0, 1], connective 1 = AND, 2 = OR.
 * [System] comes first; blank lines and lines starting with '%' or '#' are skipped; keys and method names
 * are case-sensitive as MATLAB writes them. The defuzzification resolution is not part of the format: it
 * is set to FUZZY_DEFAULT_RESOLUTION (101, as MATLAB) and the caller may change cfg->resolution.
 *
 * Errors (CONTRIBUTING.md, "Errors": a parser): every function returns a fis_status_t and, when err is
 * not NULL, fills the caller's tank_error_t: message says what was found and what was expected, line is
 * the 1-based line of the problem (0 for whole-file problems such as a missing section, reported with the
 * line of the section it concerns when there is one), file is the path given to fis_load_file ("" for a
 * string or stream), sys_errno is set when the file cannot be opened or closed. On success err is cleared.
 * The parser allocates nothing; lines longer than FIS_MAX_LINE bytes are an error, and so are a file of
 * more than TANK_LINES_MAX_BYTES bytes and a control character (tank_lines.h: /dev/zero cannot hang it).
 * Refused as well, each at its line: a key given twice in a section (a redefined NumMFs), a Range or MF
 * parameter beyond +-FUZZY_MAX_MAGNITUDE (so no width overflows to inf), an MF of zero width or zero
 * everywhere in its variable's range, two rules with one antecedent, and an output that no rule of
 * weight > 0 sets (all weights 0).
 */
#ifndef TANK_FIS_H
#define TANK_FIS_H

#include <stdio.h>

#include "fuzzy.h"
#include "tank_error.h"

#define FIS_MAX_LINE 1024

typedef enum {
    FIS_OK = 0,
    FIS_ERR_NULL,  /* NULL text, stream, path or cfg (err gets no message) */
    FIS_ERR_IO,    /* the file cannot be opened or closed, or is a directory (err: "PATH: cannot open:
                    * <strerror>", sys_errno) */
    FIS_ERR_PARSE, /* malformed or unsupported content, or a read error (err: line and message) */
} fis_status_t;

/* Parses the NUL-terminated text. On error *cfg is unspecified and *err describes the problem. */
fis_status_t fis_parse_string(const char *text, fuzzy_config_t *cfg, tank_error_t *err);

/* Parses everything readable from stream. */
fis_status_t fis_parse_stream(FILE *stream, fuzzy_config_t *cfg, tank_error_t *err);

/* Opens, parses and closes path; err->file is path for every error of the file. */
fis_status_t fis_load_file(const char *path, fuzzy_config_t *cfg, tank_error_t *err);

/* A fixed text for status. Never NULL. */
const char *fis_strerror(fis_status_t status);

#endif
