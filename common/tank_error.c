#include "tank_error.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

void tank_error_clear(tank_error_t *err)
{
    if (err == NULL) {
        return;
    }
    err->file[0] = '\0';
    err->line = 0;
    err->sys_errno = 0;
    err->message[0] = '\0';
}

__attribute__((format(printf, 2, 0))) static void set_message(tank_error_t *err, const char *fmt, va_list ap)
{
    /* vsnprintf truncates and terminates; a negative result (an encoding error) leaves an empty text. */
    if (vsnprintf(err->message, sizeof err->message, fmt, ap) < 0) {
        err->message[0] = '\0';
    }
}

void tank_error_set(tank_error_t *err, const char *fmt, ...)
{
    if (err == NULL) {
        return;
    }
    tank_error_clear(err);
    va_list ap;
    va_start(ap, fmt);
    set_message(err, fmt, ap);
    va_end(ap);
}

void tank_error_set_at(tank_error_t *err, const char *file, unsigned line, const char *fmt, ...)
{
    if (err == NULL) {
        return;
    }
    tank_error_clear(err);
    if (file != NULL) {
        (void)snprintf(err->file, sizeof err->file, "%s", file);
    }
    err->line = line;
    va_list ap;
    va_start(ap, fmt);
    set_message(err, fmt, ap);
    va_end(ap);
}

void tank_error_set_errno(tank_error_t *err, int sys_errno, const char *fmt, ...)
{
    if (err == NULL) {
        return;
    }
    tank_error_clear(err);
    va_list ap;
    va_start(ap, fmt);
    set_message(err, fmt, ap);
    va_end(ap);
    err->sys_errno = sys_errno;
    const size_t used = strlen(err->message);
    (void)snprintf(err->message + used, sizeof err->message - used, ": %s", strerror(sys_errno));
}

void tank_error_locate(tank_error_t *err, const char *file, unsigned line)
{
    if (err == NULL) {
        return;
    }
    err->file[0] = '\0';
    if (file != NULL) {
        (void)snprintf(err->file, sizeof err->file, "%s", file);
    }
    err->line = line;
}

const char *tank_error_format(const tank_error_t *err, char *buf, size_t size)
{
    if (size == 0) {
        return buf;
    }
    int n;
    if (err->file[0] == '\0') {
        n = snprintf(buf, size, "%s", err->message);
    } else if (err->line == 0) {
        n = snprintf(buf, size, "%s: %s", err->file, err->message);
    } else {
        n = snprintf(buf, size, "%s:%u: %s", err->file, err->line, err->message);
    }
    if (n < 0) {
        buf[0] = '\0';
    }
    return buf;
}
