#include "fis.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "tank_lines.h"

typedef enum { SEC_NONE, SEC_SYSTEM, SEC_INPUT, SEC_OUTPUT, SEC_RULES } section_t;

/* Per-variable bookkeeping so that missing keys and MFs are reported with the section's line. */
typedef struct {
    int header_line;
    bool seen;
    bool have_name;
    bool have_range;
    bool have_num_mfs;
    uint32_t mf_defined; /* bit k-1: MFk given */
    int key_line[3];     /* line of Name, Range, NumMFs (0: not given): each once */
    int range_line;
    int mf_line[FUZZY_MAX_MFS];
} var_info_t;

/* The keys of [System], in the order of system_key's checks; each may be given once. */
static const char *const system_keys[] = {"Name",       "Type",      "Version",     "NumInputs",
                                          "NumOutputs", "NumRules",  "AndMethod",   "OrMethod",
                                          "ImpMethod",  "AggMethod", "DefuzzMethod"};
#define N_SYSTEM_KEYS (sizeof system_keys / sizeof system_keys[0])
static const char *const variable_keys[] = {"Name", "Range", "NumMFs"};

typedef struct {
    fuzzy_config_t *cfg;
    tank_error_t *err;
    const char *file; /* for err; NULL when parsing a string or a stream */
    int line;
    section_t sec;
    fuzzy_variable_t *var;
    var_info_t *info;
    int system_line;
    int rules_line;
    bool have_type;
    bool have_num_inputs;
    bool have_num_outputs;
    bool have_num_rules;
    size_t declared_rules;
    size_t rules_read;
    int system_key_line[N_SYSTEM_KEYS];
    int rule_line[FUZZY_MAX_RULES];
    var_info_t inputs[FUZZY_MAX_INPUTS];
    var_info_t outputs[FUZZY_MAX_OUTPUTS];
} parser_t;

static fis_status_t perr(parser_t *p, int line, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

static fis_status_t perr(parser_t *p, int line, const char *fmt, ...)
{
    if (p->err != NULL) {
        char message[TANK_ERROR_MESSAGE_MAX];
        va_list ap;
        va_start(ap, fmt);
        /* vsnprintf truncates an overlong message; an encoding error leaves it empty. */
        if (vsnprintf(message, sizeof message, fmt, ap) < 0) {
            message[0] = '\0';
        }
        va_end(ap);
        tank_error_set_at(p->err, p->file, (unsigned)line, "%s", message);
    }
    return FIS_ERR_PARSE;
}

static char *trim(char *s)
{
    while (isspace((unsigned char)*s)) {
        s++;
    }
    size_t n = strlen(s);
    while (n > 0 && isspace((unsigned char)s[n - 1])) {
        s[--n] = '\0';
    }
    return s;
}

static const char *skip_ws(const char *s)
{
    while (isspace((unsigned char)*s)) {
        s++;
    }
    return s;
}

/* Reads 'text' at *s into out; advances *s past the closing quote. */
static bool parse_quoted(const char **s, char *out, size_t size)
{
    const char *q = skip_ws(*s);
    if (*q != '\'') {
        return false;
    }
    const char *end = strchr(q + 1, '\'');
    if (end == NULL) {
        return false;
    }
    const size_t len = (size_t)(end - (q + 1));
    if (len == 0 || len >= size) {
        return false;
    }
    memcpy(out, q + 1, len);
    out[len] = '\0';
    *s = end + 1;
    return true;
}

static bool parse_whole_quoted(const char *value, char *out, size_t size)
{
    const char *s = value;
    return parse_quoted(&s, out, size) && *skip_ws(s) == '\0';
}

static bool parse_long(const char *s, long *out)
{
    errno = 0;
    char *end = NULL;
    const long v = strtol(s, &end, 10);
    if (end == s || errno != 0 || *skip_ws(end) != '\0') {
        return false;
    }
    *out = v;
    return true;
}

/* "[x y ...]" with spaces and/or commas between numbers; exactly want numbers, all finite. */
static bool parse_vector(const char **s, double *out, size_t want, size_t *got)
{
    const char *q = skip_ws(*s);
    if (*q != '[') {
        return false;
    }
    q++;
    size_t n = 0;
    for (;;) {
        q = skip_ws(q);
        if (*q == ']') {
            q++;
            break;
        }
        if (n > 0 && *q == ',') {
            q = skip_ws(q + 1);
        }
        errno = 0;
        char *end = NULL;
        const double v = strtod(q, &end);
        if (end == q || errno != 0 || !isfinite(v)) {
            return false;
        }
        if (n < want) {
            out[n] = v;
        }
        n++;
        q = end;
        if (*q != ' ' && *q != '\t' && *q != ',' && *q != ']') {
            return false;
        }
    }
    *got = n;
    *s = q;
    return true;
}

static bool lookup(const char *name, const char *const *names, size_t n, int *out)
{
    for (size_t i = 0; i < n; i++) {
        if (strcmp(name, names[i]) == 0) {
            *out = (int)i;
            return true;
        }
    }
    return false;
}

static fis_status_t parse_method(parser_t *p, const char *key, const char *value, const char *const *names,
                                 size_t n, int *out)
{
    char buf[FUZZY_NAME_SIZE];
    if (!parse_whole_quoted(value, buf, sizeof buf) || !lookup(buf, names, n, out)) {
        char allowed[128] = "";
        for (size_t i = 0; i < n; i++) {
            strncat(allowed, i == 0 ? "'" : ", '", sizeof allowed - strlen(allowed) - 1);
            strncat(allowed, names[i], sizeof allowed - strlen(allowed) - 1);
            strncat(allowed, "'", sizeof allowed - strlen(allowed) - 1);
        }
        return perr(p, p->line, "%s=%s: expected one of %s", key, value, allowed);
    }
    return FIS_OK;
}

static fis_status_t parse_count(parser_t *p, const char *key, const char *value, long max, size_t *out)
{
    long v = 0;
    if (!parse_long(value, &v) || v < 1 || v > max) {
        return perr(p, p->line, "%s=%s: expected an integer 1..%ld", key, value, max);
    }
    *out = (size_t)v;
    return FIS_OK;
}

/* A key given twice in one section: the second would silently replace the first (e.g. a NumMFs
 * redefined after the MFs were counted). lines[i] is the line of names[i] so far (0: not yet). */
static fis_status_t once(parser_t *p, const char *key, const char *const *names, size_t n, int *lines)
{
    for (size_t i = 0; i < n; i++) {
        if (strcmp(key, names[i]) == 0) {
            if (lines[i] != 0) {
                return perr(p, p->line,
                            "%s given twice (first at line %d); allowed: each key once per section", key,
                            lines[i]);
            }
            lines[i] = p->line;
        }
    }
    return FIS_OK;
}

static fis_status_t system_key(parser_t *p, const char *key, const char *value)
{
    if (once(p, key, system_keys, N_SYSTEM_KEYS, p->system_key_line) != FIS_OK) {
        return FIS_ERR_PARSE;
    }
    fuzzy_config_t *cfg = p->cfg;
    int m = 0;
    fis_status_t st = FIS_OK;
    if (strcmp(key, "Name") == 0) {
        if (!parse_whole_quoted(value, cfg->name, sizeof cfg->name)) {
            return perr(p, p->line, "Name=%s: expected a quoted name of 1..%d characters", value,
                        FUZZY_NAME_SIZE - 1);
        }
    } else if (strcmp(key, "Type") == 0) {
        char buf[FUZZY_NAME_SIZE];
        if (!parse_whole_quoted(value, buf, sizeof buf) || strcmp(buf, "mamdani") != 0) {
            return perr(p, p->line, "Type=%s: only 'mamdani' is supported", value);
        }
        p->have_type = true;
    } else if (strcmp(key, "Version") == 0) {
        char *end = NULL;
        (void)strtod(value, &end);
        if (end == value || *skip_ws(end) != '\0') {
            return perr(p, p->line, "Version=%s: expected a number", value);
        }
    } else if (strcmp(key, "NumInputs") == 0) {
        st = parse_count(p, key, value, FUZZY_MAX_INPUTS, &cfg->num_inputs);
        p->have_num_inputs = st == FIS_OK;
    } else if (strcmp(key, "NumOutputs") == 0) {
        st = parse_count(p, key, value, FUZZY_MAX_OUTPUTS, &cfg->num_outputs);
        p->have_num_outputs = st == FIS_OK;
    } else if (strcmp(key, "NumRules") == 0) {
        st = parse_count(p, key, value, FUZZY_MAX_RULES, &p->declared_rules);
        p->have_num_rules = st == FIS_OK;
    } else if (strcmp(key, "AndMethod") == 0) {
        static const char *const names[] = {"min", "prod"};
        st = parse_method(p, key, value, names, 2, &m);
        cfg->and_method = (fuzzy_and_t)m;
    } else if (strcmp(key, "OrMethod") == 0) {
        static const char *const names[] = {"max", "probor"};
        st = parse_method(p, key, value, names, 2, &m);
        cfg->or_method = (fuzzy_or_t)m;
    } else if (strcmp(key, "ImpMethod") == 0) {
        static const char *const names[] = {"min", "prod"};
        st = parse_method(p, key, value, names, 2, &m);
        cfg->imp_method = (fuzzy_imp_t)m;
    } else if (strcmp(key, "AggMethod") == 0) {
        static const char *const names[] = {"max", "sum", "probor"};
        st = parse_method(p, key, value, names, 3, &m);
        cfg->agg_method = (fuzzy_agg_t)m;
    } else if (strcmp(key, "DefuzzMethod") == 0) {
        static const char *const names[] = {"centroid", "bisector", "mom", "som", "lom"};
        st = parse_method(p, key, value, names, 5, &m);
        cfg->defuzz_method = (fuzzy_defuzz_t)m;
    } else if (strcmp(key, "DefuzzMode") == 0) {
        static const char *const names[] = {"sampled", "exact"};
        st = parse_method(p, key, value, names, 2, &m);
        cfg->defuzz_mode = (fuzzy_defuzz_mode_t)m;
    } else {
        return perr(p, p->line,
                    "unknown key '%s' in [System]; expected Name, Type, Version, NumInputs, NumOutputs, "
                    "NumRules, AndMethod, OrMethod, ImpMethod, AggMethod, DefuzzMethod or DefuzzMode",
                    key);
    }
    return st;
}

static fis_status_t mf_key(parser_t *p, const char *key, const char *value)
{
    long k = 0;
    if (!parse_long(key + 2, &k) || k < 1 || k > FUZZY_MAX_MFS) {
        return perr(p, p->line, "'%s': expected MF1..MF%d", key, FUZZY_MAX_MFS);
    }
    if (!p->info->have_num_mfs) {
        return perr(p, p->line, "%s before NumMFs: NumMFs must come first", key);
    }
    if ((size_t)k > p->var->num_mfs) {
        return perr(p, p->line, "%s but NumMFs=%zu: expected MF1..MF%zu", key, p->var->num_mfs,
                    p->var->num_mfs);
    }
    const uint32_t bit = 1u << (k - 1);
    if (p->info->mf_defined & bit) {
        return perr(p, p->line, "%s defined twice", key);
    }
    fuzzy_mf_t *mf = &p->var->mfs[k - 1];
    const char *s = value;
    if (!parse_quoted(&s, mf->name, sizeof mf->name)) {
        return perr(p, p->line,
                    "%s=%s: expected 'name':'type',[params] with a quoted name of 1..%d characters", key,
                    value, FUZZY_NAME_SIZE - 1);
    }
    s = skip_ws(s);
    char type[16];
    if (*s != ':' || (s++, !parse_quoted(&s, type, sizeof type))) {
        return perr(p, p->line, "%s: expected ':' and a quoted MF type after the name", key);
    }
    static const char *const types[] = {"trimf", "trapmf", "gaussmf"};
    int t = 0;
    if (!lookup(type, types, 3, &t)) {
        return perr(p, p->line, "%s: MF type '%s' not supported; expected 'trimf', 'trapmf' or 'gaussmf'",
                    key, type);
    }
    mf->kind = (fuzzy_mf_kind_t)t;
    s = skip_ws(s);
    if (*s != ',') {
        return perr(p, p->line, "%s: expected ',' and [parameters] after '%s'", key, type);
    }
    s++;
    const size_t want = fuzzy_mf_num_params(mf->kind);
    size_t got = 0;
    if (!parse_vector(&s, mf->params, want, &got) || *skip_ws(s) != '\0') {
        return perr(p, p->line, "%s: expected [%zu numbers] after '%s'", key, want, type);
    }
    if (got != want) {
        return perr(p, p->line, "%s: '%s' takes %zu parameters, got %zu", key, type, want, got);
    }
    if (mf->kind == FUZZY_MF_GAUSSIAN && !(mf->params[0] > 0.0)) {
        return perr(p, p->line, "%s: gaussmf [sigma c] needs sigma > 0, got %g", key, mf->params[0]);
    }
    if (mf->kind != FUZZY_MF_GAUSSIAN) {
        for (size_t i = 1; i < want; i++) {
            if (mf->params[i] < mf->params[i - 1]) {
                return perr(p, p->line, "%s: '%s' parameters must be non-decreasing", key, type);
            }
        }
    }
    if (!fuzzy_mf_params_valid(mf)) {
        return perr(p, p->line, "%s: '%s' parameters: allowed: each within +-%g%s", key, type,
                    FUZZY_MAX_MAGNITUDE, mf->kind != FUZZY_MF_GAUSSIAN ? ", first < last (a width > 0)" : "");
    }
    p->info->mf_defined |= bit;
    p->info->mf_line[k - 1] = p->line;
    return FIS_OK;
}

static fis_status_t variable_key(parser_t *p, const char *key, const char *value)
{
    fuzzy_variable_t *v = p->var;
    if (once(p, key, variable_keys, 3, p->info->key_line) != FIS_OK) {
        return FIS_ERR_PARSE;
    }
    if (strcmp(key, "Name") == 0) {
        if (!parse_whole_quoted(value, v->name, sizeof v->name)) {
            return perr(p, p->line, "Name=%s: expected a quoted name of 1..%d characters", value,
                        FUZZY_NAME_SIZE - 1);
        }
        p->info->have_name = true;
    } else if (strcmp(key, "Range") == 0) {
        double r[2];
        size_t got = 0;
        const char *s = value;
        if (!parse_vector(&s, r, 2, &got) || *skip_ws(s) != '\0' || got != 2 ||
            !fuzzy_range_valid(r[0], r[1])) {
            return perr(p, p->line, "Range=%s: expected [min max] with min < max, both within +-%g", value,
                        FUZZY_MAX_MAGNITUDE);
        }
        v->min = r[0];
        v->max = r[1];
        p->info->range_line = p->line;
        p->info->have_range = true;
    } else if (strcmp(key, "NumMFs") == 0) {
        fis_status_t st = parse_count(p, key, value, FUZZY_MAX_MFS, &v->num_mfs);
        if (st != FIS_OK) {
            return st;
        }
        p->info->have_num_mfs = true;
    } else if (strncmp(key, "MF", 2) == 0) {
        return mf_key(p, key, value);
    } else {
        return perr(p, p->line, "unknown key '%s'; expected Name, Range, NumMFs or MFk", key);
    }
    return FIS_OK;
}

static bool parse_int_token(const char **s, long *out)
{
    const char *q = skip_ws(*s);
    char *end = NULL;
    errno = 0;
    const long v = strtol(q, &end, 10);
    if (end == q || errno != 0) {
        return false;
    }
    *out = v;
    *s = end;
    return true;
}

/* One side of a rule: the input indices before ',' or the output indices before '(weight)'. */
typedef struct {
    const char *what;      /* "input" or "output", as in messages */
    const char *count_key; /* the [System] key that gives how many: "NumInputs" or "NumOutputs" */
    char end;              /* the character that closes the list */
    const char *then;      /* what the messages say follows the list */
    const char *more_tail; /* end of the "more than" message */
} rule_side_t;

static const rule_side_t rule_inputs = {"input", "NumInputs", ',', "','", " before ','"};
static const rule_side_t rule_outputs = {"output", "NumOutputs", '(', "'(weight)'", ""};

/* Reads the MF indices of one side from *s (one per variable of vars, each in -num_mfs..num_mfs, 0 = not
 * used) into out, and advances *s past the closing character. */
static fis_status_t rule_indices(parser_t *p, const char *line, const char **s, const rule_side_t *side,
                                 const fuzzy_variable_t *vars, size_t n_vars, int *out)
{
    size_t n = 0;
    for (;;) {
        *s = skip_ws(*s);
        if (**s == side->end) {
            (*s)++;
            break;
        }
        long v = 0;
        if (!parse_int_token(s, &v)) {
            return perr(p, p->line, "rule '%s': expected %zu %s MF indices then %s", line, n_vars, side->what,
                        side->then);
        }
        if (n >= n_vars) {
            return perr(p, p->line, "rule '%s': more than %s=%zu %s indices%s", line, side->count_key, n_vars,
                        side->what, side->more_tail);
        }
        const long lim = (long)vars[n].num_mfs;
        if (v < -lim || v > lim) {
            return perr(p, p->line, "rule '%s': %s %zu index %ld, allowed -%ld..%ld (0 = not used)", line,
                        side->what, n + 1, v, lim, lim);
        }
        out[n++] = (int)v;
    }
    if (n != n_vars) {
        return perr(p, p->line, "rule '%s': %zu %s indices, expected %s=%zu", line, n, side->what,
                    side->count_key, n_vars);
    }
    return FIS_OK;
}

static fis_status_t rule_line(parser_t *p, const char *line)
{
    fuzzy_config_t *cfg = p->cfg;
    if (p->rules_read >= p->declared_rules) {
        return perr(p, p->line, "more rules than NumRules=%zu", p->declared_rules);
    }
    fuzzy_rule_t *rule = &cfg->rules[p->rules_read];
    *rule = (fuzzy_rule_t){0};
    const char *s = line;
    fis_status_t st = rule_indices(p, line, &s, &rule_inputs, cfg->inputs, cfg->num_inputs, rule->antecedent);
    if (st == FIS_OK) {
        st = rule_indices(p, line, &s, &rule_outputs, cfg->outputs, cfg->num_outputs, rule->consequent);
    }
    if (st != FIS_OK) {
        return st;
    }
    char *end = NULL;
    errno = 0;
    const double w = strtod(s, &end);
    if (end == s || errno != 0 || !isfinite(w) || w < 0.0 || w > 1.0) {
        return perr(p, p->line, "rule '%s': expected a weight in [0, 1] inside '( )'", line);
    }
    s = skip_ws(end);
    if (*s != ')') {
        return perr(p, p->line, "rule '%s': expected ')' after the weight", line);
    }
    s = skip_ws(s + 1);
    if (*s != ':') {
        return perr(p, p->line, "rule '%s': expected ': 1' (AND) or ': 2' (OR) after the weight", line);
    }
    s++;
    long conn = 0;
    if (!parse_long(s, &conn) || (conn != 1 && conn != 2)) {
        return perr(p, p->line, "rule '%s': connective must be 1 (AND) or 2 (OR)", line);
    }
    bool any = false;
    for (size_t i = 0; i < cfg->num_inputs; i++) {
        any = any || rule->antecedent[i] != 0;
    }
    if (!any) {
        return perr(p, p->line, "rule '%s': every input index is 0; a rule needs at least one antecedent",
                    line);
    }
    rule->weight = w;
    rule->connective = conn == 1 ? FUZZY_CONN_AND : FUZZY_CONN_OR;
    for (size_t q = 0; q < p->rules_read; q++) {
        if (fuzzy_rules_same_antecedent(&cfg->rules[q], rule, cfg->num_inputs)) {
            return perr(p, p->line,
                        "rule '%s': same antecedent as rule %zu (line %d); allowed: one rule per antecedent",
                        line, q + 1, p->rule_line[q]);
        }
    }
    p->rule_line[p->rules_read] = p->line;
    p->rules_read++;
    return FIS_OK;
}

static fis_status_t check_system_done(parser_t *p)
{
    if (!p->have_type) {
        return perr(p, p->system_line, "[System] has no Type='mamdani'");
    }
    if (!p->have_num_inputs || !p->have_num_outputs || !p->have_num_rules) {
        return perr(p, p->system_line, "[System] needs NumInputs, NumOutputs and NumRules");
    }
    return FIS_OK;
}

static fis_status_t check_variable_done(parser_t *p, const var_info_t *info, const fuzzy_variable_t *v,
                                        const char *what, size_t idx, int missing_line)
{
    if (!info->seen) {
        return perr(p, missing_line, "[%s%zu] is missing (it must come before [Rules])", what, idx + 1);
    }
    if (!info->have_name || !info->have_range || !info->have_num_mfs) {
        return perr(p, info->header_line, "[%s%zu] needs Name, Range and NumMFs", what, idx + 1);
    }
    for (size_t k = 0; k < v->num_mfs; k++) {
        if (!(info->mf_defined & (1u << k))) {
            return perr(p, info->header_line, "[%s%zu] has NumMFs=%zu but MF%zu is missing", what, idx + 1,
                        v->num_mfs, k + 1);
        }
    }
    for (size_t k = 0; k < v->num_mfs; k++) {
        if (!fuzzy_mf_reaches(&v->mfs[k], v->min, v->max)) {
            return perr(p, info->mf_line[k],
                        "[%s%zu] MF%zu is zero everywhere in Range=[%g %g] (line %d); allowed: an MF that is "
                        "non-zero somewhere inside the range",
                        what, idx + 1, k + 1, v->min, v->max, info->range_line);
        }
    }
    return FIS_OK;
}

static fis_status_t check_all_variables(parser_t *p, int missing_line)
{
    for (size_t i = 0; i < p->cfg->num_inputs; i++) {
        const fis_status_t st =
            check_variable_done(p, &p->inputs[i], &p->cfg->inputs[i], "Input", i, missing_line);
        if (st != FIS_OK) {
            return st;
        }
    }
    for (size_t o = 0; o < p->cfg->num_outputs; o++) {
        const fis_status_t st =
            check_variable_done(p, &p->outputs[o], &p->cfg->outputs[o], "Output", o, missing_line);
        if (st != FIS_OK) {
            return st;
        }
    }
    return FIS_OK;
}

static fis_status_t leave_section(parser_t *p)
{
    if (p->sec == SEC_SYSTEM) {
        return check_system_done(p);
    }
    return FIS_OK;
}

static fis_status_t section_header(parser_t *p, const char *line)
{
    fis_status_t st = leave_section(p);
    if (st != FIS_OK) {
        return st;
    }
    const size_t len = strlen(line);
    if (line[len - 1] != ']') {
        return perr(p, p->line, "'%s': expected a section header like [System], [Input1], [Output1], [Rules]",
                    line);
    }
    char name[32];
    if (len - 2 >= sizeof name) {
        return perr(p, p->line, "'%s': unknown section", line);
    }
    memcpy(name, line + 1, len - 2);
    name[len - 2] = '\0';
    if (strcmp(name, "System") == 0) {
        if (p->system_line != 0) {
            return perr(p, p->line, "second [System] section (first at line %d)", p->system_line);
        }
        p->sec = SEC_SYSTEM;
        p->system_line = p->line;
        return FIS_OK;
    }
    if (p->system_line == 0) {
        return perr(p, p->line, "[%s] before [System]: the file must start with [System]", name);
    }
    if (strcmp(name, "Rules") == 0) {
        if (p->rules_line != 0) {
            return perr(p, p->line, "second [Rules] section (first at line %d)", p->rules_line);
        }
        p->sec = SEC_RULES;
        p->rules_line = p->line;
        /* Rules refer to MF counts: every variable must be complete by now. */
        return check_all_variables(p, p->line);
    }
    const bool is_in = strncmp(name, "Input", 5) == 0;
    const bool is_out = strncmp(name, "Output", 6) == 0;
    long idx = 0;
    if ((!is_in && !is_out) || !parse_long(name + (is_in ? 5 : 6), &idx)) {
        return perr(p, p->line, "unknown section [%s]; expected [System], [InputN], [OutputN] or [Rules]",
                    name);
    }
    const size_t n = is_in ? p->cfg->num_inputs : p->cfg->num_outputs;
    if (idx < 1 || (size_t)idx > n) {
        return perr(p, p->line, "[%s]: expected %s1..%s%zu (Num%ss=%zu)", name, is_in ? "Input" : "Output",
                    is_in ? "Input" : "Output", n, is_in ? "Input" : "Output", n);
    }
    var_info_t *info = is_in ? &p->inputs[idx - 1] : &p->outputs[idx - 1];
    if (info->seen) {
        return perr(p, p->line, "[%s] appears twice (first at line %d)", name, info->header_line);
    }
    info->seen = true;
    info->header_line = p->line;
    p->info = info;
    p->var = is_in ? &p->cfg->inputs[idx - 1] : &p->cfg->outputs[idx - 1];
    p->sec = is_in ? SEC_INPUT : SEC_OUTPUT;
    return FIS_OK;
}

static fis_status_t content_line(parser_t *p, char *line)
{
    if (p->sec == SEC_NONE) {
        return perr(p, p->line, "'%s' outside any section; the file must start with [System]", line);
    }
    if (p->sec == SEC_RULES) {
        return rule_line(p, line);
    }
    char *eq = strchr(line, '=');
    if (eq == NULL) {
        return perr(p, p->line, "'%s': expected Key=Value", line);
    }
    *eq = '\0';
    const char *key = trim(line);
    const char *value = trim(eq + 1);
    if (*key == '\0' || *value == '\0') {
        return perr(p, p->line, "expected Key=Value with a non-empty key and value");
    }
    return p->sec == SEC_SYSTEM ? system_key(p, key, value) : variable_key(p, key, value);
}

static fis_status_t parse(tank_lines_t *src, const char *file, fuzzy_config_t *cfg, tank_error_t *err)
{
    if (cfg == NULL) {
        return FIS_ERR_NULL;
    }
    *cfg = (fuzzy_config_t){0};
    cfg->resolution = FUZZY_DEFAULT_RESOLUTION;
    parser_t p;
    memset(&p, 0, sizeof p);
    p.cfg = cfg;
    p.err = err;
    p.file = file;
    char buf[FIS_MAX_LINE + 1];
    while (tank_lines_read(src, buf, (int)sizeof buf) != NULL) {
        p.line = (int)src->line;
        if (src->long_line != 0) {
            return perr(&p, p.line, "line longer than %d characters", FIS_MAX_LINE);
        }
        char *line = trim(buf);
        if (*line == '\0' || *line == '%' || *line == '#') {
            continue;
        }
        const fis_status_t st = *line == '[' ? section_header(&p, line) : content_line(&p, line);
        if (st != FIS_OK) {
            return st;
        }
    }
    if (tank_lines_stop(src) != TANK_LINES_END) {
        char text[TANK_ERROR_MESSAGE_MAX / 2];
        const bool limit = tank_lines_stop(src) != TANK_LINES_READ_ERROR;
        return perr(&p, limit ? (int)src->stop_line : p.line, "%s",
                    tank_lines_stop_text(src, text, sizeof text));
    }
    if (p.system_line == 0) {
        return perr(&p, 0, "no [System] section: not a .fis file");
    }
    fis_status_t st = leave_section(&p);
    if (st != FIS_OK) {
        return st;
    }
    st = check_all_variables(&p, 0);
    if (st != FIS_OK) {
        return st;
    }
    if (p.rules_line == 0) {
        return perr(&p, 0, "no [Rules] section");
    }
    if (p.rules_read != p.declared_rules) {
        return perr(&p, p.rules_line, "[Rules] has %zu rules but NumRules=%zu", p.rules_read,
                    p.declared_rules);
    }
    cfg->num_rules = p.rules_read;
    for (size_t o = 0; o < cfg->num_outputs; o++) {
        bool set = false;
        for (size_t r = 0; r < cfg->num_rules && !set; r++) {
            set = cfg->rules[r].consequent[o] != 0 && cfg->rules[r].weight > 0.0;
        }
        if (!set) {
            return perr(
                &p, p.rules_line,
                "no rule of weight > 0 sets [Output%zu] '%s' (it would stay at mid-range); allowed: at "
                "least one such rule per output",
                o + 1, cfg->outputs[o].name);
        }
    }
    tank_error_t ferr;
    if (fuzzy_validate(cfg, &ferr) != FUZZY_OK) {
        return perr(&p, 0, "%s", ferr.message);
    }
    tank_error_clear(err);
    return FIS_OK;
}

const char *fis_strerror(fis_status_t status)
{
    switch (status) {
    case FIS_OK:
        return "ok";
    case FIS_ERR_NULL:
        return "NULL argument";
    case FIS_ERR_IO:
        return "the .fis file cannot be opened or closed";
    case FIS_ERR_PARSE:
        return "malformed or unsupported .fis content";
    }
    return "unknown fis status";
}

fis_status_t fis_parse_string(const char *text, fuzzy_config_t *cfg, tank_error_t *err)
{
    if (text == NULL) {
        return FIS_ERR_NULL;
    }
    tank_lines_t src;
    tank_lines_init_text(&src, text);
    return parse(&src, NULL, cfg, err);
}

fis_status_t fis_parse_stream(FILE *stream, fuzzy_config_t *cfg, tank_error_t *err)
{
    if (stream == NULL) {
        return FIS_ERR_NULL;
    }
    tank_lines_t src;
    tank_lines_init_stream(&src, stream);
    return parse(&src, NULL, cfg, err);
}

/* A failed system call on the file at path: "<what>: <strerror>", the whole file (line 0). */
static void io_error(tank_error_t *err, const char *path, int sys_errno, const char *what)
{
    tank_error_set_at(err, path, 0, "%s: %s", what, strerror(sys_errno));
    if (err != NULL) {
        err->sys_errno = sys_errno;
    }
}

fis_status_t fis_load_file(const char *path, fuzzy_config_t *cfg, tank_error_t *err)
{
    if (path == NULL || cfg == NULL) {
        return FIS_ERR_NULL;
    }
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        io_error(err, path, errno, "cannot open");
        return FIS_ERR_IO;
    }
    /* A directory opens but cannot be read; other files that are not regular (a device, a pipe) are read
     * within the bounds of tank_lines. */
    struct stat info;
    if (fstat(fileno(f), &info) == 0 && S_ISDIR(info.st_mode)) {
        (void)fclose(f);
        io_error(err, path, EISDIR, "cannot read");
        return FIS_ERR_IO;
    }
    tank_lines_t src;
    tank_lines_init_stream(&src, f);
    const fis_status_t st = parse(&src, path, cfg, err);
    if (fclose(f) != 0 && st == FIS_OK) {
        io_error(err, path, errno, "close failed");
        return FIS_ERR_IO;
    }
    return st;
}
