#include "fmu_vars.h"

#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define PARAM(n, var, u, lo, hi, s, d)                                                                       \
    {                                                                                                        \
        .name = n, .type = FMU_VARS_REAL, .causality = FMU_VARS_PARAMETER, .variability = var, .unit = u,    \
        .has_range = true, .min = lo, .max = hi, .has_start = true, .start = s, .description = d             \
    }
#define INPUT(n, u, d)                                                                                       \
    {                                                                                                        \
        .name = n, .type = FMU_VARS_REAL, .causality = FMU_VARS_INPUT, .variability = FMU_VARS_CONTINUOUS,   \
        .unit = u, .has_range = false, .has_start = true, .start = 0.0, .description = d                     \
    }
#define OUTPUT(n, ty, var, u, d)                                                                             \
    {                                                                                                        \
        .name = n, .type = ty, .causality = FMU_VARS_OUTPUT, .variability = var, .unit = u,                  \
        .has_range = false, .has_start = false, .description = d                                             \
    }

/* Ranges: those tank_model_config_check allows (an open lower bound 0 becomes a small positive minimum,
 * since FMI's min is inclusive). Starts: tank_model_default_config, the paper's Table I. */
static const fmu_vars_t fmu_vars_table[FMU_VARS_COUNT] = {
    [FMU_VAR_TIME] = {.name = "time",
                      .type = FMU_VARS_REAL,
                      .causality = FMU_VARS_INDEPENDENT,
                      .variability = FMU_VARS_CONTINUOUS,
                      .unit = "s",
                      .description = "simulation time"},
    [FMU_VAR_AREA1] = PARAM("A1", FMU_VARS_FIXED, "cm2", 0.001, 1e6, 32.0, "cross section of tank 1"),
    [FMU_VAR_AREA2] = PARAM("A2", FMU_VARS_FIXED, "cm2", 0.001, 1e6, 32.0, "cross section of tank 2"),
    [FMU_VAR_A1] = PARAM("a1", FMU_VARS_TUNABLE, "cm5/2/s", 0.0, 1e4, 14.3,
                         "outlet coefficient of tank 1: outflow a1*sqrt(H1) (0 closes it)"),
    [FMU_VAR_A2] = PARAM("a2", FMU_VARS_TUNABLE, "cm5/2/s", 0.0, 1e4, 14.3,
                         "outlet coefficient of tank 2: outflow a2*sqrt(H2)"),
    [FMU_VAR_A3] = PARAM("a3", FMU_VARS_TUNABLE, "cm5/2/s", 0.0, 1e4, 20.0,
                         "coefficient of the connection: Q12 = a3*sign(H1-H2)*sqrt(|H1-H2|)"),
    [FMU_VAR_TC] =
        PARAM("Tc", FMU_VARS_FIXED, "s", 0.001, 1e4, 1.0, "pump drive time constant (first-order lag)"),
    [FMU_VAR_QMAX] = PARAM("Qmax", FMU_VARS_FIXED, "cm3/s", 0.001, 1e7, 300.0,
                           "pump flow limit: the command is clamped to [0, Qmax]"),
    [FMU_VAR_RIM1] =
        PARAM("rim1", FMU_VARS_FIXED, "cm", 0.001, 1e4, 30.0, "height of tank 1 (it spills above)"),
    [FMU_VAR_RIM2] =
        PARAM("rim2", FMU_VARS_FIXED, "cm", 0.001, 1e4, 30.0, "height of tank 2 (it spills above)"),
    [FMU_VAR_H1_START] =
        PARAM("H1_start", FMU_VARS_FIXED, "cm", 0.0, 1e4, 0.0, "initial level of tank 1 (<= rim1)"),
    [FMU_VAR_H2_START] =
        PARAM("H2_start", FMU_VARS_FIXED, "cm", 0.0, 1e4, 0.0, "initial level of tank 2 (<= rim2)"),
    [FMU_VAR_QP_START] =
        PARAM("Qp_start", FMU_VARS_FIXED, "cm3/s", 0.0, 1e7, 0.0, "initial pump flow (<= Qmax)"),
    [FMU_VAR_RTOL] = PARAM("rtol", FMU_VARS_FIXED, "", 1e-12, 1e-2, 1e-8, "CVODE relative tolerance"),
    [FMU_VAR_ATOL] =
        PARAM("atol", FMU_VARS_FIXED, "cm", 1e-14, 1.0, 1e-10, "CVODE absolute tolerance on the levels"),
    [FMU_VAR_Q_CMD] =
        INPUT("q_cmd", "cm3/s", "pump flow command (clamped to [0, Qmax]; held over each step)"),
    [FMU_VAR_QD1] =
        INPUT("qd1", "cm3/s", "disturbance flow into tank 1 (negative: out; held over each step)"),
    [FMU_VAR_QD2] =
        INPUT("qd2", "cm3/s", "disturbance flow into tank 2 (negative: out; held over each step)"),
    [FMU_VAR_H1] = OUTPUT("H1", FMU_VARS_REAL, FMU_VARS_CONTINUOUS, "cm", "level of tank 1"),
    [FMU_VAR_H2] = OUTPUT("H2", FMU_VARS_REAL, FMU_VARS_CONTINUOUS, "cm", "level of tank 2"),
    [FMU_VAR_QP] =
        OUTPUT("Qp", FMU_VARS_REAL, FMU_VARS_CONTINUOUS, "cm3/s", "pump flow delivered (lag state)"),
    [FMU_VAR_Q12] = OUTPUT("Q12", FMU_VARS_REAL, FMU_VARS_CONTINUOUS, "cm3/s",
                           "flow tank 1 -> tank 2 (negative: reverse)"),
    [FMU_VAR_OVERFLOW1] = OUTPUT("overflow1", FMU_VARS_BOOLEAN, FMU_VARS_DISCRETE, "",
                                 "tank 1 is held at its rim and spilling"),
    [FMU_VAR_OVERFLOW2] = OUTPUT("overflow2", FMU_VARS_BOOLEAN, FMU_VARS_DISCRETE, "",
                                 "tank 2 is held at its rim and spilling"),
};

/* cm^(5/2)/s has a half-integer exponent, which FMI's BaseUnit cannot express: it is named only. */
static const fmu_vars_unit_t fmu_vars_units[] = {
    {"s", true, 0, 1, 1.0},       {"cm", true, 1, 0, 0.01},      {"cm2", true, 2, 0, 1e-4},
    {"cm3/s", true, 3, -1, 1e-6}, {"cm5/2/s", false, 0, 0, 0.0},
};

const fmu_vars_t *fmu_vars_get(unsigned vr)
{
    return vr < (unsigned)FMU_VARS_COUNT ? &fmu_vars_table[vr] : NULL;
}

size_t fmu_vars_unit_count(void)
{
    return sizeof(fmu_vars_units) / sizeof(fmu_vars_units[0]);
}

const fmu_vars_unit_t *fmu_vars_unit(size_t i)
{
    return i < fmu_vars_unit_count() ? &fmu_vars_units[i] : NULL;
}

/* FNV-1a, 64 bit: two differently seeded passes give the 128 bits of the token. */
static uint64_t fmu_vars_fnv(uint64_t h, const char *text)
{
    for (const char *p = text; *p != '\0'; ++p) {
        h ^= (uint64_t)(unsigned char)*p;
        h *= 0x100000001B3ull;
    }
    return h;
}

static uint64_t fmu_vars_hash(uint64_t seed)
{
    uint64_t h = seed;
    for (unsigned i = 0; i < (unsigned)FMU_VARS_COUNT; ++i) {
        const fmu_vars_t *v = &fmu_vars_table[i];
        char row[512];
        (void)snprintf(row, sizeof row, "%u|%s|%d|%d|%d|%s|%d|%.17g|%.17g|%d|%.17g|%s;", i, v->name,
                       (int)v->type, (int)v->causality, (int)v->variability, v->unit, (int)v->has_range,
                       v->min, v->max, (int)v->has_start, v->start, v->description);
        h = fmu_vars_fnv(h, row);
    }
    return fmu_vars_fnv(h, FMU_VARS_MODEL_IDENTIFIER);
}

void fmu_vars_token(char buf[39])
{
    const uint64_t a = fmu_vars_hash(0xCBF29CE484222325ull);
    const uint64_t b = fmu_vars_hash(0x84222325CBF29CE4ull);
    (void)snprintf(buf, 39, "{%08x-%04x-%04x-%04x-%012llx}", (unsigned)(a >> 32),
                   (unsigned)((a >> 16) & 0xFFFFu), (unsigned)(a & 0xFFFFu), (unsigned)(b >> 48),
                   (unsigned long long)(b & 0xFFFFFFFFFFFFull));
}
