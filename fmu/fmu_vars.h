/*
 * fmu_vars: the one table of the coupled-tank FMU's variables. Everything that describes a variable lives
 * here once: name, value reference, type, causality, variability, unit, range, start value and
 * description. Both modelDescription.xml files (FMI 2.0 and 3.0, written at build time by
 * tank-fmu-describe) and the FMU's own checks (fmu_slave: which call may set what, the allowed ranges) read
 * it, so the XML and the binary cannot disagree.
 *
 * Value references are the index in the table (FMU_VAR_TIME = 0 is the independent variable). The units
 * are those of plant_emulator/model/tank_model.h (cm, cm^2, cm^3/s, s); FMU_VARS_UNITS lists each unit
 * once, with its SI base-unit form where integer exponents can express it.
 *
 * Constant data only: no state, no allocation.
 */
#ifndef FMU_VARS_H
#define FMU_VARS_H

#include <stdbool.h>
#include <stddef.h>

typedef enum { FMU_VARS_REAL = 0, FMU_VARS_BOOLEAN = 1 } fmu_vars_type_t;

typedef enum {
    FMU_VARS_INDEPENDENT = 0, /* time */
    FMU_VARS_PARAMETER = 1,
    FMU_VARS_INPUT = 2,
    FMU_VARS_OUTPUT = 3,
} fmu_vars_causality_t;

typedef enum {
    FMU_VARS_FIXED = 0,      /* set before initialisation ends, then constant */
    FMU_VARS_TUNABLE = 1,    /* may also change between steps */
    FMU_VARS_CONTINUOUS = 2, /* inputs and outputs that change with time */
    FMU_VARS_DISCRETE = 3,   /* outputs that change only at events (the spill flags) */
} fmu_vars_variability_t;

/* Identifiers = value references = row of the table. */
typedef enum {
    FMU_VAR_TIME = 0,
    FMU_VAR_AREA1,
    FMU_VAR_AREA2,
    FMU_VAR_A1,
    FMU_VAR_A2,
    FMU_VAR_A3,
    FMU_VAR_TC,
    FMU_VAR_QMAX,
    FMU_VAR_RIM1,
    FMU_VAR_RIM2,
    FMU_VAR_H1_START,
    FMU_VAR_H2_START,
    FMU_VAR_QP_START,
    FMU_VAR_RTOL,
    FMU_VAR_ATOL,
    FMU_VAR_Q_CMD,
    FMU_VAR_QD1,
    FMU_VAR_QD2,
    FMU_VAR_H1,
    FMU_VAR_H2,
    FMU_VAR_QP,
    FMU_VAR_Q12,
    FMU_VAR_OVERFLOW1,
    FMU_VAR_OVERFLOW2,
    FMU_VARS_COUNT
} fmu_vars_id_t;

typedef struct {
    const char *name;
    fmu_vars_type_t type;
    fmu_vars_causality_t causality;
    fmu_vars_variability_t variability;
    const char *unit; /* "" for none (booleans, relative tolerance) */
    bool has_range;   /* min/max are declared and enforced on every set */
    double min, max;
    bool has_start; /* parameters and inputs; time and outputs have none */
    double start;
    const char *description;
} fmu_vars_t;

typedef struct {
    const char *name;
    bool has_base; /* SI form: m^m_exp s^s_exp * factor */
    int m_exp, s_exp;
    double factor;
} fmu_vars_unit_t;

/* Model name, modelIdentifier (the shared object's name) and description of both FMUs. */
#define FMU_VARS_MODEL_NAME "coupled_tanks"
#define FMU_VARS_MODEL_IDENTIFIER "coupled_tanks"
#define FMU_VARS_DESCRIPTION                                                                                 \
    "Coupled two-tank rig: tanks 1 -> 2 with a reversing connection, outlets to the reservoir, pump "        \
    "drive lag Tc dQp/dt = clamp(q_cmd, 0, Qmax) - Qp, spilling rims; integrated by SUNDIALS CVODE "         \
    "(tankhil plant_emulator/model, the emulator's own code)"

/* The row of value reference vr, NULL if there is none. */
const fmu_vars_t *fmu_vars_get(unsigned vr);

/* Number of units and unit i (i < fmu_vars_unit_count()). */
size_t fmu_vars_unit_count(void);
const fmu_vars_unit_t *fmu_vars_unit(size_t i);

/* The FMI 2 guid / FMI 3 instantiationToken: "{8-4-4-4-12 hex}" from a hash of the whole table, so any
 * change of a variable gives another token and an FMU with a stale modelDescription.xml refuses to
 * instantiate. buf must hold 39 bytes. */
void fmu_vars_token(char buf[39]);

#endif
