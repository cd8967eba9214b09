/*
 * tank_error: the one detail record of a failure, for every layer (CONTRIBUTING.md, "Errors").
 *
 * A function that can fail returns its module's status enum (<prefix>_status_t, <PREFIX>_OK = 0, one
 * <PREFIX>_ERR_* per cause, <prefix>_strerror() for a fixed text). When the caller needs more than the
 * status (which key, which line of which file, which signal, which system call), the function also takes a
 * caller-owned `tank_error_t *err` and fills it on failure; err may be NULL when no detail is wanted.
 * Parsers (INI configuration, events files, .fis rule bases, CSV inputs, candump logs) fill file and line.
 *
 * Memory: plain struct, about 800 bytes, owned by the caller (a stack variable is fine); nothing allocates.
 * The set functions never fail: an overlong message is truncated, a NULL err is ignored.
 */
#ifndef TANK_ERROR_H
#define TANK_ERROR_H

#include <stddef.h>

#define TANK_ERROR_MESSAGE_MAX 512u
#define TANK_ERROR_FILE_MAX 256u

typedef struct {
    char file[TANK_ERROR_FILE_MAX];       /* file being read, "" when no file is involved */
    unsigned line;                        /* 1-based line in file; 0 for the whole file or no file */
    int sys_errno;                        /* errno of the failed system call, 0 if none */
    char message[TANK_ERROR_MESSAGE_MAX]; /* what was wrong and what is allowed; "" when no failure */
} tank_error_t;

/* Empties err (no failure). NULL is ignored. */
void tank_error_clear(tank_error_t *err);

/* A failure with no file: message from printf-style fmt; file, line and sys_errno are cleared. */
void tank_error_set(tank_error_t *err, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* A failure at line (1-based, 0 = the whole file) of file (NULL = none). */
void tank_error_set_at(tank_error_t *err, const char *file, unsigned line, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* A failed system call: keeps sys_errno and appends ": <strerror(sys_errno)>" to the message. */
void tank_error_set_errno(tank_error_t *err, int sys_errno, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Places a failure already set (by a call that did not know the file) at line of file (NULL = none),
 * keeping its message and sys_errno. NULL err is ignored. */
void tank_error_locate(tank_error_t *err, const char *file, unsigned line);

/* The text a user sees: "file:line: message", "file: message" or "message". Writes at most size bytes
 * (always terminated when size > 0) and returns buf. */
const char *tank_error_format(const tank_error_t *err, char *buf, size_t size);

#endif
