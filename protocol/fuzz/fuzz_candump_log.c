/* libFuzzer target for the candump -l line parser used by `tank-bus decode --log`. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "candump_log.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char line[600];
    const size_t n = size < sizeof line - 1u ? size : sizeof line - 1u;
    memcpy(line, data, n);
    line[n] = '\0';
    candump_log_entry_t e;
    tank_error_t why;
    const candump_log_status_t st = candump_log_parse(line, &e, &why);
    if (st == CANDUMP_LOG_OK && e.frame.can_dlc > CAN_MAX_DLEN) {
        abort();
    }
    if (st == CANDUMP_LOG_BAD && why.message[0] == '\0') {
        abort();
    }
    return 0;
}
