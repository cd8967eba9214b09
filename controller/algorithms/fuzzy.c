#include "fuzzy.h"

#include <float.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

/* Inputs are validated finite, so plain comparisons replace fmin/fmax (libm calls in the inner loops). */
static inline double dmin(double a, double b)
{
    return a < b ? a : b;
}

static inline double dmax(double a, double b)
{
    return a > b ? a : b;
}

size_t fuzzy_mf_num_params(fuzzy_mf_kind_t kind)
{
    switch (kind) {
    case FUZZY_MF_TRIANGLE:
        return 3;
    case FUZZY_MF_TRAPEZOID:
        return 4;
    case FUZZY_MF_GAUSSIAN:
        return 2;
    }
    return 0;
}

double fuzzy_mf_eval(const fuzzy_mf_t *mf, double x)
{
    const double *p = mf->params;
    switch (mf->kind) {
    case FUZZY_MF_TRIANGLE:
        /* x < b implies a < b (x >= a), x > b implies c > b: no division by zero for shoulders a == b. */
        if (x < p[0] || x > p[2]) {
            return 0.0;
        }
        if (x < p[1]) {
            return (x - p[0]) / (p[1] - p[0]);
        }
        if (x > p[1]) {
            return (p[2] - x) / (p[2] - p[1]);
        }
        return 1.0;
    case FUZZY_MF_TRAPEZOID:
        if (x < p[0] || x > p[3]) {
            return 0.0;
        }
        if (x < p[1]) {
            return (x - p[0]) / (p[1] - p[0]);
        }
        if (x > p[2]) {
            return (p[3] - x) / (p[3] - p[2]);
        }
        return 1.0;
    case FUZZY_MF_GAUSSIAN: {
        const double z = (x - p[1]) / p[0];
        return exp(-0.5 * z * z);
    }
    }
    return 0.0;
}

const char *fuzzy_strerror(fuzzy_status_t status)
{
    switch (status) {
    case FUZZY_OK:
        return "ok";
    case FUZZY_ERR_NULL:
        return "NULL pointer argument";
    case FUZZY_ERR_COUNT:
        return "number of inputs/outputs/rules/MFs outside 1..capacity";
    case FUZZY_ERR_METHOD:
        return "unknown AND/OR/implication/aggregation/defuzzification method";
    case FUZZY_ERR_RESOLUTION:
        return "defuzzification resolution out of range";
    case FUZZY_ERR_RANGE:
        return "variable range must be finite with min < max";
    case FUZZY_ERR_MF:
        return "membership function kind unknown or parameters not finite / not ordered";
    case FUZZY_ERR_RULE:
        return "rule refers to a missing MF, has no antecedent, or has a bad weight/connective";
    case FUZZY_ERR_INPUT:
        return "wrong number of inputs or an input is not finite";
    case FUZZY_ERR_EXACT:
        return "exact defuzzification needs trimf/trapmf outputs, max or sum aggregation and centroid or "
               "bisector";
    }
    return "unknown fuzzy status";
}

static fuzzy_status_t fail(tank_error_t *err, fuzzy_status_t st, const char *msg)
{
    tank_error_set(err, "%s", msg);
    return st;
}

static bool magnitude_ok(double v)
{
    return isfinite(v) && fabs(v) <= FUZZY_MAX_MAGNITUDE;
}

bool fuzzy_range_valid(double min, double max)
{
    return magnitude_ok(min) && magnitude_ok(max) && min < max;
}

bool fuzzy_mf_params_valid(const fuzzy_mf_t *mf)
{
    const size_t n = fuzzy_mf_num_params(mf->kind);
    if (n == 0) {
        return false;
    }
    for (size_t i = 0; i < n; i++) {
        if (!magnitude_ok(mf->params[i])) {
            return false;
        }
    }
    if (mf->kind == FUZZY_MF_GAUSSIAN) {
        return mf->params[0] > 0.0;
    }
    for (size_t i = 1; i < n; i++) {
        if (mf->params[i] < mf->params[i - 1]) {
            return false;
        }
    }
    return mf->params[0] < mf->params[n - 1];
}

bool fuzzy_mf_reaches(const fuzzy_mf_t *mf, double min, double max)
{
    const double *p = mf->params;
    switch (mf->kind) {
    case FUZZY_MF_TRIANGLE:
        return p[0] < max && p[2] > min;
    case FUZZY_MF_TRAPEZOID:
        return p[0] < max && p[3] > min;
    case FUZZY_MF_GAUSSIAN:
        return p[1] + 3.0 * p[0] > min && p[1] - 3.0 * p[0] < max;
    }
    return false;
}

bool fuzzy_rules_same_antecedent(const fuzzy_rule_t *a, const fuzzy_rule_t *b, size_t n_inputs)
{
    size_t used = 0;
    for (size_t i = 0; i < n_inputs; i++) {
        if (a->antecedent[i] != b->antecedent[i]) {
            return false;
        }
        used += a->antecedent[i] != 0 ? 1u : 0u;
    }
    return used <= 1 || a->connective == b->connective;
}

static fuzzy_status_t check_variable(const fuzzy_variable_t *v, int idx, int is_out, tank_error_t *err)
{
    char msg[160];
    const char *what = is_out ? "output" : "input";
    if (!fuzzy_range_valid(v->min, v->max)) {
        snprintf(msg, sizeof msg, "%s %d: range [%g %g]; allowed: min < max, both within +-%g", what, idx + 1,
                 v->min, v->max, FUZZY_MAX_MAGNITUDE);
        return fail(err, FUZZY_ERR_RANGE, msg);
    }
    if (v->num_mfs < 1 || v->num_mfs > FUZZY_MAX_MFS) {
        snprintf(msg, sizeof msg, "%s %d: %zu MFs, allowed 1..%d", what, idx + 1, v->num_mfs, FUZZY_MAX_MFS);
        return fail(err, FUZZY_ERR_COUNT, msg);
    }
    for (size_t m = 0; m < v->num_mfs; m++) {
        if (!fuzzy_mf_params_valid(&v->mfs[m])) {
            snprintf(msg, sizeof msg,
                     "%s %d MF %zu: bad parameters (trimf a<=b<=c with a<c, trapmf a<=b<=c<=d with a<d, "
                     "gaussmf sigma>0, all within +-%g)",
                     what, idx + 1, m + 1, FUZZY_MAX_MAGNITUDE);
            return fail(err, FUZZY_ERR_MF, msg);
        }
        if (!fuzzy_mf_reaches(&v->mfs[m], v->min, v->max)) {
            snprintf(msg, sizeof msg, "%s %d MF %zu: zero everywhere in the range [%g %g]", what, idx + 1,
                     m + 1, v->min, v->max);
            return fail(err, FUZZY_ERR_MF, msg);
        }
    }
    return FUZZY_OK;
}

fuzzy_status_t fuzzy_validate(const fuzzy_config_t *cfg, tank_error_t *err)
{
    char msg[160];
    if (cfg == NULL) {
        return fail(err, FUZZY_ERR_NULL, "NULL configuration");
    }
    if (cfg->num_inputs < 1 || cfg->num_inputs > FUZZY_MAX_INPUTS || cfg->num_outputs < 1 ||
        cfg->num_outputs > FUZZY_MAX_OUTPUTS || cfg->num_rules < 1 || cfg->num_rules > FUZZY_MAX_RULES) {
        snprintf(msg, sizeof msg, "%zu inputs, %zu outputs, %zu rules; allowed 1..%d, 1..%d, 1..%d",
                 cfg->num_inputs, cfg->num_outputs, cfg->num_rules, FUZZY_MAX_INPUTS, FUZZY_MAX_OUTPUTS,
                 FUZZY_MAX_RULES);
        return fail(err, FUZZY_ERR_COUNT, msg);
    }
    if ((cfg->and_method != FUZZY_AND_MIN && cfg->and_method != FUZZY_AND_PROD) ||
        (cfg->or_method != FUZZY_OR_MAX && cfg->or_method != FUZZY_OR_PROBOR) ||
        (cfg->imp_method != FUZZY_IMP_MIN && cfg->imp_method != FUZZY_IMP_PROD) ||
        (cfg->agg_method != FUZZY_AGG_MAX && cfg->agg_method != FUZZY_AGG_SUM &&
         cfg->agg_method != FUZZY_AGG_PROBOR) ||
        (unsigned)cfg->defuzz_method > (unsigned)FUZZY_DEFUZZ_LOM) {
        return fail(err, FUZZY_ERR_METHOD, "unknown AND/OR/imp/agg/defuzz method");
    }
    if (cfg->resolution < FUZZY_MIN_RESOLUTION || cfg->resolution > FUZZY_MAX_RESOLUTION) {
        snprintf(msg, sizeof msg, "resolution %zu, allowed %d..%d", cfg->resolution, FUZZY_MIN_RESOLUTION,
                 FUZZY_MAX_RESOLUTION);
        return fail(err, FUZZY_ERR_RESOLUTION, msg);
    }
    if (cfg->defuzz_mode != FUZZY_DEFUZZ_MODE_SAMPLED && cfg->defuzz_mode != FUZZY_DEFUZZ_MODE_EXACT) {
        return fail(err, FUZZY_ERR_EXACT, "unknown defuzzification mode, allowed sampled (0) or exact (1)");
    }
    if (cfg->defuzz_mode == FUZZY_DEFUZZ_MODE_EXACT) {
        if (cfg->agg_method == FUZZY_AGG_PROBOR) {
            return fail(err, FUZZY_ERR_EXACT,
                        "exact defuzzification: AggMethod probor makes the set curved; allowed max or sum");
        }
        if (cfg->defuzz_method != FUZZY_DEFUZZ_CENTROID && cfg->defuzz_method != FUZZY_DEFUZZ_BISECTOR) {
            return fail(err, FUZZY_ERR_EXACT,
                        "exact defuzzification: DefuzzMethod must be centroid or bisector (mom/som/lom: use "
                        "the sampled mode)");
        }
    }
    for (size_t i = 0; i < cfg->num_inputs; i++) {
        const fuzzy_status_t st = check_variable(&cfg->inputs[i], (int)i, 0, err);
        if (st != FUZZY_OK) {
            return st;
        }
    }
    for (size_t o = 0; o < cfg->num_outputs; o++) {
        const fuzzy_status_t st = check_variable(&cfg->outputs[o], (int)o, 1, err);
        if (st != FUZZY_OK) {
            return st;
        }
        for (size_t m = 0; m < cfg->outputs[o].num_mfs && cfg->defuzz_mode == FUZZY_DEFUZZ_MODE_EXACT; m++) {
            if (cfg->outputs[o].mfs[m].kind == FUZZY_MF_GAUSSIAN) {
                snprintf(
                    msg, sizeof msg,
                    "output %zu MF %zu: gaussmf is curved; exact defuzzification allows trimf and trapmf "
                    "output MFs",
                    o + 1, m + 1);
                return fail(err, FUZZY_ERR_EXACT, msg);
            }
        }
    }
    for (size_t r = 0; r < cfg->num_rules; r++) {
        const fuzzy_rule_t *rule = &cfg->rules[r];
        size_t used = 0;
        for (size_t i = 0; i < cfg->num_inputs; i++) {
            const int k = rule->antecedent[i];
            if (k == 0) {
                continue;
            }
            used++;
            if (abs(k) > (int)cfg->inputs[i].num_mfs) {
                snprintf(msg, sizeof msg, "rule %zu: input %zu uses MF %d, allowed -%zu..%zu", r + 1, i + 1,
                         k, cfg->inputs[i].num_mfs, cfg->inputs[i].num_mfs);
                return fail(err, FUZZY_ERR_RULE, msg);
            }
        }
        if (used == 0) {
            snprintf(msg, sizeof msg, "rule %zu: no antecedent (all input indices are 0)", r + 1);
            return fail(err, FUZZY_ERR_RULE, msg);
        }
        for (size_t o = 0; o < cfg->num_outputs; o++) {
            const int k = rule->consequent[o];
            if (abs(k) > (int)cfg->outputs[o].num_mfs) {
                snprintf(msg, sizeof msg, "rule %zu: output %zu uses MF %d, allowed -%zu..%zu", r + 1, o + 1,
                         k, cfg->outputs[o].num_mfs, cfg->outputs[o].num_mfs);
                return fail(err, FUZZY_ERR_RULE, msg);
            }
        }
        if (!isfinite(rule->weight) || rule->weight < 0.0 || rule->weight > 1.0) {
            snprintf(msg, sizeof msg, "rule %zu: weight %g, allowed [0, 1]", r + 1, rule->weight);
            return fail(err, FUZZY_ERR_RULE, msg);
        }
        if (rule->connective != FUZZY_CONN_AND && rule->connective != FUZZY_CONN_OR) {
            snprintf(msg, sizeof msg, "rule %zu: connective must be AND (1) or OR (2)", r + 1);
            return fail(err, FUZZY_ERR_RULE, msg);
        }
        for (size_t q = 0; q < r; q++) {
            if (fuzzy_rules_same_antecedent(&cfg->rules[q], rule, cfg->num_inputs)) {
                snprintf(msg, sizeof msg,
                         "rule %zu: same antecedent as rule %zu; allowed: one rule per antecedent", r + 1,
                         q + 1);
                return fail(err, FUZZY_ERR_RULE, msg);
            }
        }
    }
    /* An output that no rule of positive weight sets is the mid-range for ever (e.g. every weight 0). */
    for (size_t o = 0; o < cfg->num_outputs; o++) {
        bool set = false;
        for (size_t r = 0; r < cfg->num_rules && !set; r++) {
            set = cfg->rules[r].consequent[o] != 0 && cfg->rules[r].weight > 0.0;
        }
        if (!set) {
            snprintf(msg, sizeof msg, "output %zu: no rule of weight > 0 sets it; allowed: at least one",
                     o + 1);
            return fail(err, FUZZY_ERR_RULE, msg);
        }
    }
    tank_error_clear(err);
    return FUZZY_OK;
}

/* The grid point j of output v, written once so that tables, sums and the fallback agree bit for bit. */
static inline double grid_x(const fuzzy_variable_t *v, double dx, size_t j)
{
    return v->min + (double)j * dx;
}

static inline double grid_dx(const fuzzy_variable_t *v, size_t n)
{
    return (v->max - v->min) / (double)(n - 1);
}

static void build_tables(fuzzy_t *self)
{
    const fuzzy_config_t *cfg = &self->cfg;
    const size_t n = cfg->resolution;
    const size_t stride = n + (n & 1u);
    self->stride = stride;
    size_t need = 0;
    for (size_t o = 0; o < cfg->num_outputs; o++) {
        need += cfg->outputs[o].num_mfs * stride;
    }
    self->tabled = cfg->defuzz_mode == FUZZY_DEFUZZ_MODE_SAMPLED && n <= FUZZY_TABLE_MAX_RESOLUTION &&
                   need <= FUZZY_TABLE_CAPACITY;
    if (!self->tabled) {
        return;
    }
    size_t base = 0;
    for (size_t o = 0; o < cfg->num_outputs; o++) {
        const fuzzy_variable_t *v = &cfg->outputs[o];
        const double dx = grid_dx(v, n);
        self->table_base[o] = base;
        for (size_t j = 0; j < stride; j++) {
            self->grid[o * stride + j] = grid_x(v, dx, j);
        }
        for (size_t m = 0; m < v->num_mfs; m++) {
            double *row = &self->table[base + m * stride];
            row[stride - 1u] = 0.0; /* the padding, if any (overwritten below otherwise) */
            size_t lo = n;
            size_t hi = 0;
            for (size_t j = 0; j < n; j++) {
                row[j] = fuzzy_mf_eval(&v->mfs[m], grid_x(v, dx, j));
                if (row[j] > 0.0) {
                    lo = j < lo ? j : lo;
                    hi = j + 1;
                }
            }
            self->support_lo[o][m] = lo < hi ? lo : 0;
            self->support_hi[o][m] = hi;
        }
        base += v->num_mfs * stride;
    }
}

static void rule_set_add(uint64_t *set, size_t r)
{
    set[r / 64u] |= UINT64_C(1) << (r % 64u);
}

/* The rule sets of fuzzy_t (see there). */
static void build_rule_sets(fuzzy_t *self)
{
    const fuzzy_config_t *cfg = &self->cfg;
    memset(self->free_rules, 0, sizeof self->free_rules);
    memset(self->rules_pos, 0, sizeof self->rules_pos);
    memset(self->rules_neg, 0, sizeof self->rules_neg);
    memset(self->weighted_rules, 0, sizeof self->weighted_rules);
    for (size_t r = 0; r < cfg->num_rules; r++) {
        const fuzzy_rule_t *rule = &cfg->rules[r];
        if (rule->weight > 0.0) {
            rule_set_add(self->weighted_rules, r);
        }
        for (size_t i = 0; i < cfg->num_inputs; i++) {
            const int k = rule->antecedent[i];
            if (k == 0 || rule->connective == FUZZY_CONN_OR) {
                /* An OR rule fires on any one of its inputs: no single input rules it out. */
                rule_set_add(self->free_rules[i], r);
            } else if (k > 0) {
                rule_set_add(self->rules_pos[i][k - 1], r);
            } else {
                rule_set_add(self->rules_neg[i][-k - 1], r);
            }
        }
    }
}

fuzzy_status_t fuzzy_init(fuzzy_t *self, const fuzzy_config_t *cfg, tank_error_t *err)
{
    if (self == NULL) {
        return fail(err, FUZZY_ERR_NULL, "NULL engine");
    }
    const fuzzy_status_t st = fuzzy_validate(cfg, err);
    if (st != FUZZY_OK) {
        return st;
    }
    self->cfg = *cfg;
    self->stats = (fuzzy_stats_t){0};
    build_tables(self);
    build_rule_sets(self);
    return FUZZY_OK;
}

static inline double implication(const fuzzy_config_t *cfg, double strength, double mu)
{
    return cfg->imp_method == FUZZY_IMP_MIN ? dmin(strength, mu) : strength * mu;
}

static inline double aggregation(const fuzzy_config_t *cfg, double acc, double imp)
{
    switch (cfg->agg_method) {
    case FUZZY_AGG_MAX:
        return dmax(acc, imp);
    case FUZZY_AGG_SUM:
        return acc + imp;
    case FUZZY_AGG_PROBOR:
        return acc + imp - acc * imp;
    }
    return acc;
}

/* One fired output set: implication of `strength` with MF mf (or its complement). */
typedef struct {
    const fuzzy_mf_t *mf;
    size_t index; /* of mf in its variable (0-based) */
    double strength;
    int negated;
} fired_t;

/* With max aggregation, rules sharing a consequent collapse into one fired set with the largest strength:
 * exact, because min and prod implications are monotone in the strength. The other aggregations keep one
 * fired set per rule, in rule order. active[0..n_active) are the rules with a normal strength (>= DBL_MIN) in
 * rule order (a zero strength adds nothing to either). Returns the number of fired sets. */
static size_t fired_sets(const fuzzy_config_t *cfg, size_t o, const double *strength, const size_t *active,
                         size_t n_active, fired_t *out)
{
    const fuzzy_variable_t *v = &cfg->outputs[o];
    size_t n = 0;
    if (cfg->agg_method == FUZZY_AGG_MAX) {
        double pos[FUZZY_MAX_MFS];
        double neg[FUZZY_MAX_MFS];
        for (size_t m = 0; m < v->num_mfs; m++) {
            pos[m] = 0.0;
            neg[m] = 0.0;
        }
        for (size_t a = 0; a < n_active; a++) {
            const size_t r = active[a];
            const int k = cfg->rules[r].consequent[o];
            if (k > 0) {
                pos[k - 1] = dmax(pos[k - 1], strength[r]);
            } else if (k < 0) {
                neg[-k - 1] = dmax(neg[-k - 1], strength[r]);
            }
        }
        for (size_t m = 0; m < v->num_mfs; m++) {
            if (pos[m] > 0.0) {
                out[n++] = (fired_t){.mf = &v->mfs[m], .index = m, .strength = pos[m], .negated = 0};
            }
            if (neg[m] > 0.0) {
                out[n++] = (fired_t){.mf = &v->mfs[m], .index = m, .strength = neg[m], .negated = 1};
            }
        }
        return n;
    }
    for (size_t a = 0; a < n_active; a++) {
        const size_t r = active[a];
        const int k = cfg->rules[r].consequent[o];
        if (k != 0) {
            const size_t m = (size_t)abs(k) - 1;
            out[n++] = (fired_t){.mf = &v->mfs[m], .index = m, .strength = strength[r], .negated = k < 0};
        }
    }
    return n;
}

static double aggregated_mu(const fuzzy_config_t *cfg, const fired_t *fired, size_t n_fired, double x)
{
    double acc = 0.0;
    for (size_t i = 0; i < n_fired; i++) {
        double mu = fuzzy_mf_eval(fired[i].mf, x);
        if (fired[i].negated) {
            mu = 1.0 - mu;
        }
        acc = aggregation(cfg, acc, implication(cfg, fired[i].strength, mu));
    }
    return acc;
}

/* Samples the fired sets afresh on the grid: systems too large for the tables. */
static double defuzzify_sampled(const fuzzy_config_t *cfg, size_t o, const fired_t *fired, size_t n_fired,
                                int *empty)
{
    const fuzzy_variable_t *v = &cfg->outputs[o];
    const size_t n = cfg->resolution;
    const double dx = grid_dx(v, n);
    double sum_mu = 0.0;
    double sum_xmu = 0.0;
    double mu_max = 0.0;
    for (size_t j = 0; j < n; j++) {
        const double x = grid_x(v, dx, j);
        const double mu = aggregated_mu(cfg, fired, n_fired, x);
        sum_mu += mu;
        sum_xmu += x * mu;
        mu_max = dmax(mu_max, mu);
    }
    if (!(sum_mu > 0.0)) {
        *empty = 1;
        return 0.5 * (v->min + v->max);
    }
    *empty = 0;
    switch (cfg->defuzz_method) {
    case FUZZY_DEFUZZ_CENTROID:
        return sum_xmu / sum_mu;
    case FUZZY_DEFUZZ_BISECTOR: {
        double run = 0.0;
        for (size_t j = 0; j < n; j++) {
            const double x = grid_x(v, dx, j);
            run += aggregated_mu(cfg, fired, n_fired, x);
            if (run >= 0.5 * sum_mu) {
                return x;
            }
        }
        return v->max;
    }
    case FUZZY_DEFUZZ_MOM:
    case FUZZY_DEFUZZ_SOM:
    case FUZZY_DEFUZZ_LOM: {
        double first = v->max;
        double last = v->min;
        double sum_x = 0.0;
        size_t count = 0;
        for (size_t j = 0; j < n; j++) {
            const double x = grid_x(v, dx, j);
            if (aggregated_mu(cfg, fired, n_fired, x) >= mu_max) {
                first = dmin(first, x);
                last = dmax(last, x);
                sum_x += x;
                count++;
            }
        }
        if (cfg->defuzz_method == FUZZY_DEFUZZ_SOM) {
            return first;
        }
        if (cfg->defuzz_method == FUZZY_DEFUZZ_LOM) {
            return last;
        }
        return sum_x / (double)count;
    }
    }
    return sum_xmu / sum_mu;
}

/* The sampled quadrature from the precomputed tables, in three steps over all outputs (tabled_aggregate,
 * tabled_sums, tabled_defuzzify). Bit for bit defuzzify_sampled: per grid point the aggregation sees the
 * same implied values in the same fired-set order; outside every fired set's support the implied values are
 * +0, which leave max/sum/probor and the sums unchanged, so those points are skipped. */

/* Sorts the n (<= 2 FUZZY_MAX_MFS + 2) segment ends in place, ascending. */
static void sort_ends(size_t *x, size_t n)
{
    for (size_t i = 1; i < n; i++) {
        const size_t v = x[i];
        size_t k = i;
        for (; k > 0 && x[k - 1] > v; k--) {
            x[k] = x[k - 1];
        }
        x[k] = v;
    }
}

/* max(min(s_i, mu_i)) over the fired sets (none negated) on the point pairs of [plo, phi) (plo, phi even),
 * two points at a time (packed min/max where the compiler can). Outside a set's support its samples are +0
 * and max(acc, min(s, +0)) = acc for acc >= +0, so the range is cut into segments at the sets' (pair
 * aligned) support ends and each segment takes only the sets that cover it, in fired order: bit for bit
 * taking every set on the whole range (an accumulator can at most differ in the sign of a zero, which
 * neither sum nor any comparison of the defuzzification sees), with about half the work when neighbouring
 * triangles fire. */
static void aggregate_min_max(const fuzzy_t *self, size_t o, const fired_t *fired, size_t n_fired,
                              double *restrict agg, size_t plo, size_t phi)
{
    const double *row[FUZZY_MAX_MFS];
    double s[FUZZY_MAX_MFS];
    size_t lo[FUZZY_MAX_MFS];
    size_t hi[FUZZY_MAX_MFS];
    size_t ends[2 * FUZZY_MAX_MFS + 2];
    size_t n_ends = 0;
    ends[n_ends++] = plo;
    ends[n_ends++] = phi;
    for (size_t i = 0; i < n_fired; i++) {
        row[i] = &self->table[self->table_base[o] + fired[i].index * self->stride];
        s[i] = fired[i].strength;
        const size_t l = self->support_lo[o][fired[i].index] & ~(size_t)1u;
        const size_t h = self->support_hi[o][fired[i].index];
        lo[i] = l;
        hi[i] = h + (h & 1u);
        if (l < hi[i]) {
            ends[n_ends++] = l;
            ends[n_ends++] = hi[i];
        }
    }
    sort_ends(ends, n_ends);
    for (size_t e = 0; e + 1 < n_ends; e++) {
        const size_t a = ends[e];
        const size_t b = ends[e + 1];
        if (a >= b || a < plo || b > phi) {
            continue;
        }
        size_t cover[FUZZY_MAX_MFS];
        size_t n_cover = 0;
        for (size_t i = 0; i < n_fired; i++) {
            if (lo[i] <= a && hi[i] >= b) {
                cover[n_cover++] = i;
            }
        }
#ifdef __SSE2__
        /* minpd(a, b) is a < b ? a : b and maxpd(a, b) a > b ? a : b per lane: dmin and dmax exactly. */
        __m128d sv[FUZZY_MAX_MFS];
        for (size_t c = 0; c < n_cover; c++) {
            sv[c] = _mm_set1_pd(s[cover[c]]);
        }
        /* One or two covering sets (triangles that partition the range) without the loop over sets. */
        if (n_cover == 1) {
            const double *r0 = row[cover[0]];
            for (size_t j = a; j < b; j += 2) {
                _mm_storeu_pd(agg + j, _mm_max_pd(_mm_setzero_pd(), _mm_min_pd(sv[0], _mm_loadu_pd(r0 + j))));
            }
            continue;
        }
        if (n_cover == 2) {
            const double *r0 = row[cover[0]];
            const double *r1 = row[cover[1]];
            for (size_t j = a; j < b; j += 2) {
                const __m128d acc = _mm_max_pd(_mm_setzero_pd(), _mm_min_pd(sv[0], _mm_loadu_pd(r0 + j)));
                _mm_storeu_pd(agg + j, _mm_max_pd(acc, _mm_min_pd(sv[1], _mm_loadu_pd(r1 + j))));
            }
            continue;
        }
        for (size_t j = a; j < b; j += 2) {
            __m128d acc = _mm_setzero_pd();
            for (size_t c = 0; c < n_cover; c++) {
                acc = _mm_max_pd(acc, _mm_min_pd(sv[c], _mm_loadu_pd(row[cover[c]] + j)));
            }
            _mm_storeu_pd(agg + j, acc);
        }
#else
        for (size_t j = a; j < b; j += 2) {
            double a0 = 0.0;
            double a1 = 0.0;
            for (size_t c = 0; c < n_cover; c++) {
                const size_t i = cover[c];
                a0 = dmax(a0, dmin(s[i], row[i][j]));
                a1 = dmax(a1, dmin(s[i], row[i][j + 1]));
            }
            agg[j] = a0;
            agg[j + 1] = a1;
        }
#endif
    }
}

/* The aggregated set of output o into agg (indexed by grid point), zero outside the fired sets: on
 * [*jlo, *jhi), the union of their supports, and on the padded [*plo, *phi) (even ends, up to the row's
 * stride) around it. False if no fired set reaches the grid (then the output is empty). */
static bool tabled_aggregate(const fuzzy_t *self, size_t o, const fired_t *fired, size_t n_fired, double *agg,
                             size_t span[4])
{
    const fuzzy_config_t *cfg = &self->cfg;
    const size_t n = cfg->resolution;
    size_t jlo = n;
    size_t jhi = 0;
    bool negated = false;
    for (size_t i = 0; i < n_fired; i++) {
        negated = negated || fired[i].negated;
        const size_t lo = fired[i].negated ? 0 : self->support_lo[o][fired[i].index];
        const size_t hi = fired[i].negated ? n : self->support_hi[o][fired[i].index];
        if (lo < hi) {
            jlo = lo < jlo ? lo : jlo;
            jhi = hi > jhi ? hi : jhi;
        }
    }
    if (jlo >= jhi) {
        span[0] = span[1] = span[2] = span[3] = 0;
        return false;
    }
    const size_t plo = jlo & ~(size_t)1u;
    const size_t phi = jhi + (jhi & 1u);
    span[0] = jlo;
    span[1] = jhi;
    span[2] = plo;
    span[3] = phi;
    /* Distinct MFs with max aggregation: fired_sets merged the rules, so n_fired <= num_mfs. */
    if (cfg->imp_method == FUZZY_IMP_MIN && cfg->agg_method == FUZZY_AGG_MAX && !negated) {
        aggregate_min_max(self, o, fired, n_fired, agg, plo, phi);
        return true;
    }
    for (size_t j = plo; j < phi; j++) {
        agg[j] = 0.0;
    }
    for (size_t i = 0; i < n_fired; i++) {
        const double *mu = &self->table[self->table_base[o] + fired[i].index * self->stride];
        const double s = fired[i].strength;
        if (fired[i].negated) {
            for (size_t j = 0; j < n; j++) {
                agg[j] = aggregation(cfg, agg[j], implication(cfg, s, 1.0 - mu[j]));
            }
            continue;
        }
        const size_t lo = self->support_lo[o][fired[i].index];
        const size_t hi = self->support_hi[o][fired[i].index];
        for (size_t j = lo; j < hi; j++) {
            agg[j] = aggregation(cfg, agg[j], implication(cfg, s, mu[j]));
        }
    }
    return true;
}

/* Outputs whose sums run side by side. */
#define SUM_LANES 3

/* One output's aggregated set on the grid points lo + k, k in [k0, len): its two sums go on. */
typedef struct {
    const double *agg;
    const double *x; /* the output's grid (fuzzy_t.grid) */
    size_t lo, len;
    double sum_mu, sum_xmu;
} sum_lane_t;

static void lane_sums(sum_lane_t *l, size_t k0)
{
    double sm = l->sum_mu;
    double sx = l->sum_xmu;
    for (size_t k = k0; k < l->len; k++) {
        const size_t j = l->lo + k;
        const double mu = l->agg[j];
        sm += mu;
        sx += l->x[j] * mu;
    }
    l->sum_mu = sm;
    l->sum_xmu = sx;
}

/* sum mu and sum x mu of SUM_LANES outputs, each in grid order (the same additions, bit for bit, as one
 * output at a time): every sum is a chain of dependent additions, and three outputs' chains overlap where
 * one would wait for each addition. The points all lanes have run in one loop, the rest lane by lane. A
 * lane that only repeats lane 0 (fewer outputs than lanes) is computed and not used. */
static void tabled_sums(sum_lane_t lane[SUM_LANES])
{
    size_t common = lane[0].len;
    for (int g = 1; g < SUM_LANES; g++) {
        common = lane[g].len < common ? lane[g].len : common;
    }
    const double *a0 = lane[0].agg;
    const double *a1 = lane[1].agg;
    const double *a2 = lane[2].agg;
    const double *x0 = lane[0].x;
    const double *x1 = lane[1].x;
    const double *x2 = lane[2].x;
    double m0 = 0.0, m1 = 0.0, m2 = 0.0;
    double s0 = 0.0, s1 = 0.0, s2 = 0.0;
    for (size_t k = 0; k < common; k++) {
        const size_t j0 = lane[0].lo + k;
        const size_t j1 = lane[1].lo + k;
        const size_t j2 = lane[2].lo + k;
        m0 += a0[j0];
        m1 += a1[j1];
        m2 += a2[j2];
        s0 += x0[j0] * a0[j0];
        s1 += x1[j1] * a1[j1];
        s2 += x2[j2] * a2[j2];
    }
    lane[0].sum_mu = m0;
    lane[1].sum_mu = m1;
    lane[2].sum_mu = m2;
    lane[0].sum_xmu = s0;
    lane[1].sum_xmu = s1;
    lane[2].sum_xmu = s2;
    for (int g = 0; g < SUM_LANES; g++) {
        lane_sums(&lane[g], common);
    }
}

/* The crisp output o from its aggregated set on [jlo, jhi) and its sums. */
static double tabled_defuzzify(const fuzzy_config_t *cfg, size_t o, const double *agg, size_t jlo, size_t jhi,
                               double sum_mu, double sum_xmu, int *empty)
{
    const fuzzy_variable_t *v = &cfg->outputs[o];
    const double dx = grid_dx(v, cfg->resolution);
    *empty = 1;
    if (jlo >= jhi || !(sum_mu > 0.0)) {
        return 0.5 * (v->min + v->max);
    }
    *empty = 0;
    switch (cfg->defuzz_method) {
    case FUZZY_DEFUZZ_CENTROID:
        return sum_xmu / sum_mu;
    case FUZZY_DEFUZZ_BISECTOR: {
        double run = 0.0;
        for (size_t j = jlo; j < jhi; j++) {
            run += agg[j];
            if (run >= 0.5 * sum_mu) {
                return grid_x(v, dx, j);
            }
        }
        return v->max;
    }
    case FUZZY_DEFUZZ_MOM:
    case FUZZY_DEFUZZ_SOM:
    case FUZZY_DEFUZZ_LOM: {
        double mu_max = 0.0;
        for (size_t j = jlo; j < jhi; j++) {
            mu_max = dmax(mu_max, agg[j]);
        }
        double first = v->max;
        double last = v->min;
        double sum_x = 0.0;
        size_t count = 0;
        for (size_t j = jlo; j < jhi; j++) {
            if (agg[j] >= mu_max) {
                const double x = grid_x(v, dx, j);
                first = dmin(first, x);
                last = dmax(last, x);
                sum_x += x;
                count++;
            }
        }
        if (cfg->defuzz_method == FUZZY_DEFUZZ_SOM) {
            return first;
        }
        if (cfg->defuzz_method == FUZZY_DEFUZZ_LOM) {
            return last;
        }
        return sum_x / (double)count;
    }
    }
    return sum_xmu / sum_mu;
}

/* Every output of the tabled sampled mode; the aggregated set of output o goes to agg + o * stride (the
 * tables hold num_mfs >= 1 rows of stride per output, so that fits the scratch). */
static void defuzzify_tabled_all(fuzzy_t *self, const double *strength, const size_t *active, size_t n_active,
                                 fuzzy_result_t *result)
{
    const fuzzy_config_t *cfg = &self->cfg;
    const size_t stride = self->stride;
    size_t span[FUZZY_MAX_OUTPUTS][4];
    for (size_t o = 0; o < cfg->num_outputs; o++) {
        fired_t fired[FUZZY_MAX_RULES];
        const size_t n_fired = fired_sets(cfg, o, strength, active, n_active, fired);
        (void)tabled_aggregate(self, o, fired, n_fired, self->agg + o * stride, span[o]);
    }
    for (size_t o0 = 0; o0 < cfg->num_outputs; o0 += SUM_LANES) {
        sum_lane_t lane[SUM_LANES];
        for (size_t g = 0; g < SUM_LANES; g++) {
            /* The padded span: its extra points are zeros, which leave both sums as they are. */
            const size_t o = o0 + g < cfg->num_outputs ? o0 + g : o0;
            lane[g] = (sum_lane_t){.agg = self->agg + o * stride,
                                   .x = self->grid + o * stride,
                                   .lo = span[o][2],
                                   .len = span[o][3] - span[o][2]};
        }
        tabled_sums(lane);
        for (size_t g = 0; g < SUM_LANES && o0 + g < cfg->num_outputs; g++) {
            const size_t o = o0 + g;
            int empty = 0;
            result->outputs[o] = tabled_defuzzify(cfg, o, self->agg + o * stride, span[o][0], span[o][1],
                                                  lane[g].sum_mu, lane[g].sum_xmu, &empty);
            if (empty) {
                result->no_rule_mask |= 1u << o;
            }
        }
    }
}

/* ---- exact mode ---- */

/* Breakpoints per fired set: 4 corners and, for min implication, where each of the 2 edges meets s. */
#define EXACT_POINTS_PER_SET 6
#define EXACT_MAX_POINTS (FUZZY_MAX_RULES * EXACT_POINTS_PER_SET + 2)

/* Corners of a triangle or trapezoid as a trapezoid a <= b <= c <= d. */
static void corners(const fuzzy_mf_t *mf, double q[4])
{
    const double *p = mf->params;
    q[0] = p[0];
    q[1] = p[1];
    q[2] = mf->kind == FUZZY_MF_TRAPEZOID ? p[2] : p[1];
    q[3] = mf->kind == FUZZY_MF_TRAPEZOID ? p[3] : p[2];
}

/* The linear piece of a trapezoid q on [a, b], an interval without a corner inside, as its values at a
 * and b. The piece is chosen at the midpoint, so a vertical edge (a == b shoulder) at a or b takes the
 * one-sided value of the interval's side. */
static void mf_piece(const double q[4], double a, double b, double *ya, double *yb)
{
    const double xm = 0.5 * (a + b);
    if (xm < q[0] || xm > q[3]) {
        *ya = 0.0;
        *yb = 0.0;
    } else if (xm < q[1]) {
        *ya = (a - q[0]) / (q[1] - q[0]);
        *yb = (b - q[0]) / (q[1] - q[0]);
    } else if (xm > q[2]) {
        *ya = (q[3] - a) / (q[3] - q[2]);
        *yb = (q[3] - b) / (q[3] - q[2]);
    } else {
        *ya = 1.0;
        *yb = 1.0;
    }
}

/* Running integrals of the aggregated polygon; with half >= 0 also finds where int mu reaches half. */
typedef struct {
    double area;   /* int mu dx */
    double moment; /* int x mu dx */
    double half;   /* target area of the bisector search, < 0: no search */
    double x_half; /* the bisector, once found */
    int found;
} exact_acc_t;

/* Adds the linear piece from (a, ya) to (b, yb), b > a. */
static void exact_piece(exact_acc_t *acc, double a, double b, double ya, double yb)
{
    const double w = b - a;
    const double piece = 0.5 * w * (ya + yb);
    if (acc->half >= 0.0 && !acc->found && acc->area + piece >= acc->half) {
        /* Area from a to a + u is ya u + k u^2 / 2 with k = (yb - ya) / w; the root in the form that
         * does not cancel for either sign of k. */
        const double rem = acc->half - acc->area;
        const double k = (yb - ya) / w;
        const double disc = dmax(ya * ya + 2.0 * k * rem, 0.0);
        const double den = ya + sqrt(disc);
        const double u = den > 0.0 ? 2.0 * rem / den : 0.0;
        acc->x_half = a + dmin(dmax(u, 0.0), w);
        acc->found = 1;
    }
    acc->area += piece;
    acc->moment += w / 6.0 * (ya * (2.0 * a + b) + yb * (a + 2.0 * b));
}

static void insertion_sort(double *x, size_t n)
{
    for (size_t i = 1; i < n; i++) {
        const double v = x[i];
        size_t j = i;
        while (j > 0 && x[j - 1] > v) {
            x[j] = x[j - 1];
            j--;
        }
        x[j] = v;
    }
}

static size_t add_point(double *pts, size_t n, double x, double lo, double hi)
{
    if (x > lo && x < hi) {
        pts[n++] = x;
    }
    return n;
}

/* Walks the aggregated polygon of output o over [min, max] piece by piece into acc. */
static void exact_walk(const fuzzy_config_t *cfg, size_t o, const fired_t *fired, size_t n_fired,
                       exact_acc_t *acc)
{
    const fuzzy_variable_t *v = &cfg->outputs[o];
    double pts[EXACT_MAX_POINTS];
    double q[FUZZY_MAX_RULES][4];
    double sup_lo[FUZZY_MAX_RULES];
    double sup_hi[FUZZY_MAX_RULES];
    size_t np = 0;
    pts[np++] = v->min;
    pts[np++] = v->max;
    for (size_t i = 0; i < n_fired; i++) {
        corners(fired[i].mf, q[i]);
        sup_lo[i] = fired[i].negated ? v->min : dmax(q[i][0], v->min);
        sup_hi[i] = fired[i].negated ? v->max : dmin(q[i][3], v->max);
        /* In ascending order per set (the edge points lie on their edges), so that the sort below mostly
         * only merges neighbouring sets. */
        np = add_point(pts, np, q[i][0], v->min, v->max);
        /* The edges meet the strength s where mu = s (mu = 1 - s for a complement). */
        const double t = fired[i].negated ? 1.0 - fired[i].strength : fired[i].strength;
        const bool at_s = cfg->imp_method == FUZZY_IMP_MIN;
        if (at_s) {
            np = add_point(pts, np, q[i][0] + t * (q[i][1] - q[i][0]), v->min, v->max);
        }
        np = add_point(pts, np, q[i][1], v->min, v->max);
        np = add_point(pts, np, q[i][2], v->min, v->max);
        if (at_s) {
            np = add_point(pts, np, q[i][3] - t * (q[i][3] - q[i][2]), v->min, v->max);
        }
        np = add_point(pts, np, q[i][3], v->min, v->max);
    }
    insertion_sort(pts, np);
    for (size_t k = 0; k + 1 < np; k++) {
        const double a = pts[k];
        const double b = pts[k + 1];
        if (!(b > a)) {
            continue;
        }
        double ya[FUZZY_MAX_RULES];
        double yb[FUZZY_MAX_RULES];
        size_t nl = 0;
        for (size_t i = 0; i < n_fired; i++) {
            if (a < sup_lo[i] || b > sup_hi[i]) {
                continue; /* a support end is a breakpoint: the set is zero on all of [a, b] */
            }
            double la;
            double lb;
            mf_piece(q[i], a, b, &la, &lb);
            if (fired[i].negated) {
                la = 1.0 - la;
                lb = 1.0 - lb;
            }
            /* Where the edge meets the strength is a breakpoint, so min(s, line) is linear here too. */
            ya[nl] = implication(cfg, fired[i].strength, la);
            yb[nl] = implication(cfg, fired[i].strength, lb);
            nl++;
        }
        if (nl == 0) {
            continue;
        }
        if (cfg->agg_method == FUZZY_AGG_SUM || nl == 1) {
            double sa = 0.0;
            double sb = 0.0;
            for (size_t i = 0; i < nl; i++) {
                sa += ya[i];
                sb += yb[i];
            }
            exact_piece(acc, a, b, sa, sb);
            continue;
        }
        /* Max of nl lines: linear between the points where two of them cross. */
        double t[FUZZY_MAX_RULES * 2 + 2];
        size_t nt = 0;
        t[nt++] = 0.0;
        for (size_t i = 0; i < nl; i++) {
            for (size_t j = i + 1; j < nl && nt + 1 < sizeof t / sizeof t[0]; j++) {
                const double da = ya[i] - ya[j];
                const double db = yb[i] - yb[j];
                if ((da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0)) {
                    t[nt++] = da / (da - db);
                }
            }
        }
        t[nt++] = 1.0;
        insertion_sort(t, nt);
        double x0 = a;
        double y0 = 0.0;
        for (size_t i = 0; i < nl; i++) {
            y0 = dmax(y0, ya[i]);
        }
        for (size_t c = 1; c < nt; c++) {
            const double x1 = c + 1 == nt ? b : a + t[c] * (b - a);
            double y1 = 0.0;
            for (size_t i = 0; i < nl; i++) {
                y1 = dmax(y1, c + 1 == nt ? yb[i] : ya[i] + t[c] * (yb[i] - ya[i]));
            }
            if (x1 > x0) {
                exact_piece(acc, x0, x1, y0, y1);
            }
            x0 = x1;
            y0 = y1;
        }
    }
}

static double defuzzify_exact(const fuzzy_config_t *cfg, size_t o, const fired_t *fired, size_t n_fired,
                              int *empty)
{
    const fuzzy_variable_t *v = &cfg->outputs[o];
    exact_acc_t acc = {.half = -1.0};
    exact_walk(cfg, o, fired, n_fired, &acc);
    if (!(acc.area > 0.0)) {
        *empty = 1;
        return 0.5 * (v->min + v->max);
    }
    *empty = 0;
    if (cfg->defuzz_method == FUZZY_DEFUZZ_BISECTOR) {
        exact_acc_t second = {.half = 0.5 * acc.area};
        exact_walk(cfg, o, fired, n_fired, &second);
        return second.found ? second.x_half : v->max;
    }
    /* Rounding can put the ratio a hair outside the range; the centroid of a set on [min, max] is not. */
    return dmin(dmax(acc.moment / acc.area, v->min), v->max);
}

fuzzy_status_t fuzzy_evaluate(fuzzy_t *self, const double *inputs, size_t n_inputs, fuzzy_result_t *result)
{
    if (self == NULL || inputs == NULL || result == NULL) {
        return FUZZY_ERR_NULL;
    }
    const fuzzy_config_t *cfg = &self->cfg;
    if (n_inputs != cfg->num_inputs) {
        self->stats.bad_inputs++;
        return FUZZY_ERR_INPUT;
    }
    for (size_t i = 0; i < n_inputs; i++) {
        if (!isfinite(inputs[i])) {
            self->stats.bad_inputs++;
            return FUZZY_ERR_INPUT;
        }
    }
    *result = (fuzzy_result_t){0};
    /* Membership of each input in each of its MFs, once: the rules only index into it. */
    double mu_in[FUZZY_MAX_INPUTS][FUZZY_MAX_MFS];
    for (size_t i = 0; i < n_inputs; i++) {
        const fuzzy_variable_t *v = &cfg->inputs[i];
        double x = inputs[i];
        if (x < v->min || x > v->max) {
            x = dmin(dmax(x, v->min), v->max);
            result->clamped_mask |= 1u << i;
        }
        for (size_t m = 0; m < v->num_mfs; m++) {
            mu_in[i][m] = fuzzy_mf_eval(&v->mfs[m], x);
        }
    }

    /* The rules that can fire: an AND rule with an input outside its MF's support has strength 0 exactly
     * (min or product with 0), so only the others are computed, in rule order as before. */
    uint64_t can_fire[FUZZY_RULE_WORDS];
    for (size_t w = 0; w < FUZZY_RULE_WORDS; w++) {
        can_fire[w] = self->weighted_rules[w];
    }
    for (size_t i = 0; i < n_inputs; i++) {
        uint64_t allowed[FUZZY_RULE_WORDS];
        for (size_t w = 0; w < FUZZY_RULE_WORDS; w++) {
            allowed[w] = self->free_rules[i][w];
        }
        for (size_t m = 0; m < cfg->inputs[i].num_mfs; m++) {
            const double mu = mu_in[i][m];
            for (size_t w = 0; w < FUZZY_RULE_WORDS; w++) {
                allowed[w] |=
                    (mu > 0.0 ? self->rules_pos[i][m][w] : 0u) | (mu < 1.0 ? self->rules_neg[i][m][w] : 0u);
            }
        }
        for (size_t w = 0; w < FUZZY_RULE_WORDS; w++) {
            can_fire[w] &= allowed[w];
        }
    }
    double strength[FUZZY_MAX_RULES];
    size_t active[FUZZY_MAX_RULES];
    size_t n_active = 0;
    for (size_t w = 0; w < FUZZY_RULE_WORDS; w++) {
        for (uint64_t bits = can_fire[w]; bits != 0u; bits &= bits - 1u) {
            const size_t r = w * 64u + (size_t)__builtin_ctzll(bits);
            const fuzzy_rule_t *rule = &cfg->rules[r];
            const bool is_and = rule->connective == FUZZY_CONN_AND;
            double s = is_and ? 1.0 : 0.0;
            for (size_t i = 0; i < n_inputs; i++) {
                const int k = rule->antecedent[i];
                if (k == 0) {
                    continue;
                }
                const double m = mu_in[i][abs(k) - 1];
                const double mu = k > 0 ? m : 1.0 - m;
                if (is_and) {
                    s = cfg->and_method == FUZZY_AND_MIN ? dmin(s, mu) : s * mu;
                } else {
                    s = cfg->or_method == FUZZY_OR_MAX ? dmax(s, mu) : s + mu - s * mu;
                }
            }
            strength[r] = rule->weight * s;
            /* A subnormal strength (below DBL_MIN, 2.2e-308) counts as not firing: its contributions fall
             * below half an ulp of any sum a normal-strength set makes, but every operation on a subnormal
             * takes a microcode assist (about 100 cycles). A filtered input that decays geometrically to 0
             * (the fuzzy PID's CE in a settled run) gets there after a few hundred seconds and then made
             * the sampled mode several times slower. */
            if (strength[r] >= DBL_MIN) {
                active[n_active++] = r;
            }
        }
    }

    if (self->tabled) {
        defuzzify_tabled_all(self, strength, active, n_active, result);
    }
    for (size_t o = 0; o < cfg->num_outputs && !self->tabled; o++) {
        fired_t fired[FUZZY_MAX_RULES];
        const size_t n_fired = fired_sets(cfg, o, strength, active, n_active, fired);
        int empty = 0;
        if (cfg->defuzz_mode == FUZZY_DEFUZZ_MODE_EXACT) {
            result->outputs[o] = defuzzify_exact(cfg, o, fired, n_fired, &empty);
        } else {
            result->outputs[o] = defuzzify_sampled(cfg, o, fired, n_fired, &empty);
        }
        if (empty) {
            result->no_rule_mask |= 1u << o;
        }
    }

    self->stats.evaluations++;
    if (result->clamped_mask != 0) {
        self->stats.inputs_clamped++;
    }
    if (result->no_rule_mask != 0) {
        self->stats.no_rule_active++;
    }
    return FUZZY_OK;
}
