#include "e2e.h"

#include <string.h>

#define E2E_COUNTER_MODULO (E2E_COUNTER_MAX + 1u)
#define E2E_CRC_POLY 0x1Du
#define E2E_CRC_INIT 0xFFu
#define E2E_CRC_XOROUT 0xFFu

/* Bitwise, not table-driven: at most 10 bytes per frame, and no 256-byte table to keep in cache or review. */
static uint8_t crc8_update(uint8_t crc, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; ++i) {
        crc = (uint8_t)(crc ^ data[i]);
        for (int bit = 0; bit < 8; ++bit) {
            if ((crc & 0x80u) != 0u) {
                crc = (uint8_t)((uint8_t)(crc << 1) ^ E2E_CRC_POLY);
            } else {
                crc = (uint8_t)(crc << 1);
            }
        }
    }
    return crc;
}

uint8_t e2e_crc8_j1850(const uint8_t *data, size_t len)
{
    if (data == NULL) {
        return (uint8_t)(E2E_CRC_INIT ^ E2E_CRC_XOROUT);
    }
    return (uint8_t)(crc8_update(E2E_CRC_INIT, data, len) ^ E2E_CRC_XOROUT);
}

uint8_t e2e_payload_crc(uint16_t data_id, const uint8_t *payload, size_t len)
{
    const uint8_t id_bytes[2] = {(uint8_t)(data_id & 0xFFu), (uint8_t)(data_id >> 8)};
    uint8_t crc = crc8_update(E2E_CRC_INIT, id_bytes, sizeof id_bytes);
    if (payload != NULL && len > 1u) {
        crc = crc8_update(crc, payload + 1, len - 1u);
    }
    return (uint8_t)(crc ^ E2E_CRC_XOROUT);
}

void e2e_tx_init(e2e_tx_t *self)
{
    self->counter = 0u;
}

bool e2e_protect(e2e_tx_t *self, uint16_t data_id, uint8_t *payload, size_t len)
{
    if (self == NULL || payload == NULL || len < E2E_MIN_LEN || len > E2E_MAX_LEN) {
        return false;
    }
    payload[1] = (uint8_t)((payload[1] & 0xF0u) | (self->counter & 0x0Fu));
    payload[0] = e2e_payload_crc(data_id, payload, len);
    self->counter = (uint8_t)((self->counter + 1u) % E2E_COUNTER_MODULO);
    return true;
}

bool e2e_checker_init(e2e_checker_t *self, const e2e_checker_config_t *cfg)
{
    if (self == NULL || cfg == NULL || cfg->max_delta < 1u || cfg->max_delta > E2E_COUNTER_MAX) {
        return false;
    }
    memset(self, 0, sizeof *self);
    self->cfg = *cfg;
    return true;
}

static void note_new_data(e2e_checker_t *self, uint64_t now_us)
{
    self->armed = true;
    self->timed_out = false;
    self->last_new_us = now_us;
}

static e2e_verdict_t judge(e2e_checker_t *self, const uint8_t *payload, size_t len, uint64_t now_us,
                           e2e_result_t *res)
{
    if (payload == NULL || len < E2E_MIN_LEN || len > E2E_MAX_LEN) {
        return E2E_CRC_ERROR;
    }
    res->counter = (uint8_t)(payload[1] & 0x0Fu);
    if (payload[0] != e2e_payload_crc(self->cfg.data_id, payload, len)) {
        return E2E_CRC_ERROR;
    }
    if (res->counter > E2E_COUNTER_MAX) {
        /* Profile 11 never sends 15: a sender bug, not a position in the sequence; keep the old reference. */
        return E2E_WRONG_SEQUENCE;
    }
    /* After a timeout the gap is unknown (it may be a multiple of 15), so start over. The gap is judged here
     * too, not only in e2e_poll_timeout, so the verdict does not depend on how often the caller polls. */
    const bool gap = self->cfg.timeout_us > 0u && self->armed && now_us > self->last_new_us &&
                     now_us - self->last_new_us > self->cfg.timeout_us;
    if (gap && !self->timed_out && !self->cfg.event_driven) {
        self->counters.verdicts[E2E_TIMEOUT]++; /* an episode nobody polled during */
    }
    if (!self->synced || self->timed_out || gap) {
        self->synced = true;
        self->last_counter = res->counter;
        note_new_data(self, now_us);
        return E2E_INITIAL;
    }
    const unsigned delta =
        ((unsigned)res->counter + E2E_COUNTER_MODULO - (unsigned)self->last_counter) % E2E_COUNTER_MODULO;
    if (delta == 0u) {
        return E2E_REPEATED;
    }
    self->last_counter = res->counter;
    note_new_data(self, now_us);
    res->lost_frames = (uint8_t)(delta - 1u);
    return delta <= self->cfg.max_delta ? E2E_OK : E2E_WRONG_SEQUENCE;
}

e2e_verdict_t e2e_check(e2e_checker_t *self, const uint8_t *payload, size_t len, uint64_t now_us,
                        e2e_result_t *result)
{
    e2e_result_t res = {E2E_NONE, 0u, 0u};
    const e2e_verdict_t verdict = judge(self, payload, len, now_us, &res);
    res.verdict = verdict;
    self->counters.verdicts[verdict]++;
    self->counters.lost_frames += res.lost_frames;
    if (result != NULL) {
        *result = res;
    }
    return verdict;
}

void e2e_checker_refresh(e2e_checker_t *self, uint64_t now_us)
{
    note_new_data(self, now_us);
}

e2e_verdict_t e2e_poll_timeout(e2e_checker_t *self, uint64_t now_us)
{
    if (self->cfg.timeout_us == 0u || self->cfg.event_driven) {
        return E2E_OK;
    }
    if (!self->armed) {
        self->armed = true;
        self->last_new_us = now_us;
        return E2E_OK;
    }
    /* A clock that steps back (now < last) reads as age 0 rather than as a huge unsigned age. */
    const uint64_t age_us = now_us > self->last_new_us ? now_us - self->last_new_us : 0u;
    if (age_us <= self->cfg.timeout_us) {
        return E2E_OK;
    }
    if (!self->timed_out) {
        self->timed_out = true;
        self->counters.verdicts[E2E_TIMEOUT]++;
    }
    return E2E_TIMEOUT;
}

bool e2e_checker_timed_out(const e2e_checker_t *self)
{
    return self->timed_out;
}

const e2e_counters_t *e2e_checker_counters(const e2e_checker_t *self)
{
    return &self->counters;
}

const char *e2e_verdict_name(e2e_verdict_t verdict)
{
    switch (verdict) {
    case E2E_NONE:
        return "NONE";
    case E2E_INITIAL:
        return "INITIAL";
    case E2E_OK:
        return "OK";
    case E2E_REPEATED:
        return "REPEATED";
    case E2E_WRONG_SEQUENCE:
        return "WRONG_SEQUENCE";
    case E2E_CRC_ERROR:
        return "CRC_ERROR";
    case E2E_TIMEOUT:
        return "TIMEOUT";
    case E2E_VERDICT_COUNT:
        break;
    }
    return "INVALID";
}
