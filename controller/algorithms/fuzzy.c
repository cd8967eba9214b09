#include "fuzzy.h"

#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>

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
    return FUZZY_OK;
}

static double degree(const fuzzy_variable_t *v, int k, double x)
{
    const double mu = fuzzy_mf_eval(&v->mfs[abs(k) - 1], x);
    return k > 0 ? mu : 1.0 - mu;
}

/* One fired output set: implication of `strength` with MF mf (or its complement). */
typedef struct {
    const fuzzy_mf_t *mf;
    double strength;
    int negated;
} fired_t;

/* With max aggregation, rules sharing a consequent collapse into one fired set with the largest strength:
 * exact, because min and prod implications are monotone in the strength. The other aggregations keep one
 * fired set per rule, in rule order. Returns the number of fired sets. */
static size_t fired_sets(const fuzzy_config_t *cfg, size_t o, const double *strength, fired_t *out)
{
    const fuzzy_variable_t *v = &cfg->outputs[o];
    size_t n = 0;
    if (cfg->agg_method == FUZZY_AGG_MAX) {
        double pos[FUZZY_MAX_MFS] = {0};
        double neg[FUZZY_MAX_MFS] = {0};
        for (size_t r = 0; r < cfg->num_rules; r++) {
            const int k = cfg->rules[r].consequent[o];
            if (k > 0) {
                pos[k - 1] = dmax(pos[k - 1], strength[r]);
            } else if (k < 0) {
                neg[-k - 1] = dmax(neg[-k - 1], strength[r]);
            }
        }
        for (size_t m = 0; m < v->num_mfs; m++) {
            if (pos[m] > 0.0) {
                out[n++] = (fired_t){.mf = &v->mfs[m], .strength = pos[m], .negated = 0};
            }
            if (neg[m] > 0.0) {
                out[n++] = (fired_t){.mf = &v->mfs[m], .strength = neg[m], .negated = 1};
            }
        }
        return n;
    }
    for (size_t r = 0; r < cfg->num_rules; r++) {
        const int k = cfg->rules[r].consequent[o];
        if (k != 0 && strength[r] > 0.0) {
            out[n++] = (fired_t){.mf = &v->mfs[abs(k) - 1], .strength = strength[r], .negated = k < 0};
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
        const double imp =
            cfg->imp_method == FUZZY_IMP_MIN ? dmin(fired[i].strength, mu) : fired[i].strength * mu;
        switch (cfg->agg_method) {
        case FUZZY_AGG_MAX:
            acc = dmax(acc, imp);
            break;
        case FUZZY_AGG_SUM:
            acc += imp;
            break;
        case FUZZY_AGG_PROBOR:
            acc = acc + imp - acc * imp;
            break;
        }
    }
    return acc;
}

static double defuzzify(const fuzzy_config_t *cfg, size_t o, const fired_t *fired, size_t n_fired, int *empty)
{
    const fuzzy_variable_t *v = &cfg->outputs[o];
    const size_t n = cfg->resolution;
    const double dx = (v->max - v->min) / (double)(n - 1);
    double sum_mu = 0.0;
    double sum_xmu = 0.0;
    double mu_max = 0.0;
    for (size_t j = 0; j < n; j++) {
        const double x = v->min + (double)j * dx;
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
            const double x = v->min + (double)j * dx;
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
            const double x = v->min + (double)j * dx;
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
    double x[FUZZY_MAX_INPUTS];
    for (size_t i = 0; i < n_inputs; i++) {
        const fuzzy_variable_t *v = &cfg->inputs[i];
        x[i] = inputs[i];
        if (x[i] < v->min || x[i] > v->max) {
            x[i] = dmin(dmax(x[i], v->min), v->max);
            result->clamped_mask |= 1u << i;
        }
    }

    double strength[FUZZY_MAX_RULES];
    for (size_t r = 0; r < cfg->num_rules; r++) {
        const fuzzy_rule_t *rule = &cfg->rules[r];
        const bool is_and = rule->connective == FUZZY_CONN_AND;
        double s = is_and ? 1.0 : 0.0;
        for (size_t i = 0; i < n_inputs; i++) {
            const int k = rule->antecedent[i];
            if (k == 0) {
                continue;
            }
            const double mu = degree(&cfg->inputs[i], k, x[i]);
            if (is_and) {
                s = cfg->and_method == FUZZY_AND_MIN ? dmin(s, mu) : s * mu;
            } else {
                s = cfg->or_method == FUZZY_OR_MAX ? dmax(s, mu) : s + mu - s * mu;
            }
        }
        strength[r] = rule->weight * s;
    }

    for (size_t o = 0; o < cfg->num_outputs; o++) {
        fired_t fired[FUZZY_MAX_RULES];
        const size_t n_fired = fired_sets(cfg, o, strength, fired);
        int empty = 0;
        result->outputs[o] = defuzzify(cfg, o, fired, n_fired, &empty);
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
