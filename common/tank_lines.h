/*
 * tank_lines: the one line reader of the text formats the processes load (INI configuration and events
 * files through tank_config, .fis files through controller/algorithms/fis.c).
 *
 * Lines come from an open stream or from a NUL-terminated string, one per call with fgets semantics (the
 * '\n' is kept, the last line may lack it). Lines are counted, so a parser's messages can name the line,
 * and a line too long for the caller's buffer is returned cut to the buffer and remembered (long_line),
 * with the rest of it skipped: the next call returns the next line, and the count stays right.
 *
 * Reading is bounded, so that no input can hang a loader (/dev/zero, /dev/urandom, a huge file, a pipe
 * that never ends a line): at most max_bytes bytes are read (TANK_LINES_MAX_BYTES unless the caller
 * changes it after init), a control character other than tab, CR and LF (NUL, ESC, DEL, ...: never in
 * the text formats, always in /dev/zero and binary files) stops reading at once, and the skipping of a
 * too-long line counts against the same byte limit. After a stop tank_lines_read returns NULL, as at the
 * end of the input, and tank_lines_stop says why (the caller reports it with the file name).
 *
 * Usage:
 *   tank_lines_t src;
 *   tank_lines_init_stream(&src, f);               or tank_lines_init_text(&src, text)
 *   char buf[N];
 *   while (tank_lines_read(&src, buf, sizeof buf) != NULL) {
 *       if (src.long_line != 0) ...                 report "line too long" at src.long_line
 *       ...                                         parse buf, line number src.line
 *   }
 *   if (tank_lines_stop(&src) != TANK_LINES_END) ...   report tank_lines_stop_text at src.stop_line
 *
 * The reader neither opens nor closes the stream (the caller owns it and its error messages), allocates
 * nothing and has no global state.
 */
#ifndef TANK_LINES_H
#define TANK_LINES_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

/* Default bound of the bytes read from one source: 1 MiB, some ten times the largest file a process
 * accepts (4096 events of a 200-character line are 800 kB; a .fis of 256 rules is below 100 kB). */
#define TANK_LINES_MAX_BYTES (1024u * 1024u)

/* Why reading ended. */
typedef enum {
    TANK_LINES_END = 0,    /* end of the input (or not ended yet) */
    TANK_LINES_READ_ERROR, /* the stream reported an error (ferror; errno from the failed read) */
    TANK_LINES_TOO_BIG,    /* more than max_bytes bytes: the rest is not read */
    TANK_LINES_BINARY,     /* a control character (binary_byte): not a text file; the rest is not read */
} tank_lines_stop_t;

typedef struct {
    FILE *stream;       /* or NULL: lines come from text */
    const char *text;   /* the rest of the text when stream is NULL */
    unsigned line;      /* lines returned so far = the number of the line last returned (1-based) */
    unsigned long_line; /* number of the first line that did not fit into the buffer, 0 if none */
    size_t bytes;       /* bytes read so far */
    size_t max_bytes;   /* bound of bytes (TANK_LINES_MAX_BYTES after init; >= 1) */
    tank_lines_stop_t stop;
    unsigned stop_line;        /* the 1-based line at which reading stopped early (TOO_BIG, BINARY) */
    unsigned char binary_byte; /* BINARY: the control character met */
} tank_lines_t;

/* Lines from stream (opened for reading by the caller, which also closes it). */
void tank_lines_init_stream(tank_lines_t *self, FILE *stream);

/* Lines from text (NUL-terminated; it must outlive the reading). */
void tank_lines_init_text(tank_lines_t *self, const char *text);

/* The next line into buf (size >= 2: at most size - 1 characters including the '\n', NUL-terminated),
 * or NULL at the end, on a read error or when a limit stopped reading (see tank_lines_stop; a line cut by
 * the stop is not returned). A line of size - 1 characters before its '\n' still fits (the '\n' is then
 * left out); a longer one is cut to size - 1 characters, the rest is skipped and long_line is set if it
 * is the first. Returns buf. */
char *tank_lines_read(tank_lines_t *self, char *buf, int size);

/* Why reading ended (TANK_LINES_END while it has not or when the input simply ended). */
tank_lines_stop_t tank_lines_stop(const tank_lines_t *self);

/* The problem as text for a message that names the file and the line, e.g. "more than 1048576 bytes;
 * allowed: at most 1048576 bytes" or "control character 0x00 (not a text
 * file); allowed: text, tabs and line ends". "" for
 * TANK_LINES_END. Returns buf. */
const char *tank_lines_stop_text(const tank_lines_t *self, char *buf, size_t size);

/* True if reading the stream failed (ferror); always false for text. */
bool tank_lines_failed(const tank_lines_t *self);

#endif
