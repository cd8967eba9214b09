#include "tank_lines.h"

#include <stdbool.h>

void tank_lines_init_stream(tank_lines_t *self, FILE *stream)
{
    *self = (tank_lines_t){.stream = stream, .max_bytes = TANK_LINES_MAX_BYTES};
}

void tank_lines_init_text(tank_lines_t *self, const char *text)
{
    *self = (tank_lines_t){.text = text, .max_bytes = TANK_LINES_MAX_BYTES};
}

static int raw_char(tank_lines_t *self)
{
    if (self->stream != NULL) {
        return fgetc(self->stream);
    }
    return *self->text != '\0' ? (unsigned char)*self->text++ : EOF;
}

/* The next byte, or EOF at the end, on a read error or at a limit (then self->stop is set). */
static int next_char(tank_lines_t *self)
{
    if (self->stop != TANK_LINES_END) {
        return EOF;
    }
    const int c = raw_char(self);
    if (c == EOF) {
        if (tank_lines_failed(self)) {
            self->stop = TANK_LINES_READ_ERROR;
        }
        return EOF;
    }
    /* No text format here uses control characters but tab and line ends; a stream that has them is not
     * text (/dev/zero, /dev/urandom, a binary file), and echoing it in a message would garble a terminal. */
    const bool control = (c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7f;
    if (control || self->bytes >= self->max_bytes) {
        self->stop = control ? TANK_LINES_BINARY : TANK_LINES_TOO_BIG;
        self->binary_byte = (unsigned char)c;
        self->stop_line = self->line + 1u;
        return EOF;
    }
    self->bytes++;
    return c;
}

char *tank_lines_read(tank_lines_t *self, char *buf, int size)
{
    if (size < 2) {
        return NULL;
    }
    const size_t cap = (size_t)size - 1u;
    size_t n = 0;
    bool newline = false;
    bool eof = false;
    while (n < cap && !newline) {
        const int c = next_char(self);
        if (c == EOF) {
            eof = true;
            break;
        }
        buf[n++] = (char)c;
        newline = c == '\n';
    }
    if (self->stop == TANK_LINES_TOO_BIG || self->stop == TANK_LINES_BINARY || (n == 0 && eof)) {
        return NULL;
    }
    buf[n] = '\0';
    self->line++;
    if (!newline && !eof) {
        /* Only a lone end of line or of file after exactly cap characters is still a complete line. */
        bool skipped = false;
        for (;;) {
            const int c = next_char(self);
            if (c == EOF || c == '\n') {
                break;
            }
            skipped = true;
        }
        if (skipped && self->long_line == 0) {
            self->long_line = self->line;
        }
        if (self->stop == TANK_LINES_TOO_BIG || self->stop == TANK_LINES_BINARY) {
            self->stop_line = self->line; /* the limit was met in the rest of this line */
        }
    }
    return buf;
}

tank_lines_stop_t tank_lines_stop(const tank_lines_t *self)
{
    return self->stop;
}

const char *tank_lines_stop_text(const tank_lines_t *self, char *buf, size_t size)
{
    switch (self->stop) {
    case TANK_LINES_END:
        (void)snprintf(buf, size, "%s", "");
        break;
    case TANK_LINES_READ_ERROR:
        (void)snprintf(buf, size, "%s", "read error");
        break;
    case TANK_LINES_TOO_BIG:
        (void)snprintf(buf, size, "more than %zu bytes; allowed: at most %zu bytes", self->max_bytes,
                       self->max_bytes);
        break;
    case TANK_LINES_BINARY:
        (void)snprintf(buf, size,
                       "control character 0x%02x (not a text file); allowed: text, tabs and line ends",
                       self->binary_byte);
        break;
    }
    return buf;
}

bool tank_lines_failed(const tank_lines_t *self)
{
    return self->stream != NULL && ferror(self->stream) != 0;
}
