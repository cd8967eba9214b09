/*
 * tank_lines: the one line reader of the text formats the processes load (INI configuration and events
 * files through tank_config, .fis files through controller/algorithms/fis.c).
 *
 * Lines come from an open stream or from a NUL-terminated string, one per call with fgets semantics (the
 * '\n' is kept, the last line may lack it). Lines are counted, so a parser's messages can name the line,
 * and a line too long for the caller's buffer is returned cut to the buffer and remembered (long_line),
 * with the rest of it skipped: the next call returns the next line, and the count stays right.
 *
 * Usage:
 *   tank_lines_t src;
 *   tank_lines_init_stream(&src, f);               or tank_lines_init_text(&src, text)
 *   char buf[N];
 *   while (tank_lines_read(&src, buf, sizeof buf) != NULL) {
 *       if (src.long_line != 0) ...                 report "line too long" at src.long_line
 *       ...                                         parse buf, line number src.line
 *   }
 *   if (tank_lines_failed(&src)) ...                report a read error
 *
 * The reader neither opens nor closes the stream (the caller owns it and its error messages), allocates
 * nothing and has no global state.
 */
#ifndef TANK_LINES_H
#define TANK_LINES_H

#include <stdbool.h>
#include <stdio.h>

typedef struct {
    FILE *stream;       /* or NULL: lines come from text */
    const char *text;   /* the rest of the text when stream is NULL */
    unsigned line;      /* lines returned so far = the number of the line last returned (1-based) */
    unsigned long_line; /* number of the first line that did not fit into the buffer, 0 if none */
} tank_lines_t;

/* Lines from stream (opened for reading by the caller, which also closes it). */
void tank_lines_init_stream(tank_lines_t *self, FILE *stream);

/* Lines from text (NUL-terminated; it must outlive the reading). */
void tank_lines_init_text(tank_lines_t *self, const char *text);

/* The next line into buf (size >= 2: at most size - 1 characters including the '\n', NUL-terminated),
 * or NULL at the end (or on a read error, see tank_lines_failed). A line of size - 1 characters before
 * its '\n' still fits (the '\n' is then left out); a longer one is cut to size - 1 characters, the rest is
 * skipped and long_line is set if it is the first. Returns buf. */
char *tank_lines_read(tank_lines_t *self, char *buf, int size);

/* True if reading the stream failed (ferror); always false for text. */
bool tank_lines_failed(const tank_lines_t *self);

#endif
