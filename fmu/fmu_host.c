#include "fmu_host.h"

#include <dirent.h>
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"
#include "fmu_md.h"
#include "fmu_zip.h"

/* The platform directory of each version for this build (x86_64 Linux is what the project runs on). */
#define FMU_HOST_PLATFORM2 "linux64"
#define FMU_HOST_PLATFORM3 "x86_64-linux"

enum { IN_QC = 0, IN_QD1, IN_QD2, N_IN };
enum { OUT_H1 = 0, OUT_H2, OUT_QP, N_OUT };

struct fmu_host {
    char path[256];
    char key_prefix[32];
    char dir[256];
    bool dir_made;
    fmu_md_t md;
    void *dl;
    int major;
    char describe[512];
    /* FMI 2.0 */
    fmi2InstantiateTYPE *instantiate2;
    fmi2FreeInstanceTYPE *free2;
    fmi2SetupExperimentTYPE *setup2;
    fmi2EnterInitializationModeTYPE *enter_init2;
    fmi2ExitInitializationModeTYPE *exit_init2;
    fmi2TerminateTYPE *terminate2;
    fmi2SetRealTYPE *set_real2;
    fmi2GetRealTYPE *get_real2;
    fmi2DoStepTYPE *do_step2;
    fmi2CallbackFunctions callbacks2;
    /* FMI 3.0 */
    fmi3InstantiateCoSimulationTYPE *instantiate3;
    fmi3FreeInstanceTYPE *free3;
    fmi3EnterInitializationModeTYPE *enter_init3;
    fmi3ExitInitializationModeTYPE *exit_init3;
    fmi3TerminateTYPE *terminate3;
    fmi3SetFloat64TYPE *set_real3;
    fmi3GetFloat64TYPE *get_real3;
    fmi3DoStepTYPE *do_step3;
    void *instance;
    bool initialised;
    bool failed; /* a step failed: only outputs and close */
    bool fatal;  /* fmi2Fatal/fmi3Fatal: not even FreeInstance may be called */
    bool connected[N_IN];
    uint32_t in_vr[N_IN];
    double in[N_IN];
    bool has_out[N_OUT];
    uint32_t out_vr[N_OUT];
    double out[N_OUT];
    double t_s;
    double step_s; /* the step the FMU was opened with (fixed when it cannot vary it) */
    char last_log[512];
};

const char *fmu_host_strerror(fmu_host_status_t st)
{
    switch (st) {
    case FMU_HOST_OK:
        return "FMU_HOST_OK";
    case FMU_HOST_ERR_ARCHIVE:
        return "FMU_HOST_ERR_ARCHIVE: the FMU file cannot be unpacked";
    case FMU_HOST_ERR_DESCRIPTION:
        return "FMU_HOST_ERR_DESCRIPTION: modelDescription.xml is missing or not understood";
    case FMU_HOST_ERR_KIND:
        return "FMU_HOST_ERR_KIND: not a usable co-simulation FMU";
    case FMU_HOST_ERR_PLATFORM:
        return "FMU_HOST_ERR_PLATFORM: no loadable binary for this platform";
    case FMU_HOST_ERR_VARIABLE:
        return "FMU_HOST_ERR_VARIABLE: a mapped variable is missing or unsuitable";
    case FMU_HOST_ERR_START:
        return "FMU_HOST_ERR_START: the FMU failed to instantiate or initialise";
    case FMU_HOST_ERR_STEP_SIZE:
        return "FMU_HOST_ERR_STEP_SIZE: a step size the FMU cannot take";
    case FMU_HOST_ERR_STEP:
        return "FMU_HOST_ERR_STEP: the FMU's step failed";
    case FMU_HOST_ERR_INPUT:
        return "FMU_HOST_ERR_INPUT: an input the FMU cannot be given";
    case FMU_HOST_ERR_SYSTEM:
        return "FMU_HOST_ERR_SYSTEM: out of memory or no temporary directory";
    }
    return "FMU_HOST_ERR: unknown status";
}

/* The FMU's log: its last message is kept for the error that may follow (not printed: a library). */
static void fmu_host_keep_log(fmu_host_t *self, const char *category, const char *text)
{
    (void)snprintf(self->last_log, sizeof self->last_log, "[%s] %s", category != NULL ? category : "", text);
}

static void fmu_host_log2(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                          fmi2String category, fmi2String message, ...) __attribute__((format(printf, 5, 6)));

static void fmu_host_log2(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                          fmi2String category, fmi2String message, ...)
{
    (void)instance;
    (void)status;
    char text[512];
    va_list ap;
    va_start(ap, message);
    if (message == NULL || vsnprintf(text, sizeof text, message, ap) < 0) {
        text[0] = '\0';
    }
    va_end(ap);
    fmu_host_keep_log(env, category, text);
}

static void fmu_host_log3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                          fmi3String message)
{
    (void)status;
    fmu_host_keep_log(env, category, message != NULL ? message : "");
}

static void *fmu_host_calloc(size_t n, size_t size)
{
    return calloc(n, size);
}

/* Removes dir and everything below it (the unpacked FMU only). */
static void fmu_host_remove_tree(const char *dir)
{
    DIR *d = opendir(dir);
    if (d != NULL) {
        const struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) {
                continue;
            }
            char path[1024];
            const int n = snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
            if (n < 0 || (size_t)n >= sizeof path) {
                continue;
            }
            struct stat st;
            if (lstat(path, &st) == 0 && S_ISDIR(st.st_mode)) {
                fmu_host_remove_tree(path);
            } else {
                (void)unlink(path);
            }
        }
        (void)closedir(d);
    }
    (void)rmdir(dir);
}

void fmu_host_close(fmu_host_t *self)
{
    if (self == NULL) {
        return;
    }
    if (self->instance != NULL && !self->fatal) {
        if (self->major == 2) {
            if (self->initialised && !self->failed) {
                (void)self->terminate2(self->instance);
            }
            self->free2(self->instance);
        } else {
            if (self->initialised && !self->failed) {
                (void)self->terminate3(self->instance);
            }
            self->free3(self->instance);
        }
    }
    /* A fatal FMU may still hold threads or memory of its own: its code stays loaded. */
    if (self->dl != NULL && !self->fatal) {
        (void)dlclose(self->dl);
    }
    fmu_md_free(&self->md);
    if (self->dir_made) {
        fmu_host_remove_tree(self->dir);
    }
    free(self);
}

static fmu_host_status_t fmu_host_read_description(fmu_host_t *self, tank_error_t *err)
{
    char path[512];
    (void)snprintf(path, sizeof path, "%s/modelDescription.xml", self->dir);
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        tank_error_set(err, "%s: no modelDescription.xml in the archive (not an FMU)", self->path);
        return FMU_HOST_ERR_DESCRIPTION;
    }
    char *text = malloc(4u * 1024u * 1024u);
    if (text == NULL) {
        (void)fclose(f);
        tank_error_set(err, "%s: out of memory reading modelDescription.xml", self->path);
        return FMU_HOST_ERR_SYSTEM;
    }
    const size_t n = fread(text, 1, 4u * 1024u * 1024u, f);
    const bool truncated = !feof(f);
    (void)fclose(f);
    fmu_host_status_t st = FMU_HOST_OK;
    if (truncated) {
        tank_error_set(err, "%s: modelDescription.xml is larger than 4 MiB", self->path);
        st = FMU_HOST_ERR_DESCRIPTION;
    } else {
        char where[300];
        (void)snprintf(where, sizeof where, "%s: modelDescription.xml", self->path);
        const fmu_md_status_t mst = fmu_md_parse(&self->md, text, n, where, err);
        if (mst == FMU_MD_ERR_NOMEM) {
            st = FMU_HOST_ERR_SYSTEM;
        } else if (mst != FMU_MD_OK) {
            st = FMU_HOST_ERR_DESCRIPTION;
        }
    }
    free(text);
    return st;
}

static fmu_host_status_t fmu_host_check_kind(fmu_host_t *self, const fmu_host_config_t *cfg,
                                             tank_error_t *err)
{
    const fmu_md_t *md = &self->md;
    self->major = md->fmi_major;
    (void)snprintf(self->describe, sizeof self->describe, "FMI %s co-simulation FMU '%s' (%s)",
                   md->fmi_version, md->model_name, self->path);
    if (!md->has_cs) {
        tank_error_set(
            err,
            "%s: FMU '%s' has no co-simulation interface (it offers%s%s); the emulator needs FMI 2.0/3.0 "
            "co-simulation",
            self->path, md->model_name, md->has_me ? " model exchange" : "",
            md->has_se ? " scheduled execution" : "");
        return FMU_HOST_ERR_KIND;
    }
    if (md->needs_execution_tool) {
        tank_error_set(
            err,
            "%s: FMU '%s' needs its execution tool (needsExecutionTool = true), which the emulator "
            "cannot start; export it without the tool",
            self->path, md->model_name);
        return FMU_HOST_ERR_KIND;
    }
    if (md->model_identifier[0] == '\0' || strchr(md->model_identifier, '/') != NULL) {
        tank_error_set(err, "%s: CoSimulation modelIdentifier = '%s': not a file name", self->path,
                       md->model_identifier);
        return FMU_HOST_ERR_DESCRIPTION;
    }
    if (md->has_fixed_internal_step && md->fixed_internal_step_s > 0.0) {
        const double ratio = cfg->step_s / md->fixed_internal_step_s;
        if (ratio < 1.0 - 1e-9 || fabs(ratio - round(ratio)) > 1e-6) {
            tank_error_set(err,
                           "%s: the FMU's fixedInternalStepSize = %g s does not divide the plant period %g s "
                           "(time.period); allowed: a multiple of %g s",
                           self->path, md->fixed_internal_step_s, cfg->step_s, md->fixed_internal_step_s);
            return FMU_HOST_ERR_STEP_SIZE;
        }
    }
    return FMU_HOST_OK;
}

/* dlsym into a function pointer (memcpy: ISO C has no cast between object and function pointers). */
static bool fmu_host_sym(fmu_host_t *self, const char *name, void *fn, size_t size, tank_error_t *err)
{
    void *sym = dlsym(self->dl, name);
    if (sym == NULL) {
        tank_error_set(err, "%s: the binary does not export %s (not an FMI %d.0 co-simulation binary?)",
                       self->path, name, self->major);
        return false;
    }
    memcpy(fn, &sym, size);
    return true;
}

#define FMU_HOST_SYM(name, field) fmu_host_sym(self, name, &self->field, sizeof(self->field), err)

static void fmu_host_list_platforms(const fmu_host_t *self, char *buf, size_t size)
{
    char path[512];
    (void)snprintf(path, sizeof path, "%s/binaries", self->dir);
    size_t k = 0;
    buf[0] = '\0';
    DIR *d = opendir(path);
    if (d != NULL) {
        const struct dirent *e;
        while ((e = readdir(d)) != NULL && k + 1 < size) {
            if (e->d_name[0] == '.') {
                continue;
            }
            const int n = snprintf(buf + k, size - k, "%s%s", k > 0 ? ", " : "", e->d_name);
            if (n < 0 || (size_t)n >= size - k) {
                break;
            }
            k += (size_t)n;
        }
        (void)closedir(d);
    }
    if (k == 0) {
        (void)snprintf(buf, size, "none");
    }
}

static fmu_host_status_t fmu_host_load(fmu_host_t *self, tank_error_t *err)
{
    const char *platform = self->major == 2 ? FMU_HOST_PLATFORM2 : FMU_HOST_PLATFORM3;
    char so[768];
    (void)snprintf(so, sizeof so, "%s/binaries/%s/%s.so", self->dir, platform, self->md.model_identifier);
    struct stat st;
    if (stat(so, &st) != 0) {
        char have[256];
        fmu_host_list_platforms(self, have, sizeof have);
        char sources[512];
        (void)snprintf(sources, sizeof sources, "%s/sources", self->dir);
        const bool has_sources = stat(sources, &st) == 0;
        tank_error_set(
            err, "%s: no binary for this platform (binaries/%s/%s.so); the FMU has binaries for: %s%s",
            self->path, platform, self->md.model_identifier, have,
            has_sources ? " (it has sources: compile them for this platform first, e.g. fmpy compile)" : "");
        return FMU_HOST_ERR_PLATFORM;
    }
    self->dl = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (self->dl == NULL) {
        const char *why = dlerror();
        tank_error_set(err, "%s: cannot load binaries/%s/%s.so: %s", self->path, platform,
                       self->md.model_identifier, why != NULL ? why : "dlopen failed");
        return FMU_HOST_ERR_PLATFORM;
    }
    bool ok;
    if (self->major == 2) {
        ok = FMU_HOST_SYM("fmi2Instantiate", instantiate2) && FMU_HOST_SYM("fmi2FreeInstance", free2) &&
             FMU_HOST_SYM("fmi2SetupExperiment", setup2) &&
             FMU_HOST_SYM("fmi2EnterInitializationMode", enter_init2) &&
             FMU_HOST_SYM("fmi2ExitInitializationMode", exit_init2) &&
             FMU_HOST_SYM("fmi2Terminate", terminate2) && FMU_HOST_SYM("fmi2SetReal", set_real2) &&
             FMU_HOST_SYM("fmi2GetReal", get_real2) && FMU_HOST_SYM("fmi2DoStep", do_step2);
    } else {
        ok = FMU_HOST_SYM("fmi3InstantiateCoSimulation", instantiate3) &&
             FMU_HOST_SYM("fmi3FreeInstance", free3) &&
             FMU_HOST_SYM("fmi3EnterInitializationMode", enter_init3) &&
             FMU_HOST_SYM("fmi3ExitInitializationMode", exit_init3) &&
             FMU_HOST_SYM("fmi3Terminate", terminate3) && FMU_HOST_SYM("fmi3SetFloat64", set_real3) &&
             FMU_HOST_SYM("fmi3GetFloat64", get_real3) && FMU_HOST_SYM("fmi3DoStep", do_step3);
    }
    return ok ? FMU_HOST_OK : FMU_HOST_ERR_PLATFORM;
}

/* One mapped name: must exist, be Real/Float64 and have the causality wanted (any settable one for the init
 * parameters: want == FMU_MD_LOCAL). */
static fmu_host_status_t fmu_host_map(fmu_host_t *self, const char *key, const char *name,
                                      fmu_md_causality_t want, uint32_t *vr, tank_error_t *err)
{
    const fmu_md_t *md = &self->md;
    const fmu_md_causality_t list = want == FMU_MD_LOCAL ? FMU_MD_PARAMETER : want;
    char names[400];
    fmu_md_list(md, list, names, sizeof names);
    const fmu_md_var_t *v = fmu_md_find(md, name);
    if (v == NULL) {
        tank_error_set(err, "%s%s = '%s': no such variable in %s; its %ss: %s", self->key_prefix, key, name,
                       self->path, fmu_md_causality_name(list), names);
        return FMU_HOST_ERR_VARIABLE;
    }
    if (v->type != FMU_MD_REAL) {
        tank_error_set(err, "%s%s = '%s': a %s variable; allowed: %s", self->key_prefix, key, name,
                       v->type_name, self->major == 2 ? "Real" : "Float64");
        return FMU_HOST_ERR_VARIABLE;
    }
    const bool settable =
        v->causality == FMU_MD_PARAMETER || v->causality == FMU_MD_LOCAL || v->causality == FMU_MD_INPUT;
    if ((want != FMU_MD_LOCAL && v->causality != want) || (want == FMU_MD_LOCAL && !settable)) {
        tank_error_set(err, "%s%s = '%s': causality %s; allowed: %s (the FMU's %ss: %s)", self->key_prefix,
                       key, name, fmu_md_causality_name(v->causality),
                       want == FMU_MD_LOCAL ? "parameter, input or local" : fmu_md_causality_name(want),
                       fmu_md_causality_name(list), names);
        return FMU_HOST_ERR_VARIABLE;
    }
    *vr = v->vr;
    return FMU_HOST_OK;
}

static int fmu_host_set_real(fmu_host_t *self, const uint32_t *vr, size_t n, const double *v)
{
    if (self->major == 2) {
        return (int)self->set_real2(self->instance, vr, n, v);
    }
    return (int)self->set_real3(self->instance, vr, n, v, n);
}

static int fmu_host_get_real(fmu_host_t *self, const uint32_t *vr, size_t n, double *v)
{
    if (self->major == 2) {
        return (int)self->get_real2(self->instance, vr, n, v);
    }
    return (int)self->get_real3(self->instance, vr, n, v, n);
}

/* fmi2Status and fmi3Status share their values: OK 0, Warning 1, Discard 2, Error 3, Fatal 4. */
static const char *fmu_host_fmi_status(int st)
{
    static const char *const names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return st >= 0 && st <= 5 ? names[st] : "?";
}

static bool fmu_host_good(fmu_host_t *self, int st)
{
    if (st == (int)fmi2Fatal) {
        self->fatal = true;
    }
    return st == (int)fmi2OK || st == (int)fmi2Warning;
}

static fmu_host_status_t fmu_host_start_failed(fmu_host_t *self, const char *call, int st, tank_error_t *err)
{
    tank_error_set(err, "%s: %s returned %s%s%s", self->path, call, fmu_host_fmi_status(st),
                   self->last_log[0] != '\0' ? "; the FMU said: " : "", self->last_log);
    return FMU_HOST_ERR_START;
}

static fmu_host_status_t fmu_host_read_outputs(fmu_host_t *self, const char *when, tank_error_t *err)
{
    uint32_t vr[N_OUT];
    double v[N_OUT];
    size_t n = 0;
    for (unsigned i = 0; i < N_OUT; ++i) {
        if (self->has_out[i]) {
            vr[n++] = self->out_vr[i];
        }
    }
    const int st = fmu_host_get_real(self, vr, n, v);
    if (!fmu_host_good(self, st)) {
        tank_error_set(err, "%s: getting the outputs %s returned %s%s%s", self->path, when,
                       fmu_host_fmi_status(st), self->last_log[0] != '\0' ? "; the FMU said: " : "",
                       self->last_log);
        return FMU_HOST_ERR_STEP;
    }
    size_t k = 0;
    for (unsigned i = 0; i < N_OUT; ++i) {
        if (!self->has_out[i]) {
            continue;
        }
        if (!isfinite(v[k])) {
            tank_error_set(err, "%s: output %s is %g %s", self->path,
                           i == OUT_H1   ? "h1"
                           : i == OUT_H2 ? "h2"
                                         : "qp",
                           v[k], when);
            return FMU_HOST_ERR_STEP;
        }
        self->out[i] = v[k++];
    }
    return FMU_HOST_OK;
}

/* "NAME=VALUE,NAME=VALUE": each name a settable Real of the FMU, each value a finite number. */
static fmu_host_status_t fmu_host_set_starts(fmu_host_t *self, const char *starts, tank_error_t *err)
{
    const char *p = starts != NULL ? starts : "";
    while (*p != '\0') {
        while (*p == ' ' || *p == ',') {
            ++p;
        }
        if (*p == '\0') {
            break;
        }
        const char *eq = strchr(p, '=');
        const char *comma = strchr(p, ',');
        const size_t len = comma != NULL ? (size_t)(comma - p) : strlen(p);
        char item[FMU_MD_NAME_MAX + 64];
        (void)snprintf(item, sizeof item, "%.*s", (int)(len < sizeof item ? len : sizeof item - 1), p);
        char *end = NULL;
        const double value = eq != NULL && (size_t)(eq - p) < len ? strtod(eq + 1, &end) : (double)NAN;
        if (eq == NULL || (size_t)(eq - p) >= len || eq == p || end == eq + 1 || !isfinite(value) ||
            (end != NULL && end < p + len && *end != ' ')) {
            tank_error_set(err,
                           "%sstart = '%s': item '%s' is not NAME=VALUE with a finite number; allowed: "
                           "comma-separated NAME=VALUE",
                           self->key_prefix, starts, item);
            return FMU_HOST_ERR_VARIABLE;
        }
        char name[FMU_MD_NAME_MAX];
        size_t n = (size_t)(eq - p);
        while (n > 0 && p[n - 1] == ' ') {
            --n;
        }
        (void)snprintf(name, sizeof name, "%.*s", (int)(n < sizeof name ? n : sizeof name - 1), p);
        uint32_t vr = 0;
        const fmu_host_status_t mst = fmu_host_map(self, "start", name, FMU_MD_LOCAL, &vr, err);
        if (mst != FMU_HOST_OK) {
            return mst;
        }
        const int st = fmu_host_set_real(self, &vr, 1, &value);
        if (!fmu_host_good(self, st)) {
            char call[300];
            (void)snprintf(call, sizeof call, "setting %s = %g (%sstart)", name, value, self->key_prefix);
            return fmu_host_start_failed(self, call, st, err);
        }
        p += len;
    }
    return FMU_HOST_OK;
}

static fmu_host_status_t fmu_host_start(fmu_host_t *self, const fmu_host_config_t *cfg, tank_error_t *err)
{
    if (self->major == 2) {
        self->callbacks2.logger = fmu_host_log2;
        self->callbacks2.allocateMemory = fmu_host_calloc;
        self->callbacks2.freeMemory = free;
        self->callbacks2.componentEnvironment = self;
        char location[600];
        (void)snprintf(location, sizeof location, "file://%s/resources", self->dir);
        self->instance = self->instantiate2("tank-plant", fmi2CoSimulation, self->md.token, location,
                                            &self->callbacks2, fmi2False, fmi2False);
    } else {
        char resources[600];
        (void)snprintf(resources, sizeof resources, "%s/resources/", self->dir);
        self->instance = self->instantiate3("tank-plant", self->md.token, resources, false, false, false,
                                            false, NULL, 0, self, fmu_host_log3, NULL);
    }
    if (self->instance == NULL) {
        tank_error_set(err, "%s: instantiation failed%s%s", self->path,
                       self->last_log[0] != '\0' ? "; the FMU said: " : "", self->last_log);
        return FMU_HOST_ERR_START;
    }
    const char *init_names[3] = {cfg->h1_init, cfg->h2_init, cfg->qp_init};
    const char *init_keys[3] = {"h1_init", "h2_init", "qp_init"};
    const double init_values[3] = {cfg->h1_init_cm, cfg->h2_init_cm, cfg->qp_init_cm3s};
    for (unsigned i = 0; i < 3u; ++i) {
        if (init_names[i] == NULL || init_names[i][0] == '\0') {
            continue;
        }
        uint32_t vr = 0;
        const fmu_host_status_t mst = fmu_host_map(self, init_keys[i], init_names[i], FMU_MD_LOCAL, &vr, err);
        if (mst != FMU_HOST_OK) {
            return mst;
        }
        const int st = fmu_host_set_real(self, &vr, 1, &init_values[i]);
        if (!fmu_host_good(self, st)) {
            char call[300];
            (void)snprintf(call, sizeof call, "setting %s = %g (%s%s)", init_names[i], init_values[i],
                           self->key_prefix, init_keys[i]);
            return fmu_host_start_failed(self, call, st, err);
        }
    }
    fmu_host_status_t sst = fmu_host_set_starts(self, cfg->starts, err);
    if (sst != FMU_HOST_OK) {
        return sst;
    }
    int st;
    if (self->major == 2) {
        st = (int)self->setup2(self->instance, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        if (!fmu_host_good(self, st)) {
            return fmu_host_start_failed(self, "fmi2SetupExperiment", st, err);
        }
        st = (int)self->enter_init2(self->instance);
    } else {
        st = (int)self->enter_init3(self->instance, false, 0.0, 0.0, false, 0.0);
    }
    if (!fmu_host_good(self, st)) {
        return fmu_host_start_failed(self, "EnterInitializationMode", st, err);
    }
    st = self->major == 2 ? (int)self->exit_init2(self->instance) : (int)self->exit_init3(self->instance);
    if (!fmu_host_good(self, st)) {
        return fmu_host_start_failed(self, "ExitInitializationMode", st, err);
    }
    self->initialised = true;
    return fmu_host_read_outputs(self, "after initialisation", err);
}

fmu_host_status_t fmu_host_open(fmu_host_t **out, const fmu_host_config_t *cfg, tank_error_t *err)
{
    *out = NULL;
    if (!(cfg->step_s > 0.0) || cfg->path == NULL || cfg->qc == NULL || cfg->h1 == NULL || cfg->h2 == NULL) {
        tank_error_set(err, "fmu_host_open: a path, the names qc, h1, h2 and a step > 0 are required");
        return FMU_HOST_ERR_VARIABLE;
    }
    fmu_host_t *self = calloc(1, sizeof(*self));
    if (self == NULL) {
        tank_error_set(err, "%s: out of memory", cfg->path);
        return FMU_HOST_ERR_SYSTEM;
    }
    (void)snprintf(self->path, sizeof self->path, "%s", cfg->path);
    (void)snprintf(self->key_prefix, sizeof self->key_prefix, "%s",
                   cfg->key_prefix != NULL ? cfg->key_prefix : "");
    self->step_s = cfg->step_s;
    const char *tmp = getenv("TMPDIR");
    (void)snprintf(self->dir, sizeof self->dir, "%s/tank-fmu-XXXXXX",
                   tmp != NULL && tmp[0] != '\0' ? tmp : "/tmp");
    fmu_host_status_t st = FMU_HOST_OK;
    if (mkdtemp(self->dir) == NULL) {
        tank_error_set_errno(err, errno, "%s: cannot make a temporary directory %s to unpack it", cfg->path,
                             self->dir);
        st = FMU_HOST_ERR_SYSTEM;
    } else {
        self->dir_made = true;
        const fmu_zip_status_t zst = fmu_zip_extract(cfg->path, self->dir, err);
        if (zst != FMU_ZIP_OK) {
            st = zst == FMU_ZIP_ERR_NOMEM ? FMU_HOST_ERR_SYSTEM : FMU_HOST_ERR_ARCHIVE;
        }
    }
    if (st == FMU_HOST_OK) {
        st = fmu_host_read_description(self, err);
    }
    if (st == FMU_HOST_OK) {
        st = fmu_host_check_kind(self, cfg, err);
    }
    /* The mapping is checked before the binary is loaded: a wrong name needs no working binary to report. */
    const char *in_names[N_IN] = {cfg->qc, cfg->qd1, cfg->qd2};
    const char *in_keys[N_IN] = {"qc", "qd1", "qd2"};
    for (unsigned i = 0; i < N_IN && st == FMU_HOST_OK; ++i) {
        self->connected[i] = in_names[i] != NULL && in_names[i][0] != '\0';
        if (self->connected[i]) {
            st = fmu_host_map(self, in_keys[i], in_names[i], FMU_MD_INPUT, &self->in_vr[i], err);
        } else if (i == IN_QC) {
            tank_error_set(err, "%sqc = '': the pump flow input is required", self->key_prefix);
            st = FMU_HOST_ERR_VARIABLE;
        }
    }
    const char *out_names[N_OUT] = {cfg->h1, cfg->h2, cfg->qp};
    const char *out_keys[N_OUT] = {"h1", "h2", "qp"};
    for (unsigned i = 0; i < N_OUT && st == FMU_HOST_OK; ++i) {
        self->has_out[i] = out_names[i] != NULL && out_names[i][0] != '\0';
        if (self->has_out[i]) {
            st = fmu_host_map(self, out_keys[i], out_names[i], FMU_MD_OUTPUT, &self->out_vr[i], err);
        } else if (i != OUT_QP) {
            tank_error_set(err, "%s%s = '': both level outputs are required", self->key_prefix, out_keys[i]);
            st = FMU_HOST_ERR_VARIABLE;
        }
    }
    if (st == FMU_HOST_OK) {
        st = fmu_host_load(self, err);
    }
    if (st == FMU_HOST_OK) {
        st = fmu_host_start(self, cfg, err);
    }
    if (st != FMU_HOST_OK) {
        fmu_host_close(self);
        return st;
    }
    *out = self;
    return FMU_HOST_OK;
}

fmu_host_status_t fmu_host_set_inputs(fmu_host_t *self, double qc_cm3s, double qd1_cm3s, double qd2_cm3s,
                                      tank_error_t *err)
{
    const double v[N_IN] = {qc_cm3s, qd1_cm3s, qd2_cm3s};
    static const char *const keys[N_IN] = {"qc", "qd1", "qd2"};
    for (unsigned i = 0; i < N_IN; ++i) {
        if (!isfinite(v[i])) {
            tank_error_set(err, "%s: input %s%s = %g: must be finite", self->path, self->key_prefix, keys[i],
                           v[i]);
            return FMU_HOST_ERR_INPUT;
        }
        if (!self->connected[i] && fabs(v[i]) > 0.0) {
            tank_error_set(err,
                           "%s: disturbance %s = %g cm^3/s, but %s%s is empty (the FMU has no such input); "
                           "allowed: 0 or connect it",
                           self->path, keys[i], v[i], self->key_prefix, keys[i]);
            return FMU_HOST_ERR_INPUT;
        }
    }
    memcpy(self->in, v, sizeof v);
    return FMU_HOST_OK;
}

static fmu_host_status_t fmu_host_step_failed(fmu_host_t *self, const char *what, int st, tank_error_t *err)
{
    self->failed = true;
    tank_error_set(err, "%s: step at t = %.6f s %s (%s)%s%s", self->path, self->t_s, what,
                   fmu_host_fmi_status(st), self->last_log[0] != '\0' ? "; the FMU said: " : "",
                   self->last_log);
    return FMU_HOST_ERR_STEP;
}

fmu_host_status_t fmu_host_step(fmu_host_t *self, double dt_s, tank_error_t *err)
{
    if (self->failed) {
        tank_error_set(err, "%s: the FMU failed earlier; it takes no more steps", self->path);
        return FMU_HOST_ERR_STEP;
    }
    if (!(dt_s > 0.0) || !isfinite(dt_s)) {
        tank_error_set(err, "%s: step of %g s: allowed > 0", self->path, dt_s);
        return FMU_HOST_ERR_STEP_SIZE;
    }
    if (!self->md.can_handle_variable_step && fabs(dt_s - self->step_s) > 1e-9 * self->step_s) {
        tank_error_set(err,
                       "%s: step of %.9g s at t = %.6f s: the FMU cannot vary its communication step size "
                       "(canHandleVariableCommunicationStepSize = false); allowed: %g s (time.period)",
                       self->path, dt_s, self->t_s, self->step_s);
        return FMU_HOST_ERR_STEP_SIZE;
    }
    uint32_t vr[N_IN];
    double v[N_IN];
    size_t n = 0;
    for (unsigned i = 0; i < N_IN; ++i) {
        if (self->connected[i]) {
            vr[n] = self->in_vr[i];
            v[n++] = self->in[i];
        }
    }
    self->last_log[0] = '\0';
    int st = fmu_host_set_real(self, vr, n, v);
    if (!fmu_host_good(self, st)) {
        return fmu_host_step_failed(self, "setting the inputs failed", st, err);
    }
    if (self->major == 2) {
        st = (int)self->do_step2(self->instance, self->t_s, dt_s, fmi2True);
    } else {
        bool event = false, terminate = false, early = false;
        double last = self->t_s;
        st = (int)self->do_step3(self->instance, self->t_s, dt_s, true, &event, &terminate, &early, &last);
        if (fmu_host_good(self, st) && terminate) {
            return fmu_host_step_failed(self, "ended with terminateSimulation = true", st, err);
        }
        if (fmu_host_good(self, st) && early) {
            return fmu_host_step_failed(self, "returned early (not allowed)", st, err);
        }
    }
    if (!fmu_host_good(self, st)) {
        return fmu_host_step_failed(self, "doStep failed", st, err);
    }
    self->t_s += dt_s;
    const fmu_host_status_t ost = fmu_host_read_outputs(self, "after the step", err);
    if (ost != FMU_HOST_OK) {
        self->failed = true;
    }
    return ost;
}

void fmu_host_outputs(const fmu_host_t *self, fmu_host_outputs_t *out)
{
    out->t_s = self->t_s;
    out->h1_cm = self->out[OUT_H1];
    out->h2_cm = self->out[OUT_H2];
    out->has_qp = self->has_out[OUT_QP];
    out->qp_cm3s = self->has_out[OUT_QP] ? self->out[OUT_QP] : 0.0;
}

bool fmu_host_variable_step(const fmu_host_t *self)
{
    return self->md.can_handle_variable_step;
}

const char *fmu_host_describe(const fmu_host_t *self)
{
    return self->describe;
}
