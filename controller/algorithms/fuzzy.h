/*
 * fuzzy: a general Mamdani fuzzy inference engine with fixed capacity (no allocation, no I/O, no globals).
 *
 * Semantics follow MATLAB's Fuzzy Logic Toolbox for the subset it implements, so a .fis file (see fis.h)
 * gives the same numbers here as in MATLAB:
 *   - membership functions: trimf [a b c], trapmf [a b c d], gaussmf [sigma c] (MATLAB parameter order);
 *   - rule antecedent k > 0 uses MF k of that input, k < 0 uses NOT MF |k| (1 - mu), 0 = input not used;
 *     consequent k > 0 / k < 0 / 0 likewise (NOT = complement of the output set; 0 = rule does not touch
 *     that output); per-rule weight in [0, 1] multiplies the firing strength; AND or OR per rule;
 *   - AND = min | prod, OR = max | probor (a + b - ab), implication = min | prod,
 *     aggregation = max | sum | probor;
 *   - defuzzification on `resolution` equally spaced points x_j = min + j (max - min)/(resolution - 1),
 *     j = 0..resolution-1 (MATLAB's 101 by default): centroid = sum(x mu)/sum(mu); bisector = first x_j at
 *     which the running sum of mu reaches half the total; MOM/SOM/LOM = mean/smallest/largest x_j where mu
 *     is maximal. Precision: this is the numerical quadrature MATLAB uses. Against the exact integral
 *     centroid the difference falls as 1/(resolution - 1) when the aggregated set is non-zero at a range
 *     end (both ends get full weight) and as 1/(resolution - 1)^2 otherwise; on the paper's rule base with
 *     an output range of 1 it is at most 0.0047 at 101 points and 4.7e-6 at 100001 points
 *     (tests/unit/algorithms/test_fuzzy.c measures it against a fine midpoint integration).
 *     The sampled mode precomputes the output MFs on that grid at init (FUZZY_TABLE_CAPACITY) and per
 *     evaluation takes min/max (or the product, sum, probor) over those arrays inside each fired set's
 *     support only: the same floating-point operations on the same values in the same order as sampling
 *     the sets afresh, so the results are bit for bit those of the plain quadrature;
 *   - exact defuzzification (defuzz_mode FUZZY_DEFUZZ_MODE_EXACT, .fis key DefuzzMode='exact', fis.h): for
 *     triangle and trapezoid output sets with min or prod implication and max or sum aggregation the
 *     aggregated set is a polygon; its breakpoints (MF corners, the heights where an edge meets a firing
 *     strength, crossings of two fired sets) are found and centroid = int x mu / int mu, bisector = the x
 *     halving int mu, are integrated in closed form over [min, max] (no resolution involved; rounding
 *     only, about 1e-15 of the range). MOM, SOM, LOM, gaussmf outputs and probor aggregation are refused
 *     in this mode (FUZZY_ERR_EXACT).
 *
 * Inputs outside [min, max] of their variable are clamped to the range (MATLAB does the same); the result
 * says which inputs were clamped and fuzzy_stats_t counts it. If, for an output, no rule fires (the
 * aggregated set is zero at every sample point), that output is the mid-range (min + max)/2 (MATLAB's
 * choice), its bit is set in fuzzy_result_t.no_rule_mask and stats.no_rule_active is incremented.
 */
#ifndef TANK_FUZZY_H
#define TANK_FUZZY_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

#define FUZZY_MAX_INPUTS 8
#define FUZZY_MAX_OUTPUTS 8
#define FUZZY_MAX_MFS 16
#define FUZZY_MAX_RULES 256
#define FUZZY_NAME_SIZE 32 /* bytes including the terminating NUL */
#define FUZZY_DEFAULT_RESOLUTION 101
#define FUZZY_MIN_RESOLUTION 3
#define FUZZY_MAX_RESOLUTION 1000001

/* Largest |value| of a range end or an MF parameter. Far beyond any physical universe here (cm, cm/s,
 * gains of a few hundred), and small enough that the range width, x - a in an MF and the centroid sums
 * over FUZZY_MAX_RESOLUTION points stay finite: a range of [-1.7e308 1.7e308] would make them inf/NaN. */
#define FUZZY_MAX_MAGNITUDE 1e12

typedef enum {
    FUZZY_MF_TRIANGLE = 0,  /* params a <= b <= c, a < c */
    FUZZY_MF_TRAPEZOID = 1, /* params a <= b <= c <= d, a < d */
    FUZZY_MF_GAUSSIAN = 2,  /* params sigma > 0, c */
} fuzzy_mf_kind_t;

typedef enum { FUZZY_AND_MIN = 0, FUZZY_AND_PROD = 1 } fuzzy_and_t;
typedef enum { FUZZY_OR_MAX = 0, FUZZY_OR_PROBOR = 1 } fuzzy_or_t;
typedef enum { FUZZY_IMP_MIN = 0, FUZZY_IMP_PROD = 1 } fuzzy_imp_t;
typedef enum { FUZZY_AGG_MAX = 0, FUZZY_AGG_SUM = 1, FUZZY_AGG_PROBOR = 2 } fuzzy_agg_t;
typedef enum {
    FUZZY_DEFUZZ_CENTROID = 0,
    FUZZY_DEFUZZ_BISECTOR = 1,
    FUZZY_DEFUZZ_MOM = 2,
    FUZZY_DEFUZZ_SOM = 3,
    FUZZY_DEFUZZ_LOM = 4,
} fuzzy_defuzz_t;
typedef enum { FUZZY_CONN_AND = 0, FUZZY_CONN_OR = 1 } fuzzy_connective_t;
typedef enum {
    FUZZY_DEFUZZ_MODE_SAMPLED = 0, /* MATLAB's quadrature on `resolution` points (the default) */
    FUZZY_DEFUZZ_MODE_EXACT = 1,   /* closed-form integral of the aggregated polygon (see above) */
} fuzzy_defuzz_mode_t;

/* Doubles of precomputed output MF samples per engine (sampled mode): used when the sum over outputs of
 * num_mfs * resolution (rounded up to even) fits and resolution <= FUZZY_TABLE_MAX_RESOLUTION; larger
 * systems sample the sets afresh every evaluation (same results, slower). */
#define FUZZY_TABLE_CAPACITY 8192
#define FUZZY_TABLE_MAX_RESOLUTION 2049
/* 64-bit words of a set of rules. */
#define FUZZY_RULE_WORDS ((FUZZY_MAX_RULES + 63) / 64)

typedef struct {
    char name[FUZZY_NAME_SIZE];
    fuzzy_mf_kind_t kind;
    double params[4]; /* in the variable's unit; unused entries ignored */
} fuzzy_mf_t;

typedef struct {
    char name[FUZZY_NAME_SIZE];
    double min; /* range of the universe of discourse, min < max */
    double max;
    size_t num_mfs; /* 1..FUZZY_MAX_MFS */
    fuzzy_mf_t mfs[FUZZY_MAX_MFS];
} fuzzy_variable_t;

typedef struct {
    int antecedent[FUZZY_MAX_INPUTS];  /* per input: 1-based MF index, negative = NOT, 0 = unused */
    int consequent[FUZZY_MAX_OUTPUTS]; /* per output: 1-based MF index, negative = NOT, 0 = unused */
    double weight;                     /* [0, 1] */
    fuzzy_connective_t connective;
} fuzzy_rule_t;

typedef struct {
    char name[FUZZY_NAME_SIZE];
    fuzzy_and_t and_method;
    fuzzy_or_t or_method;
    fuzzy_imp_t imp_method;
    fuzzy_agg_t agg_method;
    fuzzy_defuzz_t defuzz_method;
    fuzzy_defuzz_mode_t defuzz_mode; /* sampled (0, the default) or exact */
    size_t
        resolution; /* defuzzification sample points, FUZZY_MIN_RESOLUTION..FUZZY_MAX_RESOLUTION (sampled) */
    size_t num_inputs;  /* 1..FUZZY_MAX_INPUTS */
    size_t num_outputs; /* 1..FUZZY_MAX_OUTPUTS */
    size_t num_rules;   /* 1..FUZZY_MAX_RULES */
    fuzzy_variable_t inputs[FUZZY_MAX_INPUTS];
    fuzzy_variable_t outputs[FUZZY_MAX_OUTPUTS];
    fuzzy_rule_t rules[FUZZY_MAX_RULES];
} fuzzy_config_t;

typedef enum {
    FUZZY_OK = 0,
    FUZZY_ERR_NULL,       /* NULL pointer */
    FUZZY_ERR_COUNT,      /* num_inputs/num_outputs/num_rules/num_mfs outside 1..capacity */
    FUZZY_ERR_METHOD,     /* and/or/imp/agg/defuzz method not one of the enums */
    FUZZY_ERR_RESOLUTION, /* resolution outside FUZZY_MIN_RESOLUTION..FUZZY_MAX_RESOLUTION */
    FUZZY_ERR_RANGE,      /* a variable's range is not valid (fuzzy_range_valid) */
    FUZZY_ERR_MF,    /* an MF kind is unknown, its parameters are not finite / beyond FUZZY_MAX_MAGNITUDE /
                      * not ordered / of zero width, or it is zero everywhere in its variable's range */
    FUZZY_ERR_RULE,  /* a rule index outside -num_mfs..num_mfs, no antecedent, bad weight or connective, two
                      * rules with one antecedent, or an output that no rule of weight > 0 sets */
    FUZZY_ERR_INPUT, /* fuzzy_evaluate: wrong number of inputs or a non-finite input */
    FUZZY_ERR_EXACT, /* exact mode with a gaussmf output MF, probor aggregation, or MOM/SOM/LOM; or an
                        unknown defuzz_mode */
} fuzzy_status_t;

typedef struct {
    uint64_t evaluations;
    uint64_t no_rule_active; /* evaluations in which at least one output had no rule firing */
    uint64_t inputs_clamped; /* evaluations in which at least one input was outside its range */
    uint64_t bad_inputs;     /* fuzzy_evaluate calls refused with FUZZY_ERR_INPUT */
} fuzzy_stats_t;

typedef struct {
    double outputs[FUZZY_MAX_OUTPUTS]; /* crisp outputs in FIS output order */
    uint32_t no_rule_mask;             /* bit o: output o had no rule firing and is the mid-range */
    uint32_t clamped_mask;             /* bit i: input i was outside its range and was clamped */
} fuzzy_result_t;

typedef struct {
    fuzzy_config_t cfg; /* validated copy */
    fuzzy_stats_t stats;
    /* Sampled mode, filled by fuzzy_init: table[table_base[o] + m * stride + j] = MF m of output o at
     * grid point j; its samples are non-zero only for j in [support_lo, support_hi). Rows are padded with
     * zeros to an even stride (resolution rounded up), so that pairs of points can be taken together. */
    int tabled; /* 1 if the tables are in use */
    size_t stride;
    size_t table_base[FUZZY_MAX_OUTPUTS];
    size_t support_lo[FUZZY_MAX_OUTPUTS][FUZZY_MAX_MFS];
    size_t support_hi[FUZZY_MAX_OUTPUTS][FUZZY_MAX_MFS];
    double table[FUZZY_TABLE_CAPACITY];
    double agg[FUZZY_TABLE_CAPACITY]; /* scratch: the aggregated sets, stride doubles per output */
    /* grid[o * stride + j]: grid point j of output o, the same double as computing it per evaluation */
    double grid[FUZZY_TABLE_CAPACITY];
    /* Rules that can fire, filled by fuzzy_init (bit r of word r / 64 = rule r): an AND rule fires only
     * if each input it uses is non-zero in its MF (1 - mu non-zero for a NOT), so an evaluation takes
     * free_rules[i] | (rules_pos[i][m] for MFs m with mu > 0) | (rules_neg[i][m] for mu < 1) per input i,
     * intersects them and computes the strengths of those rules only (the others are exactly 0). */
    uint64_t free_rules[FUZZY_MAX_INPUTS][FUZZY_RULE_WORDS]; /* not using input i, OR rules */
    uint64_t rules_pos[FUZZY_MAX_INPUTS][FUZZY_MAX_MFS][FUZZY_RULE_WORDS];
    uint64_t rules_neg[FUZZY_MAX_INPUTS][FUZZY_MAX_MFS][FUZZY_RULE_WORDS];
    uint64_t weighted_rules[FUZZY_RULE_WORDS]; /* weight > 0 */
} fuzzy_t;

/* Checks cfg. On error fills err (if not NULL; file and line stay empty) with a message naming the
 * offending item by its 1-based number as the .fis file counts it ("input 2 MF 3: ...", "rule 5: output 1
 * uses MF -6, allowed -5..5") and what is allowed; on success clears it. */
fuzzy_status_t fuzzy_validate(const fuzzy_config_t *cfg, tank_error_t *err);

/* Validates and copies cfg into self and precomputes the sampled mode's tables (about 200 kB; the caller
 * owns the storage). err as fuzzy_validate, may be NULL. */
fuzzy_status_t fuzzy_init(fuzzy_t *self, const fuzzy_config_t *cfg, tank_error_t *err);

/* Evaluates the system for n_inputs (must equal num_inputs) crisp inputs. Allocates nothing; cost about
 * num_inputs * num_mfs membership evaluations, num_inputs min/max per rule that can fire (whose inputs
 * are all inside its MFs' supports; num_rules / 64 word operations find them), and per output either
 * (sampled) a min and a max per grid point inside each fired set's support, or (exact) a few operations
 * per breakpoint and pair of fired sets. A rule whose strength is subnormal (< DBL_MIN) does not fire
 * (fuzzy.c says why): the result is the one without it, in practice bit for bit. */
fuzzy_status_t fuzzy_evaluate(fuzzy_t *self, const double *inputs, size_t n_inputs, fuzzy_result_t *result);

/* Membership degree of x in mf, in [0, 1]. */
double fuzzy_mf_eval(const fuzzy_mf_t *mf, double x);

/* Number of parameters an MF kind takes (3, 4, 2), 0 for an unknown kind. */
size_t fuzzy_mf_num_params(fuzzy_mf_kind_t kind);

/* True if [min max] can be a variable's range: both finite, min < max, |min|, |max| <= FUZZY_MAX_MAGNITUDE.
 */
bool fuzzy_range_valid(double min, double max);

/* True if mf's parameters are valid for its kind (all finite with |p| <= FUZZY_MAX_MAGNITUDE; trimf and
 * trapmf non-decreasing with a positive width; gaussmf sigma > 0). */
bool fuzzy_mf_params_valid(const fuzzy_mf_t *mf);

/* True if mf (valid) is non-zero somewhere inside (min, max): an MF wholly outside its variable's range
 * never fires (inputs are clamped to the range) or never shapes an output (only the range is sampled).
 * A gaussmf counts as outside when its centre is more than 3 sigma (membership 0.011) beyond the range. */
bool fuzzy_mf_reaches(const fuzzy_mf_t *mf, double min, double max);

/* True if rules a and b have the same antecedent for n_inputs inputs (same MF indices, and the same
 * connective when more than one input is used): they fire together, so a second one only duplicates or
 * contradicts the first. */
bool fuzzy_rules_same_antecedent(const fuzzy_rule_t *a, const fuzzy_rule_t *b, size_t n_inputs);

/* Static messages / names. Never NULL. */
const char *fuzzy_strerror(fuzzy_status_t status);

static inline const fuzzy_stats_t *fuzzy_stats(const fuzzy_t *self)
{
    return &self->stats;
}

#endif
