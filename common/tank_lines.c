#include "tank_lines.h"

#include <stdbool.h>

void tank_lines_init_stream(tank_lines_t *self, FILE *stream)
{
    *self = (tank_lines_t){.stream = stream};
}

void tank_lines_init_text(tank_lines_t *self, const char *text)
{
    *self = (tank_lines_t){.text = text};
}

static int next_char(tank_lines_t *self)
{
    if (self->stream != NULL) {
        return fgetc(self->stream);
    }
    return *self->text != '\0' ? (unsigned char)*self->text++ : EOF;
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
    if (n == 0 && eof) {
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
    }
    return buf;
}

bool tank_lines_failed(const tank_lines_t *self)
{
    return self->stream != NULL && ferror(self->stream) != 0;
}
