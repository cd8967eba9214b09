/* Mamdani engine: MFs, operators, defuzzifiers, the paper's rule base at hand-checked points, symmetry, an
 * independent brute-force reference, the no-rule-active and clamping reports, validation. */
#include "test_util.h"

#include <stdlib.h>
#include <string.h>

#include "fuzzy.h"

static fuzzy_mf_t tri(const char *name, double a, double b, double c)
{
    fuzzy_mf_t m = {.kind = FUZZY_MF_TRIANGLE, .params = {a, b, c, 0.0}};
    snprintf(m.name, sizeof m.name, "%s", name);
    return m;
}

static void five_triangles(fuzzy_variable_t *v, const char *name, double lo, double hi,
                           const char *const *names)
{
    snprintf(v->name, sizeof v->name, "%s", name);
    v->min = lo;
    v->max = hi;
    v->num_mfs = 5;
    const double st = (hi - lo) / 4.0;
    for (size_t i = 0; i < 5; i++) {
        const double c = lo + (double)i * st;
        v->mfs[i] = tri(names[i], c - st, c, c + st);
    }
}

/* The paper's Table III (rules) on normalised universes: E, CE in [-1, 1], one output in [0, 1]. */
static void paper_config(fuzzy_config_t *cfg)
{
    static const char *const in_names[] = {"NB", "NS", "Z", "PS", "PB"};
    static const char *const out_names[] = {"S", "MS", "M", "MB", "B"};
    static const int table[5][5] = {
        {1, 1, 1, 2, 3}, {1, 1, 2, 3, 4}, {1, 2, 3, 4, 5}, {2, 3, 4, 5, 5}, {3, 4, 5, 5, 5},
    };
    memset(cfg, 0, sizeof *cfg);
    snprintf(cfg->name, sizeof cfg->name, "paper");
    cfg->resolution = FUZZY_DEFAULT_RESOLUTION;
    cfg->num_inputs = 2;
    cfg->num_outputs = 1;
    five_triangles(&cfg->inputs[0], "E", -1.0, 1.0, in_names);
    five_triangles(&cfg->inputs[1], "CE", -1.0, 1.0, in_names);
    five_triangles(&cfg->outputs[0], "K", 0.0, 1.0, out_names);
    for (int e = 0; e < 5; e++) {
        for (int ce = 0; ce < 5; ce++) {
            fuzzy_rule_t *r = &cfg->rules[cfg->num_rules++];
            r->antecedent[0] = e + 1;
            r->antecedent[1] = ce + 1;
            r->consequent[0] = table[e][ce];
            r->weight = 1.0;
            r->connective = FUZZY_CONN_AND;
        }
    }
}

static double eval1(fuzzy_t *f, double a, double b)
{
    const double x[2] = {a, b};
    fuzzy_result_t r;
    assert_int_equal(fuzzy_evaluate(f, x, 2, &r), FUZZY_OK);
    return r.outputs[0];
}

/* ---- an independent reference: straight from the definitions, no shortcuts ---- */
static double ref_mf(const fuzzy_mf_t *m, double x)
{
    const double *p = m->params;
    switch (m->kind) {
    case FUZZY_MF_TRIANGLE:
        return fmax(0.0, fmin(p[1] > p[0] ? (x - p[0]) / (p[1] - p[0]) : (x >= p[0] ? 1.0 : 0.0),
                              p[2] > p[1] ? (p[2] - x) / (p[2] - p[1]) : (x <= p[2] ? 1.0 : 0.0)));
    case FUZZY_MF_TRAPEZOID:
        return fmax(0.0, fmin(fmin(p[1] > p[0] ? (x - p[0]) / (p[1] - p[0]) : (x >= p[0] ? 1.0 : 0.0), 1.0),
                              p[3] > p[2] ? (p[3] - x) / (p[3] - p[2]) : (x <= p[3] ? 1.0 : 0.0)));
    case FUZZY_MF_GAUSSIAN:
        return exp(-(x - p[1]) * (x - p[1]) / (2.0 * p[0] * p[0]));
    }
    return 0.0;
}

static double ref_deg(const fuzzy_variable_t *v, int k, double x)
{
    const double mu = ref_mf(&v->mfs[abs(k) - 1], x);
    return k > 0 ? mu : 1.0 - mu;
}

/* Crisp output o; `points` samples (midpoint rule if midpoint, else MATLAB's grid with both ends). */
static double ref_eval(const fuzzy_config_t *c, const double *in, size_t o, size_t points, int midpoint)
{
    double s[FUZZY_MAX_RULES];
    for (size_t r = 0; r < c->num_rules; r++) {
        const fuzzy_rule_t *rule = &c->rules[r];
        double acc = rule->connective == FUZZY_CONN_AND ? 1.0 : 0.0;
        for (size_t i = 0; i < c->num_inputs; i++) {
            if (rule->antecedent[i] == 0) {
                continue;
            }
            const double x = fmin(fmax(in[i], c->inputs[i].min), c->inputs[i].max);
            const double mu = ref_deg(&c->inputs[i], rule->antecedent[i], x);
            if (rule->connective == FUZZY_CONN_AND) {
                acc = c->and_method == FUZZY_AND_MIN ? fmin(acc, mu) : acc * mu;
            } else {
                acc = c->or_method == FUZZY_OR_MAX ? fmax(acc, mu) : acc + mu - acc * mu;
            }
        }
        s[r] = acc * rule->weight;
    }
    const fuzzy_variable_t *v = &c->outputs[o];
    double num = 0.0;
    double den = 0.0;
    for (size_t j = 0; j < points; j++) {
        const double x = midpoint ? v->min + ((double)j + 0.5) * (v->max - v->min) / (double)points
                                  : v->min + (double)j * (v->max - v->min) / (double)(points - 1);
        double agg = 0.0;
        for (size_t r = 0; r < c->num_rules; r++) {
            const int k = c->rules[r].consequent[o];
            if (k == 0) {
                continue;
            }
            const double mu = ref_deg(v, k, x);
            const double imp = c->imp_method == FUZZY_IMP_MIN ? fmin(s[r], mu) : s[r] * mu;
            agg = c->agg_method == FUZZY_AGG_MAX   ? fmax(agg, imp)
                  : c->agg_method == FUZZY_AGG_SUM ? agg + imp
                                                   : agg + imp - agg * imp;
        }
        num += x * agg;
        den += agg;
    }
    return den > 0.0 ? num / den : 0.5 * (v->min + v->max);
}

static void test_membership_functions(void **state)
{
    (void)state;
    const fuzzy_mf_t t = tri("t", 0.0, 1.0, 3.0);
    assert_double_near(fuzzy_mf_eval(&t, -0.1), 0.0, 0.0);
    assert_double_near(fuzzy_mf_eval(&t, 0.0), 0.0, 0.0);
    assert_double_near(fuzzy_mf_eval(&t, 0.25), 0.25, 1e-15);
    assert_double_near(fuzzy_mf_eval(&t, 1.0), 1.0, 0.0);
    assert_double_near(fuzzy_mf_eval(&t, 2.5), 0.25, 1e-15);
    assert_double_near(fuzzy_mf_eval(&t, 3.5), 0.0, 0.0);
    const fuzzy_mf_t shoulder = tri("s", 0.0, 0.0, 1.0); /* left shoulder at the range edge */
    assert_double_near(fuzzy_mf_eval(&shoulder, 0.0), 1.0, 0.0);
    assert_double_near(fuzzy_mf_eval(&shoulder, 0.75), 0.25, 1e-15);
    const fuzzy_mf_t trap = {.kind = FUZZY_MF_TRAPEZOID, .params = {0.0, 1.0, 2.0, 4.0}};
    assert_double_near(fuzzy_mf_eval(&trap, 0.5), 0.5, 1e-15);
    assert_double_near(fuzzy_mf_eval(&trap, 1.5), 1.0, 0.0);
    assert_double_near(fuzzy_mf_eval(&trap, 3.0), 0.5, 1e-15);
    assert_double_near(fuzzy_mf_eval(&trap, 4.5), 0.0, 0.0);
    const fuzzy_mf_t g = {.kind = FUZZY_MF_GAUSSIAN, .params = {2.0, 1.0}}; /* MATLAB order [sigma c] */
    assert_double_near(fuzzy_mf_eval(&g, 1.0), 1.0, 0.0);
    assert_double_near(fuzzy_mf_eval(&g, 3.0), exp(-0.5), 1e-15);
    assert_int_equal(fuzzy_mf_num_params(FUZZY_MF_GAUSSIAN), 2);
    assert_int_equal(fuzzy_mf_num_params(FUZZY_MF_TRAPEZOID), 4);
}

static void test_paper_rule_base_hand_points(void **state)
{
    (void)state;
    static fuzzy_config_t cfg;
    static fuzzy_t f;
    paper_config(&cfg);
    assert_int_equal(fuzzy_init(&f, &cfg, NULL), FUZZY_OK);
    /* (Z, Z) only -> M [0.25 0.5 0.75], symmetric on the grid: 0.5. */
    assert_double_near(eval1(&f, 0.0, 0.0), 0.5, 1e-12);
    /* E = 0.25: Z and PS at 0.5 each, CE Z -> M and MB clipped at 0.5, symmetric about 0.625. */
    assert_double_near(eval1(&f, 0.25, 0.0), 0.625, 1e-12);
    /* (PB, PB) -> B [0.75 1 1.25] cut by the range: on the grid x = 0.75 + 0.01 k, mu = k/25, k = 0..25,
     * sum mu = 13, sum x mu = 0.75*13 + 0.01*221 = 11.96: centroid 11.96/13 = 0.92 (continuous: 0.9167). */
    assert_double_near(eval1(&f, 1.0, 1.0), 0.92, 1e-12);
    /* Table row NB, column PB -> M: (-1, 1) gives 0.5. */
    assert_double_near(eval1(&f, -1.0, 1.0), 0.5, 1e-12);
    /* (NB, NB) -> S [-0.25 0 0.25] cut at 0: mirror of (PB, PB). */
    assert_double_near(eval1(&f, -1.0, -1.0), 0.08, 1e-12);
    assert_int_equal(f.stats.evaluations, 5);
}

static void test_paper_rule_base_mirror_symmetry(void **state)
{
    (void)state;
    static fuzzy_config_t cfg;
    static fuzzy_t f;
    paper_config(&cfg);
    assert_int_equal(fuzzy_init(&f, &cfg, NULL), FUZZY_OK);
    /* The table maps (E, CE) -> (-E, -CE) onto S<->B, MS<->MB, M<->M; with output sets symmetric about
     * 0.5 the crisp output mirrors: K(-e, -ce) = 1 - K(e, ce). Also the table is symmetric in E <-> CE. */
    for (int i = -20; i <= 20; i++) {
        for (int j = -20; j <= 20; j++) {
            const double e = 0.05 * i;
            const double ce = 0.05 * j + 0.013 * (i % 3);
            const double k = eval1(&f, e, ce);
            assert_double_near(eval1(&f, -e, -ce), 1.0 - k, 1e-9);
            assert_double_near(eval1(&f, ce, e), k, 1e-12);
        }
    }
}

static void test_centroid_precision_against_integration(void **state)
{
    (void)state;
    static fuzzy_config_t cfg;
    static fuzzy_t coarse;
    static fuzzy_t fine;
    paper_config(&cfg);
    assert_int_equal(fuzzy_init(&coarse, &cfg, NULL), FUZZY_OK);
    cfg.resolution = 100001;
    assert_int_equal(fuzzy_init(&fine, &cfg, NULL), FUZZY_OK);
    double worst_coarse = 0.0;
    double worst_fine = 0.0;
    srand(7);
    for (int n = 0; n < 20; n++) {
        const double x[2] = {2.0 * rand() / RAND_MAX - 1.0, 2.0 * rand() / RAND_MAX - 1.0};
        /* Midpoint rule on 2*10^5 cells: error O(h^2) ~ 1e-11 for these piecewise-linear sets. */
        const double exact = ref_eval(&cfg, x, 0, 200000, 1);
        fuzzy_result_t r;
        assert_int_equal(fuzzy_evaluate(&fine, x, 2, &r), FUZZY_OK);
        /* MATLAB's grid weights both range ends fully: O(dx) where the set is non-zero at an end. */
        assert_double_near(r.outputs[0], exact, 2e-5);
        worst_fine = fmax(worst_fine, fabs(r.outputs[0] - exact));
        assert_int_equal(fuzzy_evaluate(&coarse, x, 2, &r), FUZZY_OK);
        worst_coarse = fmax(worst_coarse, fabs(r.outputs[0] - exact));
    }
    /* 101 points (MATLAB's grid): the documented quadrature error, here below 1 % of the output range. */
    print_message(
        "centroid vs exact integral (output range 1): 101 points worst |diff| %.3g, 100001 points %.3g\n",
        worst_coarse, worst_fine);
    assert_true(worst_coarse < 0.01);
}

/* Two inputs in [0, 1]: A = 1 - x, B = x; output LOW [0 0.25 0.5], HIGH [0.5 0.75 1].
 * Rule 1: x1 is A AND x2 is B -> LOW.  Rule 2: x1 is B OR x2 is A -> HIGH (OR connective). */
static void operator_config(fuzzy_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->resolution = FUZZY_DEFAULT_RESOLUTION;
    c->num_inputs = 2;
    c->num_outputs = 1;
    c->num_rules = 2;
    for (size_t i = 0; i < 2; i++) {
        c->inputs[i] = (fuzzy_variable_t){.min = 0.0, .max = 1.0, .num_mfs = 2};
        c->inputs[i].mfs[0] = tri("A", 0.0, 0.0, 1.0);
        c->inputs[i].mfs[1] = tri("B", 0.0, 1.0, 1.0);
    }
    c->outputs[0] = (fuzzy_variable_t){.min = 0.0, .max = 1.0, .num_mfs = 2};
    c->outputs[0].mfs[0] = tri("LOW", 0.0, 0.25, 0.5);
    c->outputs[0].mfs[1] = tri("HIGH", 0.5, 0.75, 1.0);
    c->rules[0] = (fuzzy_rule_t){.antecedent = {1, 2}, .consequent = {1}, .weight = 1.0};
    c->rules[1] =
        (fuzzy_rule_t){.antecedent = {2, 1}, .consequent = {2}, .weight = 1.0, .connective = FUZZY_CONN_OR};
}

static double eval_cfg(const fuzzy_config_t *c, double a, double b)
{
    static fuzzy_t f;
    assert_int_equal(fuzzy_init(&f, c, NULL), FUZZY_OK);
    return eval1(&f, a, b);
}

static void test_operators_hand_values(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    operator_config(&c);
    /* x1 = 0.4, x2 = 0.3: A(x1) = 0.6, B(x2) = 0.3, B(x1) = 0.4, A(x2) = 0.7. With prod implication and
     * disjoint equal-shaped sets the centroid is (s1 0.25 + s2 0.75)/(s1 + s2). */
    c.imp_method = FUZZY_IMP_PROD;
    c.agg_method = FUZZY_AGG_SUM;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), (0.3 * 0.25 + 0.7 * 0.75) / 1.0, 1e-12); /* min, max */
    c.and_method = FUZZY_AND_PROD;
    c.or_method = FUZZY_OR_PROBOR;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), (0.18 * 0.25 + 0.82 * 0.75) / 1.0, 1e-12); /* prod, probor */
    c.and_method = FUZZY_AND_MIN;
    c.or_method = FUZZY_OR_MAX;
    c.rules[1].weight = 0.5;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), (0.3 * 0.25 + 0.35 * 0.75) / 0.65, 1e-12); /* weight */
    c.rules[1].weight = 1.0;
    /* NOT B is A: rule 1 written with NOT gives the same value. */
    c.rules[0].antecedent[0] = -2;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), 0.6, 1e-12);
    c.rules[0].antecedent[0] = 1;
    /* Max and probor aggregation equal sum here (the sets do not overlap). */
    c.agg_method = FUZZY_AGG_MAX;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), 0.6, 1e-12);
    c.agg_method = FUZZY_AGG_PROBOR;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), 0.6, 1e-12);
    /* Same consequent twice: sum doubles the set, max keeps it, probor gives 1-(1-a)(1-b). Rule 3:
     * x2 is B -> LOW with 0.3, same strength as rule 1: sum -> LOW weight 0.6, max -> 0.3, probor -> 0.51. */
    c.rules[2] = (fuzzy_rule_t){.antecedent = {0, 2}, .consequent = {1}, .weight = 1.0};
    c.num_rules = 3;
    c.agg_method = FUZZY_AGG_SUM;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), (0.6 * 0.25 + 0.7 * 0.75) / 1.3, 1e-12);
    c.agg_method = FUZZY_AGG_MAX;
    assert_double_near(eval_cfg(&c, 0.4, 0.3), (0.3 * 0.25 + 0.7 * 0.75) / 1.0, 1e-12);
    /* probor of two scaled copies 0.3 T: 0.6 T - 0.09 T^2, not a scaled T: checked against the reference. */
    c.agg_method = FUZZY_AGG_PROBOR;
    const double x[2] = {0.4, 0.3};
    assert_double_near(eval_cfg(&c, 0.4, 0.3), ref_eval(&c, x, 0, 101, 0), 1e-12);
}

static void test_all_method_combinations_match_reference(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    paper_config(&c);
    /* Add NOT, OR, weights, an unused output entry, a trapezoid and a Gaussian. */
    c.inputs[0].mfs[2] = (fuzzy_mf_t){.kind = FUZZY_MF_GAUSSIAN, .params = {0.3, 0.0}};
    c.inputs[1].mfs[4] = (fuzzy_mf_t){.kind = FUZZY_MF_TRAPEZOID, .params = {0.3, 0.8, 1.0, 1.5}};
    c.num_outputs = 2;
    c.outputs[1] = c.outputs[0];
    c.outputs[1].mfs[1] = (fuzzy_mf_t){.kind = FUZZY_MF_GAUSSIAN, .params = {0.1, 0.3}};
    for (size_t r = 0; r < c.num_rules; r++) {
        c.rules[r].consequent[1] = (int)(r % 6) - 1 == 4 ? -5 : (int)(r % 6); /* 0..5, one NOT */
        c.rules[r].weight = 0.5 + 0.5 * (double)(r % 3) / 2.0;
        c.rules[r].connective = r % 4 == 0 ? FUZZY_CONN_OR : FUZZY_CONN_AND;
    }
    c.rules[3].antecedent[1] = -2;
    c.rules[7].antecedent[0] = 0;
    srand(11);
    for (int and_m = 0; and_m < 2; and_m++) {
        for (int or_m = 0; or_m < 2; or_m++) {
            for (int imp = 0; imp < 2; imp++) {
                for (int agg = 0; agg < 3; agg++) {
                    c.and_method = (fuzzy_and_t)and_m;
                    c.or_method = (fuzzy_or_t)or_m;
                    c.imp_method = (fuzzy_imp_t)imp;
                    c.agg_method = (fuzzy_agg_t)agg;
                    static fuzzy_t f;
                    assert_int_equal(fuzzy_init(&f, &c, NULL), FUZZY_OK);
                    for (int n = 0; n < 30; n++) {
                        const double x[2] = {2.4 * rand() / RAND_MAX - 1.2, 2.4 * rand() / RAND_MAX - 1.2};
                        fuzzy_result_t r;
                        assert_int_equal(fuzzy_evaluate(&f, x, 2, &r), FUZZY_OK);
                        for (size_t o = 0; o < 2; o++) {
                            assert_double_near(r.outputs[o], ref_eval(&c, x, o, 101, 0), 1e-12);
                        }
                    }
                }
            }
        }
    }
}

static void test_defuzzifiers(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    operator_config(&c);
    c.num_rules = 1; /* only rule 1 -> LOW clipped (min implication) */
    /* x1 = 0.5, x2 = 0.5: strength 0.5; LOW clipped at 0.5 is a plateau on 0.125..0.375: grid points
     * 0.13..0.37 are at the maximum. */
    c.defuzz_method = FUZZY_DEFUZZ_SOM;
    assert_double_near(eval_cfg(&c, 0.5, 0.5), 0.13, 1e-12);
    c.defuzz_method = FUZZY_DEFUZZ_LOM;
    assert_double_near(eval_cfg(&c, 0.5, 0.5), 0.37, 1e-12);
    c.defuzz_method = FUZZY_DEFUZZ_MOM;
    assert_double_near(eval_cfg(&c, 0.5, 0.5), 0.25, 1e-12);
    c.defuzz_method = FUZZY_DEFUZZ_BISECTOR; /* symmetric set: the centre point closes the first half */
    assert_double_near(eval_cfg(&c, 0.5, 0.5), 0.25, 1e-12);
    /* x1 = x2 = 1: rule 1 = min(0, 1) = 0, rule 2 = max(1, 0) = 1: HIGH unclipped, single peak. */
    c.num_rules = 2;
    c.defuzz_method = FUZZY_DEFUZZ_MOM;
    assert_double_near(eval_cfg(&c, 1.0, 1.0), 0.75, 1e-12);
    c.defuzz_method = FUZZY_DEFUZZ_BISECTOR;
    assert_double_near(eval_cfg(&c, 1.0, 1.0), 0.75, 1e-12);
}

static void test_no_rule_active_and_clamping(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    operator_config(&c);
    c.num_inputs = 1;
    c.inputs[0].num_mfs = 1;
    c.inputs[0].mfs[0] = tri("low", 0.0, 0.2, 0.4);
    c.num_rules = 1;
    c.rules[0] = (fuzzy_rule_t){.antecedent = {1}, .consequent = {2}, .weight = 1.0};
    static fuzzy_t f;
    assert_int_equal(fuzzy_init(&f, &c, NULL), FUZZY_OK);
    fuzzy_result_t r;
    double x = 0.8; /* no MF covers it */
    assert_int_equal(fuzzy_evaluate(&f, &x, 1, &r), FUZZY_OK);
    assert_double_near(r.outputs[0], 0.5, 0.0); /* mid-range, as MATLAB */
    assert_int_equal(r.no_rule_mask, 1u);
    assert_int_equal(r.clamped_mask, 0u);
    assert_int_equal(fuzzy_stats(&f)->no_rule_active, 1);
    x = 0.2;
    assert_int_equal(fuzzy_evaluate(&f, &x, 1, &r), FUZZY_OK);
    assert_int_equal(r.no_rule_mask, 0u);
    assert_double_near(r.outputs[0], 0.75, 1e-12);
    x = -3.0; /* clamped to 0: mu = 0 there as well */
    assert_int_equal(fuzzy_evaluate(&f, &x, 1, &r), FUZZY_OK);
    assert_int_equal(r.clamped_mask, 1u);
    assert_int_equal(r.no_rule_mask, 1u);
    assert_int_equal(fuzzy_stats(&f)->inputs_clamped, 1);
    assert_int_equal(fuzzy_stats(&f)->no_rule_active, 2);
    /* Clamping equals evaluating at the edge. */
    static fuzzy_config_t p;
    static fuzzy_t pf;
    paper_config(&p);
    assert_int_equal(fuzzy_init(&pf, &p, NULL), FUZZY_OK);
    assert_double_near(eval1(&pf, 7.0, -0.3), eval1(&pf, 1.0, -0.3), 0.0);
    /* Bad inputs. */
    x = (double)NAN;
    assert_int_equal(fuzzy_evaluate(&f, &x, 1, &r), FUZZY_ERR_INPUT);
    assert_int_equal(fuzzy_evaluate(&f, &x, 2, &r), FUZZY_ERR_INPUT);
    assert_int_equal(fuzzy_stats(&f)->bad_inputs, 2);
    assert_int_equal(fuzzy_evaluate(&f, NULL, 1, &r), FUZZY_ERR_NULL);
}

static void expect_invalid(const fuzzy_config_t *c, fuzzy_status_t want, const char *needle)
{
    tank_error_t err;
    static fuzzy_t f;
    assert_int_equal(fuzzy_init(&f, c, &err), want);
    if (strstr(err.message, needle) == NULL) {
        fail_msg("message '%s' lacks '%s'", err.message, needle);
    }
}

static void test_validation(void **state)
{
    (void)state;
    static fuzzy_config_t good;
    static fuzzy_config_t c;
    paper_config(&good);
    c = good;
    c.num_inputs = 9;
    expect_invalid(&c, FUZZY_ERR_COUNT, "inputs");
    c = good;
    c.num_rules = 0;
    expect_invalid(&c, FUZZY_ERR_COUNT, "rules");
    c = good;
    c.resolution = 2;
    expect_invalid(&c, FUZZY_ERR_RESOLUTION, "resolution");
    c = good;
    c.agg_method = (fuzzy_agg_t)7;
    expect_invalid(&c, FUZZY_ERR_METHOD, "method");
    c = good;
    c.outputs[0].max = c.outputs[0].min;
    expect_invalid(&c, FUZZY_ERR_RANGE, "output 1");
    c = good;
    c.inputs[1].mfs[2].params[1] = 5.0; /* b > c */
    expect_invalid(&c, FUZZY_ERR_MF, "input 2 MF 3");
    c = good;
    c.inputs[0].mfs[0] = (fuzzy_mf_t){.kind = FUZZY_MF_GAUSSIAN, .params = {0.0, 1.0}};
    expect_invalid(&c, FUZZY_ERR_MF, "input 1 MF 1");
    c = good;
    c.rules[4].antecedent[1] = 6;
    expect_invalid(&c, FUZZY_ERR_RULE, "rule 5");
    c = good;
    c.rules[2].antecedent[0] = 0;
    c.rules[2].antecedent[1] = 0;
    expect_invalid(&c, FUZZY_ERR_RULE, "no antecedent");
    c = good;
    c.rules[0].consequent[0] = -6;
    expect_invalid(&c, FUZZY_ERR_RULE, "output 1");
    c = good;
    c.rules[0].weight = 1.5;
    expect_invalid(&c, FUZZY_ERR_RULE, "weight");
    c = good;
    c.inputs[0].num_mfs = 17;
    expect_invalid(&c, FUZZY_ERR_COUNT, "MFs");
    /* Configurations that used to pass (issue 11, defect 6). */
    c = good;
    c.outputs[0].min = -1.7e308; /* the width overflows to inf: every output was NaN */
    c.outputs[0].max = 1.7e308;
    expect_invalid(&c, FUZZY_ERR_RANGE,
                   "output 1: range [-1.7e+308 1.7e+308]; allowed: min < max, both within +-1e+12");
    c = good;
    c.inputs[0].mfs[2].params[0] = -1e300;
    expect_invalid(&c, FUZZY_ERR_MF, "input 1 MF 3: bad parameters");
    c = good;
    c.inputs[0].mfs[2] = tri("Z", 0.5, 0.5, 0.5); /* zero width */
    expect_invalid(&c, FUZZY_ERR_MF, "input 1 MF 3: bad parameters");
    c = good;
    c.outputs[0].mfs[4] = tri("B", 1.0, 1.5, 2.0); /* wholly above the range [0 1] */
    expect_invalid(&c, FUZZY_ERR_MF, "output 1 MF 5: zero everywhere in the range [0 1]");
    c = good;
    c.outputs[0].mfs[0] = (fuzzy_mf_t){.kind = FUZZY_MF_GAUSSIAN, .params = {0.1, -0.31}};
    expect_invalid(&c, FUZZY_ERR_MF, "output 1 MF 1: zero everywhere");
    c.outputs[0].mfs[0].params[1] = -0.29; /* within 3 sigma of the range */
    expect_invalid(&c, FUZZY_OK, "");
    c = good;
    for (size_t r = 0; r < c.num_rules; r++) {
        c.rules[r].weight = 0.0;
    }
    expect_invalid(&c, FUZZY_ERR_RULE, "output 1: no rule of weight > 0 sets it");
    c = good;
    c.rules[7] = c.rules[2];
    c.rules[7].consequent[0] = 5;
    expect_invalid(&c, FUZZY_ERR_RULE, "rule 8: same antecedent as rule 3");
    c.rules[7].connective = FUZZY_CONN_OR; /* two inputs: AND and OR are different antecedents */
    expect_invalid(&c, FUZZY_OK, "");
    assert_int_equal(fuzzy_validate(NULL, NULL), FUZZY_ERR_NULL);
    /* The message names the item as the .fis file counts it, with what is allowed. */
    tank_error_t err;
    c = good;
    c.rules[0].consequent[0] = -6;
    assert_int_equal(fuzzy_validate(&c, &err), FUZZY_ERR_RULE);
    assert_string_equal(err.message, "rule 1: output 1 uses MF -6, allowed -5..5");
    assert_int_equal(fuzzy_validate(&good, &err), FUZZY_OK);
    assert_string_equal(err.message, "");
    assert_non_null(strstr(fuzzy_strerror(FUZZY_ERR_RULE), "rule"));
}

/* ---- exact mode ---- */

/* One input whose only MF is 1 everywhere, one rule of weight `s` firing `mf` (negated if neg): the
 * aggregated set is exactly imp(s, mf) on [lo, hi]. */
static void one_set_config(fuzzy_config_t *c, double lo, double hi, fuzzy_mf_t mf, double s, int neg)
{
    memset(c, 0, sizeof *c);
    c->resolution = FUZZY_DEFAULT_RESOLUTION;
    c->defuzz_mode = FUZZY_DEFUZZ_MODE_EXACT;
    c->num_inputs = 1;
    c->num_outputs = 1;
    c->num_rules = 1;
    c->inputs[0] = (fuzzy_variable_t){.name = "x", .min = 0.0, .max = 1.0, .num_mfs = 1};
    c->inputs[0].mfs[0] = (fuzzy_mf_t){.name = "all", .kind = FUZZY_MF_TRAPEZOID, .params = {-1, -1, 2, 2}};
    c->outputs[0] = (fuzzy_variable_t){.name = "y", .min = lo, .max = hi, .num_mfs = 1};
    c->outputs[0].mfs[0] = mf;
    c->rules[0] = (fuzzy_rule_t){
        .antecedent = {1}, .consequent = {neg ? -1 : 1}, .weight = s, .connective = FUZZY_CONN_AND};
}

static double exact1(const fuzzy_config_t *c)
{
    static fuzzy_t f;
    tank_error_t e;
    const fuzzy_status_t st = fuzzy_init(&f, c, &e);
    if (st != FUZZY_OK) {
        print_message("%s\n", e.message);
    }
    assert_int_equal(st, FUZZY_OK);
    const double x = 0.5;
    fuzzy_result_t r;
    assert_int_equal(fuzzy_evaluate(&f, &x, 1, &r), FUZZY_OK);
    return r.outputs[0];
}

static void test_exact_hand_computed(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    const fuzzy_mf_t trap = {.kind = FUZZY_MF_TRAPEZOID, .params = {0, 1, 2, 4}};
    /* int mu = 1/2 + 1 + 1 = 5/2, int x mu = 1/3 + 3/2 + 8/3 = 9/2: centroid 9/5. */
    one_set_config(&c, 0.0, 4.0, trap, 1.0, 0);
    assert_double_near(exact1(&c), 1.8, 1e-14);
    /* Left shoulder [0 0 1] (a jump at 0): the triangle's centroid 1/3; a product scales but keeps it. */
    one_set_config(&c, 0.0, 1.0, tri("t", 0.0, 0.0, 1.0), 1.0, 0);
    assert_double_near(exact1(&c), 1.0 / 3.0, 1e-15);
    c.imp_method = FUZZY_IMP_PROD;
    c.rules[0].weight = 0.3;
    assert_double_near(exact1(&c), 1.0 / 3.0, 1e-15);
    /* Clipped at 1/2: int mu = 1/4 + 1/8 = 3/8, int x mu = 1/16 + 1/12 = 7/48: centroid 7/18. */
    one_set_config(&c, 0.0, 1.0, tri("t", 0.0, 0.0, 1.0), 0.5, 0);
    assert_double_near(exact1(&c), 7.0 / 18.0, 1e-15);
    /* An MF reaching past the range: only [min, max] counts ([-1 0 1] on [0, 1] is [0 0 1] there). */
    one_set_config(&c, 0.0, 1.0, tri("t", -1.0, 0.0, 1.0), 1.0, 0);
    assert_double_near(exact1(&c), 1.0 / 3.0, 1e-15);
    /* NOT [0 0 1] is x on [0, 1]: centroid 2/3. */
    one_set_config(&c, 0.0, 1.0, tri("t", 0.0, 0.0, 1.0), 1.0, 1);
    assert_double_near(exact1(&c), 2.0 / 3.0, 1e-15);
    /* Bisector of [0 0 1]: b - b^2/2 = 1/4, b = 1 - sqrt(1/2). */
    one_set_config(&c, 0.0, 1.0, tri("t", 0.0, 0.0, 1.0), 1.0, 0);
    c.defuzz_method = FUZZY_DEFUZZ_BISECTOR;
    assert_double_near(exact1(&c), 1.0 - sqrt(0.5), 1e-15);
    /* Two sets crossing under max: [0 1 2] at 1 and [1 2 3] at 1/2 on [0, 3]. By hand: the first
     * alone up to 1.5 (where 2 - x = 1/2), then 1/2 up to 2.5, then 3 - x. int mu = 1/2 + (1/2)(1 + 1/2)/2
     * + 1/2 + 1/8 = 1.5; int x mu = 1/3 + int_1^1.5 x (2 - x) + 1/2 (2.5^2 - 1.5^2)/2 + int_2.5^3 x (3 - x).
     */
    memset(&c, 0, sizeof c);
    one_set_config(&c, 0.0, 3.0, tri("a", 0.0, 1.0, 2.0), 1.0, 0);
    c.outputs[0].num_mfs = 2;
    c.outputs[0].mfs[1] = tri("b", 1.0, 2.0, 3.0);
    c.num_rules = 2;
    /* A second input MF, also 1 everywhere: one rule per antecedent is the rule of a .fis. */
    c.inputs[0].num_mfs = 2;
    c.inputs[0].mfs[1] = (fuzzy_mf_t){.name = "all2", .kind = FUZZY_MF_TRAPEZOID, .params = {-1, -1, 2, 2}};
    c.rules[1] =
        (fuzzy_rule_t){.antecedent = {2}, .consequent = {2}, .weight = 0.5, .connective = FUZZY_CONN_AND};
    const double area = 0.5 + 0.5 * (1.0 + 0.5) * 0.5 + 0.5 + 0.125;
    const double m2 = (1.5 * 1.5 - 1.5 * 1.5 * 1.5 / 3.0) - (1.0 - 1.0 / 3.0);
    const double m4 = (1.5 * 9.0 - 9.0) - (1.5 * 6.25 - 2.5 * 6.25 / 3.0);
    const double moment = 1.0 / 3.0 + m2 + 0.25 * (6.25 - 2.25) + m4;
    assert_double_near(exact1(&c), moment / area, 1e-14);
}

static void test_exact_against_fine_integration(void **state)
{
    (void)state;
    static fuzzy_config_t cfg;
    static fuzzy_t f;
    paper_config(&cfg);
    cfg.defuzz_mode = FUZZY_DEFUZZ_MODE_EXACT;
    assert_int_equal(fuzzy_init(&f, &cfg, NULL), FUZZY_OK);
    srand(11);
    double worst = 0.0;
    for (int n = 0; n < 10; n++) {
        const double x[2] = {2.0 * rand() / RAND_MAX - 1.0, 2.0 * rand() / RAND_MAX - 1.0};
        /* Midpoint rule on 2*10^5 cells of a continuous polygon: error about h^2 = 2.5e-11. */
        const double ref = ref_eval(&cfg, x, 0, 200000, 1);
        fuzzy_result_t r;
        assert_int_equal(fuzzy_evaluate(&f, x, 2, &r), FUZZY_OK);
        worst = fmax(worst, fabs(r.outputs[0] - ref));
    }
    print_message("exact centroid vs midpoint integration (range 1): worst |diff| %.3g\n", worst);
    assert_true(worst < 1e-9);
}

static void test_exact_refuses_curved_sets(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    tank_error_t err;
    one_set_config(&c, 0.0, 1.0, (fuzzy_mf_t){.kind = FUZZY_MF_GAUSSIAN, .params = {0.2, 0.5}}, 1.0, 0);
    assert_int_equal(fuzzy_validate(&c, &err), FUZZY_ERR_EXACT);
    assert_non_null(strstr(err.message, "gaussmf"));
    one_set_config(&c, 0.0, 1.0, tri("t", 0.0, 0.5, 1.0), 1.0, 0);
    c.agg_method = FUZZY_AGG_PROBOR;
    assert_int_equal(fuzzy_validate(&c, &err), FUZZY_ERR_EXACT);
    assert_non_null(strstr(err.message, "probor"));
    c.agg_method = FUZZY_AGG_MAX;
    c.defuzz_method = FUZZY_DEFUZZ_MOM;
    assert_int_equal(fuzzy_validate(&c, &err), FUZZY_ERR_EXACT);
    c.defuzz_method = FUZZY_DEFUZZ_CENTROID;
    c.defuzz_mode = (fuzzy_defuzz_mode_t)7;
    assert_int_equal(fuzzy_validate(&c, &err), FUZZY_ERR_EXACT);
}

/* The precomputed tables must give the plain quadrature bit for bit: the same system with and without
 * tables (extra outputs push the second past FUZZY_TABLE_CAPACITY), every method, negated consequents. */
static void test_tables_bit_identical_to_plain_sampling(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    static fuzzy_t small;
    static fuzzy_t big;
    paper_config(&c);
    c.resolution = 1601; /* 5 x 1601 fits the tables; 3 outputs of 5 MFs do not */
    for (size_t r = 0; r < c.num_rules; r += 4) {
        c.rules[r].consequent[0] = -c.rules[r].consequent[0];
        c.rules[r].weight = 0.7;
    }
    for (int imp = 0; imp < 2; imp++) {
        for (int agg = 0; agg < 3; agg++) {
            for (int dm = 0; dm < 5; dm++) {
                c.imp_method = (fuzzy_imp_t)imp;
                c.agg_method = (fuzzy_agg_t)agg;
                c.defuzz_method = (fuzzy_defuzz_t)dm;
                c.num_outputs = 1;
                assert_int_equal(fuzzy_init(&small, &c, NULL), FUZZY_OK);
                assert_int_equal(small.tabled, 1);
                static fuzzy_config_t c3;
                c3 = c;
                c3.num_outputs = 3;
                c3.outputs[1] = c.outputs[0];
                c3.outputs[2] = c.outputs[0];
                for (size_t r = 0; r < c3.num_rules; r++) { /* every output must be set by a rule */
                    c3.rules[r].consequent[1] = c3.rules[r].consequent[0];
                    c3.rules[r].consequent[2] = c3.rules[r].consequent[0];
                }
                assert_int_equal(fuzzy_init(&big, &c3, NULL), FUZZY_OK);
                assert_int_equal(big.tabled, 0);
                srand(3);
                for (int n = 0; n < 200; n++) {
                    const double x[2] = {2.4 * rand() / RAND_MAX - 1.2, 2.4 * rand() / RAND_MAX - 1.2};
                    fuzzy_result_t a;
                    fuzzy_result_t b;
                    assert_int_equal(fuzzy_evaluate(&small, x, 2, &a), FUZZY_OK);
                    assert_int_equal(fuzzy_evaluate(&big, x, 2, &b), FUZZY_OK);
                    assert_memory_equal(&a.outputs[0], &b.outputs[0], sizeof(double));
                    assert_int_equal(a.no_rule_mask & 1u, b.no_rule_mask & 1u);
                }
            }
        }
    }
}

/* The max-min aggregation of the tables takes each fired set only where its support is (segments between
 * the supports' ends): bit for bit the plain quadrature, for the paper's system (max-min, no negation) at
 * even and odd resolutions, on inputs near the set point (neighbouring sets fire) and across the ranges. */
static void test_tabled_max_min_segments_bit_identical(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    static fuzzy_config_t c3;
    static fuzzy_t small;
    static fuzzy_t big;
    static const size_t RES[] = {101, 100, 7, 1601};
    for (size_t ri = 0; ri < sizeof RES / sizeof RES[0]; ri++) {
        for (int dm = 0; dm < 5; dm++) {
            paper_config(&c);
            c.resolution = RES[ri];
            c.defuzz_method = (fuzzy_defuzz_t)dm;
            c.num_outputs = 1;
            assert_int_equal(fuzzy_init(&small, &c, NULL), FUZZY_OK);
            assert_int_equal(small.tabled, 1);
            c3 = c;
            c3.num_outputs = 3;
            c3.outputs[1] = c.outputs[0];
            c3.outputs[2] = c.outputs[0];
            for (size_t r = 0; r < c3.num_rules; r++) {
                c3.rules[r].consequent[1] = c3.rules[r].consequent[0];
                c3.rules[r].consequent[2] = c3.rules[r].consequent[0];
            }
            if (RES[ri] < 1601) {
                c3.resolution =
                    1601; /* the tables are per system: make the twin untabled, then sample alike */
                assert_int_equal(fuzzy_init(&big, &c3, NULL), FUZZY_OK);
                assert_int_equal(big.tabled, 0);
                big.cfg.resolution = RES[ri];
            } else {
                assert_int_equal(fuzzy_init(&big, &c3, NULL), FUZZY_OK);
                assert_int_equal(big.tabled, 0);
            }
            srand(5);
            for (int n = 0; n < 2000; n++) {
                const double scale = n % 2 ? 0.1 : 1.2;
                const double x[2] = {2.0 * scale * rand() / RAND_MAX - scale,
                                     2.0 * scale * rand() / RAND_MAX - scale};
                fuzzy_result_t a;
                fuzzy_result_t b;
                assert_int_equal(fuzzy_evaluate(&small, x, 2, &a), FUZZY_OK);
                assert_int_equal(fuzzy_evaluate(&big, x, 2, &b), FUZZY_OK);
                if (memcmp(&a.outputs[0], &b.outputs[0], sizeof(double)) != 0) {
                    fail_msg("resolution %zu method %d at (%.17g, %.17g): tabled %.17g, plain %.17g", RES[ri],
                             dm, x[0], x[1], a.outputs[0], b.outputs[0]);
                }
                assert_int_equal(a.no_rule_mask & 1u, b.no_rule_mask & 1u);
            }
        }
    }
}

/* A subnormal input membership (the fuzzy PID's filtered CE decays geometrically to 0 in a settled run)
 * must not put subnormals into the sampled mode's aggregated sets, where each operation takes a microcode
 * assist: seen as half the CPU time of a one-hour SIL run. The crisp output is the one of CE = 0. */
static void test_subnormal_input_fires_no_rule(void **state)
{
    (void)state;
    static fuzzy_config_t c;
    static fuzzy_t f;
    paper_config(&c);
    assert_int_equal(fuzzy_init(&f, &c, NULL), FUZZY_OK);
    assert_int_equal(f.tabled, 1);
    const double zero[2] = {0.0, 0.0};
    fuzzy_result_t r0;
    assert_int_equal(fuzzy_evaluate(&f, zero, 2, &r0), FUZZY_OK);
    static const double TINY[] = {4e-310, -4e-310, 1e-320, 2.2e-308};
    for (size_t t = 0; t < sizeof TINY / sizeof TINY[0]; t++) {
        for (int which = 0; which < 2; which++) {
            double x[2] = {0.0, 0.0};
            x[which] = TINY[t];
            fuzzy_result_t r;
            memset(f.agg, 0, sizeof f.agg);
            assert_int_equal(fuzzy_evaluate(&f, x, 2, &r), FUZZY_OK);
            for (size_t j = 0; j < FUZZY_TABLE_CAPACITY; j++) {
                if (fpclassify(f.agg[j]) == FP_SUBNORMAL) {
                    fail_msg("input %d = %g: aggregated sample %zu is subnormal (%g)", which + 1, TINY[t], j,
                             f.agg[j]);
                }
            }
            assert_memory_equal(r.outputs, r0.outputs, sizeof r.outputs);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_membership_functions),
        cmocka_unit_test(test_paper_rule_base_hand_points),
        cmocka_unit_test(test_paper_rule_base_mirror_symmetry),
        cmocka_unit_test(test_centroid_precision_against_integration),
        cmocka_unit_test(test_operators_hand_values),
        cmocka_unit_test(test_all_method_combinations_match_reference),
        cmocka_unit_test(test_defuzzifiers),
        cmocka_unit_test(test_no_rule_active_and_clamping),
        cmocka_unit_test(test_validation),
        cmocka_unit_test(test_exact_hand_computed),
        cmocka_unit_test(test_exact_against_fine_integration),
        cmocka_unit_test(test_exact_refuses_curved_sets),
        cmocka_unit_test(test_tables_bit_identical_to_plain_sampling),
        cmocka_unit_test(test_tabled_max_min_segments_bit_identical),
        cmocka_unit_test(test_subnormal_input_fires_no_rule),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
