#include "fmu_md.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { MD_ATTRS_MAX = 24, MD_VALUE_MAX = 256 };

typedef struct {
    char name[40];
    char value[MD_VALUE_MAX];
} md_attr_t;

typedef struct {
    char tag[40];
    bool closing;      /* </tag> */
    bool self_closing; /* <tag/> */
    size_t n_attrs;
    md_attr_t attrs[MD_ATTRS_MAX];
} md_tag_t;

typedef struct {
    const char *p, *end;
    unsigned line;
} md_scan_t;

static const char *const causality_names[] = {"local",  "parameter",   "calculatedParameter", "input",
                                              "output", "independent", "structuralParameter"};

const char *fmu_md_causality_name(fmu_md_causality_t c)
{
    return (unsigned)c < sizeof(causality_names) / sizeof(causality_names[0]) ? causality_names[c] : "?";
}

static bool skip_past(md_scan_t *s, const char *marker)
{
    const size_t n = strlen(marker);
    for (; s->p + n <= s->end; ++s->p) {
        if (*s->p == '\n') {
            ++s->line;
        }
        if (memcmp(s->p, marker, n) == 0) {
            s->p += n;
            return true;
        }
    }
    return false;
}

static bool is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

static void skip_space(md_scan_t *s)
{
    while (s->p < s->end && is_space(*s->p)) {
        if (*s->p == '\n') {
            ++s->line;
        }
        ++s->p;
    }
}

/* Copies an attribute value, decoding the five predefined entities and numeric character references below
 * 128 (the names and flags the importer reads are ASCII). */
static void decode(const char *v, size_t n, char *out, size_t size)
{
    static const struct {
        const char *ent;
        char c;
    } ents[] = {{"&lt;", '<'}, {"&gt;", '>'}, {"&amp;", '&'}, {"&quot;", '"'}, {"&apos;", '\''}};
    size_t k = 0;
    for (size_t i = 0; i < n && k + 1 < size;) {
        bool done = false;
        if (v[i] == '&') {
            for (size_t e = 0; e < sizeof(ents) / sizeof(ents[0]) && !done; ++e) {
                const size_t len = strlen(ents[e].ent);
                if (i + len <= n && memcmp(v + i, ents[e].ent, len) == 0) {
                    out[k++] = ents[e].c;
                    i += len;
                    done = true;
                }
            }
            if (!done && i + 3 < n && v[i + 1] == '#') {
                const char *semi = memchr(v + i, ';', n - i);
                const long code = semi != NULL ? strtol(v + i + 2, NULL, v[i + 2] == 'x' ? 16 : 10) : -1;
                if (semi != NULL && code > 0 && code < 128) {
                    out[k++] = (char)code;
                    i = (size_t)(semi - v) + 1;
                    done = true;
                }
            }
        }
        if (!done) {
            out[k++] = v[i++];
        }
    }
    out[k] = '\0';
}

/* The next start or end tag; false at the end of the text. *ok is false on malformed input. */
static bool next_tag(md_scan_t *s, md_tag_t *t, bool *ok)
{
    *ok = true;
    for (;;) {
        while (s->p < s->end && *s->p != '<') {
            if (*s->p == '\n') {
                ++s->line;
            }
            ++s->p;
        }
        if (s->p >= s->end) {
            return false;
        }
        if (s->end - s->p >= 4 && memcmp(s->p, "<!--", 4) == 0) {
            *ok = skip_past(s, "-->");
        } else if (s->end - s->p >= 2 && (s->p[1] == '?' || s->p[1] == '!')) {
            *ok = skip_past(s, ">");
        } else {
            break;
        }
        if (!*ok) {
            return false;
        }
    }
    ++s->p;
    memset(t, 0, sizeof(*t));
    if (s->p < s->end && *s->p == '/') {
        t->closing = true;
        ++s->p;
    }
    size_t k = 0;
    while (s->p < s->end && !is_space(*s->p) && *s->p != '>' && *s->p != '/') {
        if (k + 1 < sizeof t->tag) {
            t->tag[k++] = *s->p;
        }
        ++s->p;
    }
    t->tag[k] = '\0';
    for (;;) {
        skip_space(s);
        if (s->p >= s->end) {
            *ok = false;
            return false;
        }
        if (*s->p == '>') {
            ++s->p;
            return true;
        }
        if (*s->p == '/' && s->p + 1 < s->end && s->p[1] == '>') {
            t->self_closing = true;
            s->p += 2;
            return true;
        }
        const char *name = s->p;
        while (s->p < s->end && *s->p != '=' && !is_space(*s->p) && *s->p != '>') {
            ++s->p;
        }
        const size_t name_len = (size_t)(s->p - name);
        skip_space(s);
        if (s->p >= s->end || *s->p != '=') {
            *ok = false;
            return false;
        }
        ++s->p;
        skip_space(s);
        if (s->p >= s->end || (*s->p != '"' && *s->p != '\'')) {
            *ok = false;
            return false;
        }
        const char quote = *s->p++;
        const char *value = s->p;
        while (s->p < s->end && *s->p != quote) {
            if (*s->p == '\n') {
                ++s->line;
            }
            ++s->p;
        }
        if (s->p >= s->end) {
            *ok = false;
            return false;
        }
        const size_t value_len = (size_t)(s->p - value);
        ++s->p;
        if (t->n_attrs < MD_ATTRS_MAX && name_len < sizeof t->attrs[0].name) {
            md_attr_t *a = &t->attrs[t->n_attrs++];
            memcpy(a->name, name, name_len);
            a->name[name_len] = '\0';
            decode(value, value_len, a->value, sizeof a->value);
        }
    }
}

static const char *attr(const md_tag_t *t, const char *name)
{
    for (size_t i = 0; i < t->n_attrs; ++i) {
        if (strcmp(t->attrs[i].name, name) == 0) {
            return t->attrs[i].value;
        }
    }
    return NULL;
}

static bool attr_true(const md_tag_t *t, const char *name)
{
    const char *v = attr(t, name);
    return v != NULL && (strcmp(v, "true") == 0 || strcmp(v, "1") == 0);
}

static void copy(char *dst, size_t size, const char *src)
{
    (void)snprintf(dst, size, "%s", src != NULL ? src : "");
}

static fmu_md_causality_t causality_of(const char *v)
{
    for (size_t i = 0; v != NULL && i < sizeof(causality_names) / sizeof(causality_names[0]); ++i) {
        if (strcmp(v, causality_names[i]) == 0) {
            return (fmu_md_causality_t)i;
        }
    }
    return FMU_MD_LOCAL;
}

static bool is_fmi3_type(const char *tag)
{
    static const char *const types[] = {"Float32", "Float64", "Int8",   "UInt8",       "Int16",
                                        "UInt16",  "Int32",   "UInt32", "Int64",       "UInt64",
                                        "Boolean", "String",  "Binary", "Enumeration", "Clock"};
    for (size_t i = 0; i < sizeof(types) / sizeof(types[0]); ++i) {
        if (strcmp(tag, types[i]) == 0) {
            return true;
        }
    }
    return false;
}

static void set_type(fmu_md_var_t *v, const char *tag)
{
    copy(v->type_name, sizeof v->type_name, tag);
    if (strcmp(tag, "Real") == 0 || strcmp(tag, "Float64") == 0) {
        v->type = FMU_MD_REAL;
    } else if (strcmp(tag, "Boolean") == 0) {
        v->type = FMU_MD_BOOLEAN;
    } else {
        v->type = FMU_MD_OTHER;
    }
}

typedef struct {
    fmu_md_t *md;
    size_t cap;
} md_build_t;

static fmu_md_var_t *push_var(md_build_t *b, const md_tag_t *t)
{
    if (b->md->n_vars == b->cap) {
        const size_t cap = b->cap == 0 ? 64 : b->cap * 2;
        fmu_md_var_t *grown = realloc(b->md->vars, cap * sizeof(*grown));
        if (grown == NULL) {
            return NULL;
        }
        b->md->vars = grown;
        b->cap = cap;
    }
    fmu_md_var_t *v = &b->md->vars[b->md->n_vars++];
    memset(v, 0, sizeof(*v));
    copy(v->name, sizeof v->name, attr(t, "name"));
    const char *vr = attr(t, "valueReference");
    v->vr = vr != NULL ? (uint32_t)strtoul(vr, NULL, 10) : 0u;
    v->causality = causality_of(attr(t, "causality"));
    v->type = FMU_MD_OTHER;
    return v;
}

static fmu_md_status_t md_fail(fmu_md_t *out, fmu_md_status_t st)
{
    fmu_md_free(out);
    return st;
}

fmu_md_status_t fmu_md_parse(fmu_md_t *out, const char *text, size_t len, const char *name, tank_error_t *err)
{
    memset(out, 0, sizeof(*out));
    md_scan_t s = {.p = text, .end = text + len, .line = 1};
    md_build_t b = {.md = out, .cap = 0};
    md_tag_t t;
    bool ok = true;
    bool root = false, in_vars = false;
    fmu_md_var_t *scalar = NULL; /* FMI 2.0: the ScalarVariable whose type element comes next */
    while (next_tag(&s, &t, &ok)) {
        if (t.closing) {
            if (strcmp(t.tag, "ModelVariables") == 0) {
                in_vars = false;
            } else if (strcmp(t.tag, "ScalarVariable") == 0) {
                scalar = NULL;
            }
            continue;
        }
        if (!root) {
            if (strcmp(t.tag, "fmiModelDescription") != 0) {
                tank_error_set_at(err, name, s.line, "root element <%s>: expected <fmiModelDescription>",
                                  t.tag);
                return md_fail(out, FMU_MD_ERR_FORMAT);
            }
            root = true;
            copy(out->fmi_version, sizeof out->fmi_version, attr(&t, "fmiVersion"));
            if (strcmp(out->fmi_version, "2.0") == 0) {
                out->fmi_major = 2;
            } else if (strncmp(out->fmi_version, "3.", 2) == 0) {
                out->fmi_major = 3;
            } else {
                tank_error_set_at(err, name, s.line,
                                  "fmiVersion = '%s': allowed 2.0 or 3.x (FMI 1.0 is not supported)",
                                  out->fmi_version);
                return md_fail(out, FMU_MD_ERR_VERSION);
            }
            copy(out->model_name, sizeof out->model_name, attr(&t, "modelName"));
            copy(out->token, sizeof out->token,
                 attr(&t, out->fmi_major == 2 ? "guid" : "instantiationToken"));
            continue;
        }
        if (strcmp(t.tag, "CoSimulation") == 0) {
            out->has_cs = true;
            copy(out->model_identifier, sizeof out->model_identifier, attr(&t, "modelIdentifier"));
            out->can_handle_variable_step = attr_true(&t, "canHandleVariableCommunicationStepSize");
            out->needs_execution_tool = attr_true(&t, "needsExecutionTool");
            const char *fixed = attr(&t, "fixedInternalStepSize");
            if (fixed != NULL) {
                out->has_fixed_internal_step = true;
                out->fixed_internal_step_s = strtod(fixed, NULL);
            }
        } else if (strcmp(t.tag, "ModelExchange") == 0) {
            out->has_me = true;
        } else if (strcmp(t.tag, "ScheduledExecution") == 0) {
            out->has_se = true;
        } else if (strcmp(t.tag, "ModelVariables") == 0) {
            in_vars = !t.self_closing;
        } else if (in_vars && out->fmi_major == 2 && strcmp(t.tag, "ScalarVariable") == 0) {
            scalar = push_var(&b, &t);
            if (scalar == NULL) {
                return md_fail(out, FMU_MD_ERR_NOMEM);
            }
            if (t.self_closing) {
                scalar = NULL;
            }
        } else if (in_vars && out->fmi_major == 2 && scalar != NULL) {
            set_type(scalar, t.tag);
            scalar = NULL;
        } else if (in_vars && out->fmi_major == 3 && is_fmi3_type(t.tag)) {
            fmu_md_var_t *v = push_var(&b, &t);
            if (v == NULL) {
                return md_fail(out, FMU_MD_ERR_NOMEM);
            }
            set_type(v, t.tag);
        }
    }
    if (!ok) {
        tank_error_set_at(err, name, s.line, "malformed XML (an unterminated tag, attribute or comment)");
        return md_fail(out, FMU_MD_ERR_FORMAT);
    }
    if (!root) {
        tank_error_set(err, "%s: no <fmiModelDescription> element", name);
        return md_fail(out, FMU_MD_ERR_FORMAT);
    }
    return FMU_MD_OK;
}

void fmu_md_free(fmu_md_t *md)
{
    free(md->vars);
    md->vars = NULL;
    md->n_vars = 0;
}

const fmu_md_var_t *fmu_md_find(const fmu_md_t *md, const char *name)
{
    for (size_t i = 0; i < md->n_vars; ++i) {
        if (strcmp(md->vars[i].name, name) == 0) {
            return &md->vars[i];
        }
    }
    return NULL;
}

void fmu_md_list(const fmu_md_t *md, fmu_md_causality_t c, char *buf, size_t size)
{
    size_t k = 0;
    buf[0] = '\0';
    for (size_t i = 0; i < md->n_vars && k + 1 < size; ++i) {
        if (md->vars[i].causality != c) {
            continue;
        }
        const int n = snprintf(buf + k, size - k, "%s%s", k > 0 ? ", " : "", md->vars[i].name);
        if (n < 0 || (size_t)n >= size - k) {
            break;
        }
        k += (size_t)n;
    }
    if (k == 0) {
        (void)snprintf(buf, size, "(none)");
    }
}
