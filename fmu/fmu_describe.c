/*
 * tank-fmu-describe: writes the FMU's XML files from the one variable table (fmu_vars.h) at build time.
 *   tank-fmu-describe 2 OUT [SOURCE.c...]      modelDescription.xml of the FMI 2.0 FMU (sources listed)
 *   tank-fmu-describe 3 OUT                     modelDescription.xml of the FMI 3.0 FMU
 *   tank-fmu-describe build OUT SOURCE.c...     sources/buildDescription.xml of the FMI 3.0 FMU
 * SOURCE names are file names inside the FMU's sources/ folder. Exit status 0, or 2 with a message.
 */
#include <stdio.h>
#include <string.h>

#include "fmu_vars.h"

static const char *const causality_names[] = {"independent", "parameter", "input", "output"};
static const char *const variability_names[] = {"fixed", "tunable", "continuous", "discrete"};

/* An attribute value with the five XML special characters escaped. */
static void put_escaped(FILE *out, const char *text)
{
    for (const char *p = text; *p != '\0'; ++p) {
        switch (*p) {
        case '&':
            fputs("&amp;", out);
            break;
        case '<':
            fputs("&lt;", out);
            break;
        case '>':
            fputs("&gt;", out);
            break;
        case '"':
            fputs("&quot;", out);
            break;
        case '\'':
            fputs("&apos;", out);
            break;
        default:
            fputc(*p, out);
            break;
        }
    }
}

static void put_attr(FILE *out, const char *name, const char *value)
{
    fprintf(out, " %s=\"", name);
    put_escaped(out, value);
    fputc('"', out);
}

static void put_common_head(FILE *out, const char *version, const char *token_attr)
{
    char token[39];
    fmu_vars_token(token);
    fputs("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription", out);
    put_attr(out, "fmiVersion", version);
    put_attr(out, "modelName", FMU_VARS_MODEL_NAME);
    put_attr(out, token_attr, token);
    put_attr(out, "description", FMU_VARS_DESCRIPTION);
    put_attr(out, "generationTool", "tankhil tank-fmu-describe (fmu/fmu_vars.c)");
    put_attr(out, "variableNamingConvention", "flat");
}

static void put_units_and_categories(FILE *out)
{
    fputs("  <UnitDefinitions>\n", out);
    for (size_t i = 0; i < fmu_vars_unit_count(); ++i) {
        const fmu_vars_unit_t *u = fmu_vars_unit(i);
        fputs("    <Unit", out);
        put_attr(out, "name", u->name);
        if (!u->has_base) {
            fputs("/>\n", out);
            continue;
        }
        fputs("><BaseUnit", out);
        if (u->m_exp != 0) {
            fprintf(out, " m=\"%d\"", u->m_exp);
        }
        if (u->s_exp != 0) {
            fprintf(out, " s=\"%d\"", u->s_exp);
        }
        fprintf(out, " factor=\"%.17g\"/></Unit>\n", u->factor);
    }
    fputs("  </UnitDefinitions>\n  <LogCategories>\n"
          "    <Category name=\"logStatusError\" description=\"every refused call and failed step\"/>\n"
          "    <Category name=\"logCalls\" description=\"mode changes (while logging is on)\"/>\n"
          "  </LogCategories>\n"
          "  <DefaultExperiment startTime=\"0\" stopTime=\"60\" stepSize=\"0.01\"/>\n",
          out);
}

/* The attributes of one variable that both versions write the same way. */
static void put_var_attrs(FILE *out, unsigned vr, const fmu_vars_t *v)
{
    put_attr(out, "name", v->name);
    fprintf(out, " valueReference=\"%u\"", vr);
    put_attr(out, "description", v->description);
    put_attr(out, "causality", causality_names[v->causality]);
    put_attr(out, "variability", variability_names[v->variability]);
    if (v->causality == FMU_VARS_PARAMETER) {
        fputs(" initial=\"exact\"", out);
    } else if (v->causality == FMU_VARS_OUTPUT) {
        fputs(" initial=\"calculated\"", out);
    }
}

static void put_type_attrs(FILE *out, const fmu_vars_t *v)
{
    if (v->unit[0] != '\0') {
        put_attr(out, "unit", v->unit);
    }
    if (v->has_range) {
        fprintf(out, " min=\"%.17g\" max=\"%.17g\"", v->min, v->max);
    }
    if (v->has_start) {
        fprintf(out, " start=\"%.17g\"", v->start);
    }
}

static void put_fmi2(FILE *out, int n_sources, char **sources)
{
    put_common_head(out, "2.0", "guid");
    fputs(" numberOfEventIndicators=\"0\">\n  <CoSimulation", out);
    put_attr(out, "modelIdentifier", FMU_VARS_MODEL_IDENTIFIER);
    fputs(" canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\""
          " canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"false\""
          " canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\">\n    <SourceFiles>\n",
          out);
    for (int i = 0; i < n_sources; ++i) {
        fputs("      <File", out);
        put_attr(out, "name", sources[i]);
        fputs("/>\n", out);
    }
    fputs("    </SourceFiles>\n  </CoSimulation>\n", out);
    put_units_and_categories(out);
    fputs("  <ModelVariables>\n", out);
    for (unsigned vr = 0; vr < (unsigned)FMU_VARS_COUNT; ++vr) {
        const fmu_vars_t *v = fmu_vars_get(vr);
        fprintf(out, "    <!-- index %u -->\n    <ScalarVariable", vr + 1u);
        put_var_attrs(out, vr, v);
        fputs(v->type == FMU_VARS_REAL ? ">\n      <Real" : ">\n      <Boolean", out);
        if (v->type == FMU_VARS_REAL) {
            put_type_attrs(out, v);
        }
        fputs("/>\n    </ScalarVariable>\n", out);
    }
    fputs("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n", out);
    for (unsigned vr = 0; vr < (unsigned)FMU_VARS_COUNT; ++vr) {
        if (fmu_vars_get(vr)->causality == FMU_VARS_OUTPUT) {
            fprintf(out, "      <Unknown index=\"%u\"/>\n", vr + 1u);
        }
    }
    fputs("    </Outputs>\n    <InitialUnknowns>\n", out);
    for (unsigned vr = 0; vr < (unsigned)FMU_VARS_COUNT; ++vr) {
        if (fmu_vars_get(vr)->causality == FMU_VARS_OUTPUT) {
            fprintf(out, "      <Unknown index=\"%u\"/>\n", vr + 1u);
        }
    }
    fputs("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n", out);
}

static void put_fmi3(FILE *out)
{
    put_common_head(out, "3.0", "instantiationToken");
    fputs(">\n  <CoSimulation", out);
    put_attr(out, "modelIdentifier", FMU_VARS_MODEL_IDENTIFIER);
    fputs(
        " canHandleVariableCommunicationStepSize=\"true\" hasEventMode=\"false\""
        " canGetAndSetFMUState=\"false\" canSerializeFMUState=\"false\" providesIntermediateUpdate=\"false\""
        " canReturnEarlyAfterIntermediateUpdate=\"false\"/>\n",
        out);
    put_units_and_categories(out);
    fputs("  <ModelVariables>\n", out);
    for (unsigned vr = 0; vr < (unsigned)FMU_VARS_COUNT; ++vr) {
        const fmu_vars_t *v = fmu_vars_get(vr);
        fputs(v->type == FMU_VARS_REAL ? "    <Float64" : "    <Boolean", out);
        put_var_attrs(out, vr, v);
        if (v->type == FMU_VARS_REAL) {
            put_type_attrs(out, v);
        }
        fputs("/>\n", out);
    }
    fputs("  </ModelVariables>\n  <ModelStructure>\n", out);
    for (unsigned vr = 0; vr < (unsigned)FMU_VARS_COUNT; ++vr) {
        if (fmu_vars_get(vr)->causality == FMU_VARS_OUTPUT) {
            fprintf(out, "    <Output valueReference=\"%u\"/>\n", vr);
        }
    }
    for (unsigned vr = 0; vr < (unsigned)FMU_VARS_COUNT; ++vr) {
        if (fmu_vars_get(vr)->causality == FMU_VARS_OUTPUT) {
            fprintf(out, "    <InitialUnknown valueReference=\"%u\"/>\n", vr);
        }
    }
    fputs("  </ModelStructure>\n</fmiModelDescription>\n", out);
}

/* SUNDIALS is not in the FMU: a bench that compiles the sources links its own (docs/fmi.md). */
static void put_build(FILE *out, int n_sources, char **sources)
{
    fputs("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiBuildDescription fmiVersion=\"3.0\">\n"
          "  <BuildConfiguration",
          out);
    put_attr(out, "modelIdentifier", FMU_VARS_MODEL_IDENTIFIER);
    put_attr(
        out, "description",
        "C11 sources of the model and its FMI 3.0 wrapper; needs the FMI 3.0 headers and SUNDIALS >= 6 "
        "(CVODE with the serial vector, dense matrix and linear solver, fixed-point nonlinear solver) and "
        "libm");
    fputs(">\n    <SourceFileSet language=\"C11\">\n", out);
    for (int i = 0; i < n_sources; ++i) {
        fputs("      <SourceFile", out);
        put_attr(out, "name", sources[i]);
        fputs("/>\n", out);
    }
    fputs("      <PreprocessorDefinition name=\"_DEFAULT_SOURCE\"/>\n    </SourceFileSet>\n", out);
    static const char *const libs[] = {"sundials_cvode",
                                       "sundials_nvecserial",
                                       "sundials_sunmatrixdense",
                                       "sundials_sunlinsoldense",
                                       "sundials_sunnonlinsolfixedpoint",
                                       "m"};
    for (size_t i = 0; i < sizeof(libs) / sizeof(libs[0]); ++i) {
        fputs("    <Library", out);
        put_attr(out, "name", libs[i]);
        fputs(i + 1 < sizeof(libs) / sizeof(libs[0]) ? " version=\"&gt;=6.0\" external=\"true\"/>\n"
                                                     : " external=\"true\"/>\n",
              out);
    }
    fputs("  </BuildConfiguration>\n</fmiBuildDescription>\n", out);
}

int main(int argc, char **argv)
{
    if (argc < 3 ||
        (strcmp(argv[1], "2") != 0 && strcmp(argv[1], "3") != 0 && strcmp(argv[1], "build") != 0)) {
        fprintf(stderr, "usage: %s 2|3|build OUT [SOURCE.c...]\n", argv[0]);
        return 2;
    }
    FILE *out = fopen(argv[2], "w");
    if (out == NULL) {
        fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[2]);
        return 2;
    }
    if (strcmp(argv[1], "2") == 0) {
        put_fmi2(out, argc - 3, argv + 3);
    } else if (strcmp(argv[1], "3") == 0) {
        put_fmi3(out);
    } else {
        put_build(out, argc - 3, argv + 3);
    }
    if (fclose(out) != 0) {
        fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[2]);
        return 2;
    }
    return 0;
}
