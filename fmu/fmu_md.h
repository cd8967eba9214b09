/*
 * fmu_md: what the importer needs from an FMU's modelDescription.xml (FMI 2.0 and 3.0): version, model
 * name, token, the co-simulation element's identifier and capability flags, and every scalar variable's
 * name, value reference, type and causality. A small scanner of XML start tags and their attributes
 * (entities decoded; comments, processing instructions and DOCTYPE skipped), not a validating parser:
 * `fmpy validate` is the tool that judges an FMU's XML.
 *
 * Memory: fmu_md_parse allocates the variable array; fmu_md_free releases it. Start-up only.
 */
#ifndef FMU_MD_H
#define FMU_MD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

#define FMU_MD_NAME_MAX 200u

typedef enum {
    FMU_MD_REAL = 0, /* FMI 2.0 Real, FMI 3.0 Float64 */
    FMU_MD_BOOLEAN = 1,
    FMU_MD_OTHER = 2, /* Integer, String, Float32, Enumeration, ...: not usable for a plant signal */
} fmu_md_type_t;

typedef enum {
    FMU_MD_LOCAL = 0, /* also the default when no causality is given */
    FMU_MD_PARAMETER,
    FMU_MD_CALCULATED_PARAMETER,
    FMU_MD_INPUT,
    FMU_MD_OUTPUT,
    FMU_MD_INDEPENDENT,
    FMU_MD_STRUCTURAL_PARAMETER,
} fmu_md_causality_t;

typedef struct {
    char name[FMU_MD_NAME_MAX];
    uint32_t vr;
    fmu_md_type_t type;
    char type_name[16]; /* as written: Real, Float64, Integer, ... */
    fmu_md_causality_t causality;
} fmu_md_var_t;

typedef struct {
    int fmi_major; /* 2 or 3 */
    char fmi_version[16];
    char model_name[FMU_MD_NAME_MAX];
    char token[FMU_MD_NAME_MAX]; /* guid (2.0) or instantiationToken (3.0) */
    bool has_cs, has_me, has_se;
    char model_identifier[FMU_MD_NAME_MAX]; /* of the CoSimulation element */
    bool can_handle_variable_step;
    bool needs_execution_tool;
    bool has_fixed_internal_step;
    double fixed_internal_step_s;
    fmu_md_var_t *vars;
    size_t n_vars;
} fmu_md_t;

typedef enum {
    FMU_MD_OK = 0,
    FMU_MD_ERR_FORMAT,  /* not a modelDescription.xml this scanner understands (err: what and where) */
    FMU_MD_ERR_VERSION, /* an FMI version other than 2.0 or 3.0 */
    FMU_MD_ERR_NOMEM,
} fmu_md_status_t;

/* Parses text (len bytes, need not be terminated); name is the file in messages. On failure out holds
 * nothing to free. */
fmu_md_status_t fmu_md_parse(fmu_md_t *out, const char *text, size_t len, const char *name,
                             tank_error_t *err);

void fmu_md_free(fmu_md_t *md);

/* The variable called name, NULL if there is none. */
const fmu_md_var_t *fmu_md_find(const fmu_md_t *md, const char *name);

/* "input", "output", ... */
const char *fmu_md_causality_name(fmu_md_causality_t c);

/* The names of the variables of causality c, comma separated, truncated to size (for messages). */
void fmu_md_list(const fmu_md_t *md, fmu_md_causality_t c, char *buf, size_t size);

#endif
