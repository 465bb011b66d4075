/* An FMI 2.0 master in portable C: the same source is built with gcc for Linux (dlopen of the
 * linux64 .so) and with mingw-w64 for Windows (LoadLibrary of the win64 .dll, run under Wine
 * here), so that the two transcripts can be compared byte for byte. Every status, every log
 * message and every real (as the 16 hex digits of its IEEE 754 bits) goes to stdout; the
 * master's own checks of the protocol and the physics go to stderr and set the exit status.
 *
 * Value references, the GUID, the outputs, the states and the DefaultExperiment are read from
 * the FMU's modelDescription.xml by name, so the master follows a renumbered variable table.
 *
 * usage: master protocol LIB XML
 *        master run      LIB XML [STOP [STEP]] [NAME=VALUE ...] [NAME=step:T:FROM:TO ...]
 *                        [?NAME=VALUE:TOL ...]  (a check of NAME at the end of the run)
 *        master save     LIB XML T_SAVE FILE [run arguments]   (prints the run after T_SAVE)
 *        master restore  LIB XML T_SAVE FILE [run arguments]   (the same run from FILE's state)
 *        master bench    LIB XML REPEATS [run arguments]       (in-process wall time per run)
 */
#define __USE_MINGW_ANSI_STDIO 1
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <fcntl.h>
#include <io.h>
#include <windows.h>
#undef ERROR /* wingdi.h's, not fmi2Error */
#else
#include <dlfcn.h>
#include <time.h>
#endif

/* The FMI 2.0 C types (fmi2TypesPlatform "default"). */
typedef void *Comp;
typedef void *State;
typedef unsigned int Vr;
typedef int Status;
enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3 };
typedef void (*Logger)(void *, const char *, Status, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocate)(size_t, size_t);
    void (*free)(void *);
    void (*step_finished)(void *, Status);
    void *env;
} Callbacks;
typedef struct {
    int new_discrete_states_needed, terminate_simulation, nominals_changed, values_changed,
        next_event_time_defined;
    double next_event_time;
} EventInfo;

/* ------------------------------------------------------------------------------ library */
static struct {
    const char *(*GetVersion)(void);
    const char *(*GetTypesPlatform)(void);
    Status (*SetDebugLogging)(Comp, int, size_t, const char *const *);
    Comp (*Instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    void (*FreeInstance)(Comp);
    Status (*SetupExperiment)(Comp, int, double, double, int, double);
    Status (*EnterInitializationMode)(Comp);
    Status (*ExitInitializationMode)(Comp);
    Status (*Terminate)(Comp);
    Status (*Reset)(Comp);
    Status (*GetReal)(Comp, const Vr *, size_t, double *);
    Status (*GetInteger)(Comp, const Vr *, size_t, int *);
    Status (*GetBoolean)(Comp, const Vr *, size_t, int *);
    Status (*SetReal)(Comp, const Vr *, size_t, const double *);
    Status (*SetInteger)(Comp, const Vr *, size_t, const int *);
    Status (*SetBoolean)(Comp, const Vr *, size_t, const int *);
    Status (*GetFMUstate)(Comp, State *);
    Status (*SetFMUstate)(Comp, State);
    Status (*FreeFMUstate)(Comp, State *);
    Status (*SerializedFMUstateSize)(Comp, State, size_t *);
    Status (*SerializeFMUstate)(Comp, State, unsigned char *, size_t);
    Status (*DeSerializeFMUstate)(Comp, const unsigned char *, size_t, State *);
    Status (*GetDirectionalDerivative)(Comp, const Vr *, size_t, const Vr *, size_t, const double *,
                                       double *);
    Status (*SetRealInputDerivatives)(Comp, const Vr *, size_t, const int *, const double *);
    Status (*GetRealOutputDerivatives)(Comp, const Vr *, size_t, const int *, double *);
    Status (*DoStep)(Comp, double, double, int);
    Status (*GetRealStatus)(Comp, int, double *);
    Status (*GetBooleanStatus)(Comp, int, int *);
    Status (*EnterEventMode)(Comp);
    Status (*NewDiscreteStates)(Comp, EventInfo *);
    Status (*EnterContinuousTimeMode)(Comp);
    Status (*CompletedIntegratorStep)(Comp, int, int *, int *);
    Status (*SetTime)(Comp, double);
    Status (*SetContinuousStates)(Comp, const double *, size_t);
    Status (*GetDerivatives)(Comp, double *, size_t);
    Status (*GetEventIndicators)(Comp, double *, size_t);
    Status (*GetContinuousStates)(Comp, double *, size_t);
    Status (*GetNominalsOfContinuousStates)(Comp, double *, size_t);
} F;

#ifdef _WIN32
static HMODULE lib;
static void *sym(const char *n) { return (void *)GetProcAddress(lib, n); }
static int open_lib(const char *p) { return (lib = LoadLibraryA(p)) != NULL; }
static double now(void) {
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return (double)c.QuadPart / (double)f.QuadPart;
}
#else
static void *lib;
static void *sym(const char *n) { return dlsym(lib, n); }
static int open_lib(const char *p) { return (lib = dlopen(p, RTLD_NOW | RTLD_LOCAL)) != NULL; }
static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}
#endif

static const char *ALL_FUNCTIONS[] = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep", "fmi2SetTime",
    "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2GetEventIndicators",
    "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates"};

/* Numbers from the command line and the XML, correctly rounded on both platforms (msvcrt's own
 * strtod is not; mingw-w64's is). */
static double num(const char *s) {
#ifdef _WIN32
    return __mingw_strtod(s, NULL);
#else
    return strtod(s, NULL);
#endif
}

static int failures;
#define CHECK(cond, ...)                                                                       \
    do {                                                                                       \
        if (!(cond)) {                                                                         \
            fprintf(stderr, "FAIL (master.c:%d) %s: ", __LINE__, #cond);                       \
            fprintf(stderr, __VA_ARGS__);                                                      \
            fprintf(stderr, "\n");                                                             \
            failures++;                                                                        \
        }                                                                                      \
    } while (0)

static void load(const char *path) {
    if (!open_lib(path)) {
        fprintf(stderr, "master: cannot load %s\n", path);
        exit(2);
    }
    for (size_t i = 0; i < sizeof ALL_FUNCTIONS / sizeof *ALL_FUNCTIONS; i++)
        CHECK(sym(ALL_FUNCTIONS[i]) != NULL, "%s is not exported", ALL_FUNCTIONS[i]);
#define L(n) *(void **)&F.n = sym("fmi2" #n)
    L(GetVersion); L(GetTypesPlatform); L(SetDebugLogging); L(Instantiate); L(FreeInstance);
    L(SetupExperiment); L(EnterInitializationMode); L(ExitInitializationMode); L(Terminate);
    L(Reset); L(GetReal); L(GetInteger); L(GetBoolean); L(SetReal); L(SetInteger);
    L(SetBoolean); L(GetFMUstate); L(SetFMUstate); L(FreeFMUstate); L(SerializedFMUstateSize);
    L(SerializeFMUstate); L(DeSerializeFMUstate); L(GetDirectionalDerivative);
    L(SetRealInputDerivatives); L(GetRealOutputDerivatives); L(DoStep); L(GetRealStatus);
    L(GetBooleanStatus); L(EnterEventMode); L(NewDiscreteStates); L(EnterContinuousTimeMode);
    L(CompletedIntegratorStep); L(SetTime); L(SetContinuousStates); L(GetDerivatives);
    L(GetEventIndicators); L(GetContinuousStates); L(GetNominalsOfContinuousStates);
#undef L
    if (failures) exit(1);
}

/* ------------------------------------------------------------------------------ transcript */
static void hex(double x) {
    uint64_t b;
    memcpy(&b, &x, 8);
    printf(" %016llx", (unsigned long long)b);
}

static char last_msg[8192];
static int saw_at_extended;
static void logger(void *env, const char *name, Status s, const char *cat, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(last_msg, sizeof last_msg, fmt, ap);
    va_end(ap);
    CHECK(env == (void *)&last_msg, "componentEnvironment passed back unchanged");
    CHECK(cat != NULL && name != NULL, "category and instance name are never NULL");
    printf("log %s [%d] %s: %s\n", name, s, cat, last_msg);
    if (!strcmp(cat, "logEvents") && strstr(last_msg, "AtExtended")) saw_at_extended = 1;
}
static Callbacks CB = {logger, calloc, free, NULL, last_msg};

/* A call's status into the transcript, checked against the expected one. */
#define EXPECT(call, want)                                                                     \
    do {                                                                                       \
        Status s_ = (call);                                                                    \
        printf("%s = %d\n", #call, s_);                                                        \
        CHECK(s_ == (want), "status %d, expected %d", s_, (want));                             \
    } while (0)
#define LOGGED(text) CHECK(strstr(last_msg, text) != NULL, "last log message: %s", last_msg)

/* ------------------------------------------------------------------------------ modelDescription */
typedef struct {
    char name[128], causality[32], type[16];
    Vr vr;
    int state; /* 1-based index of the state variable of a derivative, 0 otherwise */
} Var;
static Var vars[1024];
static int nvars, nx, nz;
static int state_var[256]; /* state k -> 0-based index into vars */
static char guid[128];
static double de_start, de_stop = 1, de_tol = 1e-6, de_step = 1e-3;

static int attr(const char *tag, const char *end, const char *key, char *out, size_t n) {
    char pat[64];
    snprintf(pat, sizeof pat, " %s=\"", key);
    const char *p = strstr(tag, pat);
    if (!p || p > end) return 0;
    p += strlen(pat);
    const char *q = strchr(p, '"');
    size_t len = (size_t)(q - p) < n - 1 ? (size_t)(q - p) : n - 1;
    memcpy(out, p, len);
    out[len] = 0;
    return 1;
}

static void read_xml(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "master: cannot open %s\n", path);
        exit(2);
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *x = malloc(n + 1), buf[128];
    if (fread(x, 1, n, f) != (size_t)n) exit(2);
    x[n] = 0;
    fclose(f);
    char *root = strstr(x, "<fmiModelDescription");
    attr(root, strchr(root, '>'), "guid", guid, sizeof guid);
    if (attr(root, strchr(root, '>'), "numberOfEventIndicators", buf, sizeof buf)) nz = atoi(buf);
    char *de = strstr(x, "<DefaultExperiment");
    if (de) {
        char *e = strchr(de, '>');
        if (attr(de, e, "startTime", buf, sizeof buf)) de_start = num(buf);
        if (attr(de, e, "stopTime", buf, sizeof buf)) de_stop = num(buf);
        if (attr(de, e, "tolerance", buf, sizeof buf)) de_tol = num(buf);
        if (attr(de, e, "stepSize", buf, sizeof buf)) de_step = num(buf);
    }
    for (char *p = strstr(x, "<ScalarVariable"); p; p = strstr(p + 1, "<ScalarVariable")) {
        Var *v = &vars[nvars++];
        char *e = strchr(p, '>');
        attr(p, e, "name", v->name, sizeof v->name);
        attr(p, e, "causality", v->causality, sizeof v->causality);
        if (attr(p, e, "valueReference", buf, sizeof buf)) v->vr = (Vr)strtoul(buf, NULL, 10);
        char *t = strchr(e, '<') + 1;
        size_t k = strcspn(t, " />");
        memcpy(v->type, t, k < 15 ? k : 15);
        char *te = strchr(t, '>');
        if (attr(t - 1, te, "derivative", buf, sizeof buf)) v->state = atoi(buf);
    }
    char *d = strstr(x, "<Derivatives>"), *de_end = d ? strstr(d, "</Derivatives>") : NULL;
    for (char *p = d; p && (p = strstr(p + 1, "<Unknown")) && p < de_end;) {
        attr(p, strchr(p, '>'), "index", buf, sizeof buf);
        state_var[nx++] = vars[atoi(buf) - 1].state - 1;
    }
    free(x);
}

static Var *var(const char *name) {
    for (int i = 0; i < nvars; i++)
        if (!strcmp(vars[i].name, name)) return &vars[i];
    fprintf(stderr, "master: no variable %s in modelDescription.xml\n", name);
    exit(2);
}
static Vr vr(const char *name) { return var(name)->vr; }
static int state_index(const char *name) {
    for (int k = 0; k < nx; k++)
        if (!strcmp(vars[state_var[k]].name, name)) return k;
    fprintf(stderr, "master: %s is not a continuous state\n", name);
    exit(2);
}

static Vr outs[256];
static int nouts;
static void collect_outputs(void) {
    for (int i = 0; i < nvars; i++)
        if (!strcmp(vars[i].causality, "output") && !strcmp(vars[i].type, "Real"))
            outs[nouts++] = vars[i].vr;
}

static double get1(Comp c, const char *name) {
    Vr r = vr(name);
    double v = NAN;
    CHECK(F.GetReal(c, &r, 1, &v) == OK, "GetReal %s", name);
    return v;
}
static Status set1(Comp c, const char *name, double v) {
    Vr r = vr(name);
    return F.SetReal(c, &r, 1, &v);
}

/* ------------------------------------------------------------------------------ runs */
typedef struct {
    const char *name;
    double value, t, from, to;
    int is_step;
} Setting;
static Setting settings[256];
static int nsettings;
static double stop = NAN, step = NAN;
typedef struct {
    const char *name;
    double value, tol;
} Expectation;
static Expectation expects[32];
static int nexpects;

static void parse_run_args(int argc, char **argv) {
    int positional = 0;
    for (int i = 0; i < argc; i++) {
        char *eq = strchr(argv[i], '=');
        if (argv[i][0] == '?' && eq) { /* ?NAME=VALUE:TOL, checked at the end of the run */
            Expectation *e = &expects[nexpects++];
            *eq = 0;
            e->name = argv[i] + 1;
            char *colon = strchr(eq + 1, ':');
            if (!colon) exit(2);
            e->value = num(eq + 1);
            e->tol = num(colon + 1);
            var(e->name);
            continue;
        }
        if (!eq) {
            if (positional++ == 0) stop = num(argv[i]);
            else step = num(argv[i]);
            continue;
        }
        Setting *s = &settings[nsettings++];
        *eq = 0;
        s->name = argv[i];
        var(s->name);
        if (!strncmp(eq + 1, "step:", 5)) {
            char *a = eq + 6, *b = strchr(a, ':'), *c = b ? strchr(b + 1, ':') : NULL;
            if (!c) exit(2);
            s->is_step = 1;
            s->t = num(a);
            s->from = num(b + 1);
            s->to = num(c + 1);
        } else
            s->value = num(eq + 1);
        printf("set %s", s->name);
        hex(s->value);
        hex(s->t);
        hex(s->from);
        hex(s->to);
        printf("\n");
    }
    if (isnan(stop)) stop = de_stop;
    if (isnan(step)) step = de_step;
}

/* Enumerations and integers while Instantiated, reals in initialization mode. */
static void apply_settings(Comp c, int reals) {
    for (int i = 0; i < nsettings; i++) {
        Var *v = var(settings[i].name);
        int is_real = !strcmp(v->type, "Real");
        if (is_real != reals) continue;
        Status s;
        if (is_real) {
            double x = settings[i].is_step ? settings[i].from : settings[i].value;
            s = F.SetReal(c, &v->vr, 1, &x);
        } else {
            int k = (int)settings[i].value;
            s = !strcmp(v->type, "Boolean") ? F.SetBoolean(c, &v->vr, 1, &k)
                                            : F.SetInteger(c, &v->vr, 1, &k);
        }
        CHECK(s == OK, "setting %s: %s", v->name, last_msg);
    }
}

static void apply_inputs(Comp c, double t) {
    for (int i = 0; i < nsettings; i++)
        if (settings[i].is_step) {
            double x = t >= settings[i].t ? settings[i].to : settings[i].from;
            Vr r = vr(settings[i].name);
            CHECK(F.SetReal(c, &r, 1, &x) == OK, "input %s at %g s", settings[i].name, t);
        }
}

static Comp start_run(const char *name) {
    Comp c = F.Instantiate(name, 1, guid, "file:///tmp/resources", &CB, 0, 0);
    CHECK(c != NULL, "instantiate: %s", last_msg);
    if (!c) exit(1);
    apply_settings(c, 0);
    CHECK(F.SetupExperiment(c, 1, de_tol, de_start, 1, stop) == OK, "setup: %s", last_msg);
    CHECK(F.EnterInitializationMode(c) == OK, "init: %s", last_msg);
    apply_settings(c, 1);
    CHECK(F.ExitInitializationMode(c) == OK, "exit init: %s", last_msg);
    return c;
}

/* Communication steps k0 .. n-1; prints each step's outputs when `print`. */
static void steps(Comp c, long k0, int print) {
    long n = lround((stop - de_start) / step);
    double y[256];
    for (long k = k0; k < n; k++) {
        double t = de_start + k * step;
        apply_inputs(c, t);
        Status s = F.DoStep(c, t, step, 1);
        if (s != OK) {
            CHECK(s == OK, "DoStep at %.17g s: %d, %s", t, s, last_msg);
            return;
        }
        if (print) {
            CHECK(F.GetReal(c, outs, nouts, y) == OK, "GetReal outputs");
            printf("%ld", k + 1);
            for (int i = 0; i < nouts; i++) hex(y[i]);
            printf("\n");
        }
    }
}

static int cmd_run(int print) {
    Comp c = start_run("run");
    steps(c, 0, print);
    fprintf(stderr, "run to %g s: y = %.9g m, v = %.9g m/s, p_A = %.9g Pa\n", stop, get1(c, "y"),
            get1(c, "v"), get1(c, "p_A"));
    for (int i = 0; i < nexpects; i++) {
        double x = get1(c, expects[i].name);
        CHECK(fabs(x - expects[i].value) <= expects[i].tol, "%s = %.9g at %g s, expected %g +- %g",
              expects[i].name, x, stop, expects[i].value, expects[i].tol);
    }
    CHECK(F.Terminate(c) == OK, "terminate");
    F.FreeInstance(c);
    return failures != 0;
}

static int cmd_bench(int repeats) {
    double best = INFINITY, total = 0, y = 0;
    for (int r = 0; r < repeats; r++) {
        double t0 = now();
        Comp c = start_run("bench");
        steps(c, 0, 0);
        y = get1(c, "y");
        F.FreeInstance(c);
        double dt = now() - t0;
        total += dt;
        if (dt < best) best = dt;
    }
    printf("y(end)");
    hex(y);
    printf("\n");
    fprintf(stderr, "bench: %d runs, best %.3f ms, mean %.3f ms per run\n", repeats, best * 1e3,
            total / repeats * 1e3);
    printf("best_ms %.6f\n", best * 1e3);
    return failures != 0;
}

static int cmd_save(double t_save, const char *file) {
    Comp c = start_run("save");
    long k_save = lround((t_save - de_start) / step);
    double stop_all = stop;
    stop = de_start + k_save * step;
    steps(c, 0, 0);
    stop = stop_all;
    State st = NULL;
    size_t n = 0;
    CHECK(F.GetFMUstate(c, &st) == OK, "get state");
    CHECK(F.SerializedFMUstateSize(c, st, &n) == OK, "size");
    unsigned char *b = malloc(n);
    CHECK(F.SerializeFMUstate(c, st, b, n) == OK, "serialize");
    FILE *f = fopen(file, "wb");
    if (!f || fwrite(b, 1, n, f) != n || fclose(f)) {
        fprintf(stderr, "master: cannot write %s\n", file);
        return 2;
    }
    fprintf(stderr, "state at %g s: %zu bytes in %s\n", t_save, n, file);
    steps(c, k_save, 1);
    CHECK(F.FreeFMUstate(c, &st) == OK && st == NULL, "free state");
    F.FreeInstance(c);
    free(b);
    return failures != 0;
}

static int cmd_restore(double t_save, const char *file) {
    FILE *f = fopen(file, "rb");
    if (!f) {
        fprintf(stderr, "master: cannot read %s\n", file);
        return 2;
    }
    static unsigned char b[1 << 22];
    size_t n = fread(b, 1, sizeof b, f);
    fclose(f);
    /* A fresh instance, not initialized: the state carries everything. */
    Comp c = F.Instantiate("restore", 1, guid, "file:///tmp/resources", &CB, 0, 0);
    State st = NULL;
    CHECK(c && F.DeSerializeFMUstate(c, b, n, &st) == OK, "deserialize: %s", last_msg);
    CHECK(F.SetFMUstate(c, st) == OK, "set state: %s", last_msg);
    steps(c, lround((t_save - de_start) / step), 1);
    F.FreeFMUstate(c, &st);
    F.FreeInstance(c);
    return failures != 0;
}

/* ------------------------------------------------------------------------------ protocol */
static Comp ready(const char *name, double u) {
    Comp c = F.Instantiate(name, 1, guid, "file:///tmp/Servo%20Cylinder/resources", &CB, 0, 1);
    CHECK(c != NULL, "instantiate");
    EXPECT(F.SetupExperiment(c, 1, 1e-6, 0.0, 1, 10.0), OK);
    EXPECT(F.EnterInitializationMode(c), OK);
    EXPECT(set1(c, "u", u), OK);
    EXPECT(F.ExitInitializationMode(c), OK);
    return c;
}

static void print_outputs(Comp c, const char *label) {
    double y[256];
    EXPECT(F.GetReal(c, outs, nouts, y), OK);
    printf("%s", label);
    for (int i = 0; i < nouts; i++) hex(y[i]);
    printf("\n");
}

static void run_steps(Comp c, double t0, double h, int n) {
    for (int k = 0; k < n; k++) {
        Status s = F.DoStep(c, t0 + k * h, h, 1);
        if (s != OK) {
            CHECK(s == OK, "DoStep at %.17g: %s", t0 + k * h, last_msg);
            return;
        }
        if (k % 10 == 9) print_outputs(c, "outputs");
    }
}

static void whole_call_sequence(void) {
    printf("== call sequence\n");
    printf("version %s, types platform %s\n", F.GetVersion(), F.GetTypesPlatform());
    CHECK(!strcmp(F.GetVersion(), "2.0"), "fmi2GetVersion");
    CHECK(!strcmp(F.GetTypesPlatform(), "default"), "fmi2GetTypesPlatform");
    Comp c = ready("servo", 0.8);
    const char *cats[] = {"logEvents"};
    EXPECT(F.SetDebugLogging(c, 1, 1, cats), OK);
    run_steps(c, 0.0, 1e-2, 100);
    CHECK(get1(c, "y") == 0.3, "u = 0.8 reaches the extended stop at 0.3 m: y = %.17g", get1(c, "y"));
    CHECK(saw_at_extended, "the mode switch to AtExtended is logged to logEvents");
    double t = 0;
    int term = 7;
    EXPECT(F.GetRealStatus(c, 2, &t), OK);
    EXPECT(F.GetBooleanStatus(c, 3, &term), OK);
    CHECK(fabs(t - 1.0) < 1e-12 && term == 0, "last successful time %g, terminated %d", t, term);
    EXPECT(F.Terminate(c), OK);
    EXPECT(F.Reset(c), OK);
    EXPECT(F.SetupExperiment(c, 1, 1e-6, 0.0, 1, 10.0), OK);
    EXPECT(F.EnterInitializationMode(c), OK);
    CHECK(get1(c, "u") == 0.5, "start value of u after reset");
    EXPECT(F.ExitInitializationMode(c), OK);

    /* Input derivatives: u ramps at 2 /s over each step; the outputs' rates are readable. */
    Vr u = vr("u"), y = vr("y");
    int order = 1;
    double rate = 2.0, dy = NAN;
    EXPECT(set1(c, "u", 0.1), OK);
    EXPECT(F.SetRealInputDerivatives(c, &u, 1, &order, &rate), OK);
    run_steps(c, 0.0, 1e-2, 20);
    EXPECT(F.GetRealOutputDerivatives(c, &y, 1, &order, &dy), OK);
    printf("dy/dt");
    hex(dy);
    printf("\n");
    CHECK(isfinite(dy) && fabs(dy - get1(c, "v")) < 1e-9, "der(y) = v: %g vs %g", dy, get1(c, "v"));
    order = 3;
    EXPECT(F.SetRealInputDerivatives(c, &u, 1, &order, &rate), ERROR);
    EXPECT(F.SetRealInputDerivatives(c, NULL, 1, &order, &rate), ERROR);
    EXPECT(F.Terminate(c), OK);
    F.FreeInstance(c);
    F.FreeInstance(NULL);
}

static void misuse(void) {
    printf("== misuse\n");
    CHECK(F.Instantiate("x", 1, "{00000000-0000-0000-0000-000000000000}", "", &CB, 0, 0) == NULL,
          "wrong GUID accepted");
    LOGGED("GUID");
    CHECK(F.Instantiate("x", 1, guid, NULL, NULL, 0, 0) == NULL, "NULL callbacks accepted");
    CHECK(F.Instantiate("x", 2, guid, "", &CB, 0, 0) == NULL, "fmuType 2 accepted");
    LOGGED("fmuType 2 is neither");
    Callbacks silent = CB;
    silent.logger = NULL;
    Comp c0 = F.Instantiate("quiet", 1, guid, "", &silent, 0, 0);
    CHECK(c0 != NULL, "a NULL logger is tolerated");
    EXPECT(F.DoStep(c0, 0.0, 1e-3, 1), ERROR);
    F.FreeInstance(c0);

    Comp c = F.Instantiate("servo", 1, guid, "", &CB, 0, 1);
    EXPECT(F.DoStep(c, 0.0, 1e-3, 1), ERROR);
    LOGGED("illegal call sequence");
    EXPECT(F.SetupExperiment(c, 1, 1e-6, 0.0, 1, 10.0), OK);
    EXPECT(F.EnterInitializationMode(c), OK);
    double before = get1(c, "p_S");
    Vr two[2] = {vr("u"), vr("p_S")};
    double vals[2] = {0.3, NAN};
    EXPECT(F.SetReal(c, two, 2, vals), ERROR);
    LOGGED("p_S = NaN");
    EXPECT(set1(c, "load.m", -1.0), ERROR);
    LOGGED("load.m = -1 kg is below its minimum 0.001 kg");
    Vr bad = 9999;
    double one = 1.0;
    EXPECT(F.SetReal(c, &bad, 1, &one), ERROR);
    LOGGED("value reference 9999");
    EXPECT(F.SetReal(c, NULL, 1, NULL), ERROR);
    EXPECT(F.GetReal(c, two, 2, NULL), ERROR);
    EXPECT(F.GetReal(c, two, 2, vals), OK);
    CHECK(vals[0] == 0.5 && vals[1] == before, "a refused call changed nothing");
    EXPECT(set1(c, "valve.overlap_PA", 2e-3), OK);
    EXPECT(F.ExitInitializationMode(c), ERROR);
    LOGGED("valve.overlap_PA = 0.002 m must be smaller in magnitude than valve.x_max");
    EXPECT(set1(c, "valve.overlap_PA", 1e-5), OK);
    EXPECT(F.ExitInitializationMode(c), OK);
    EXPECT(set1(c, "y", 0.1), ERROR);
    EXPECT(set1(c, "load.m", 50.0), ERROR);
    EXPECT(set1(c, "u", INFINITY), ERROR);
    EXPECT(F.DoStep(c, 0.5, 1e-3, 1), ERROR);
    EXPECT(F.DoStep(c, 0.0, -1e-3, 1), ERROR);
    EXPECT(F.DoStep(c, 0.0, NAN, 1), ERROR);
    double t = 0;
    for (int k = 0; k < 60; k++) {
        EXPECT(F.DoStep(c, t, 1.0 / 60.0 / 10.0, 1), OK);
        t += 1.0 / 60.0 / 10.0;
    }
    EXPECT(F.DoStep(c, 0.1 * (1.0 + 1e-12), 1e-3, 1), OK);
    EXPECT(F.DoStep(c, 0.101, 20.0, 1), ERROR);
    EXPECT(F.GetDirectionalDerivative(c, NULL, 0, NULL, 0, NULL, NULL), ERROR);
    LOGGED("providesDirectionalDerivative = false");
    Vr ivr[2] = {vr("supply.model"), vr("control.mode")}, ibad = 99;
    int iv[2] = {0, 0}, seven = 7, two_i = 2;
    EXPECT(F.GetInteger(c, ivr, 2, iv), OK);
    printf("integers %d %d\n", iv[0], iv[1]);
    EXPECT(F.GetInteger(c, &ibad, 1, iv), ERROR);
    EXPECT(F.SetInteger(c, ivr, 1, &two_i), ERROR);
    LOGGED("cannot be set");
    const char *nocat[] = {"noSuchCategory"}, *cat[] = {"logEvents"};
    EXPECT(F.SetDebugLogging(c, 1, 1, nocat), ERROR);
    EXPECT(F.SetDebugLogging(c, 1, 1, NULL), ERROR);
    EXPECT(F.SetDebugLogging(c, 1, 1, cat), OK);
    EXPECT(F.DoStep(c, 0.101, 1e-3, 1), OK);
    print_outputs(c, "after misuse");
    F.FreeInstance(c);
    EXPECT(F.DoStep(NULL, 0.0, 1e-3, 1), ERROR);
    EXPECT(F.GetReal(NULL, two, 2, vals), ERROR);

    /* Enumerations are checked before initialization. */
    c = F.Instantiate("servo", 1, guid, "", &CB, 0, 0);
    EXPECT(F.SetInteger(c, ivr, 1, &seven), ERROR);
    LOGGED("supply.model = 7 is not an item of SupplyModel");
    F.FreeInstance(c);
}

static void fmu_state(void) {
    printf("== FMU state\n");
    Comp a = ready("a", 0.7);
    EXPECT(set1(a, "F_ext", 2000.0), OK);
    run_steps(a, 0.0, 1e-3, 500);
    State s = NULL, sb = NULL, badst = NULL;
    EXPECT(F.GetFMUstate(a, &s), OK);
    size_t n = 0;
    EXPECT(F.SerializedFMUstateSize(a, s, &n), OK);
    unsigned char *bytes = malloc(n), *copy = malloc(n);
    EXPECT(F.SerializeFMUstate(a, s, bytes, n), OK);
    printf("state blob: %zu bytes\n", n);
    run_steps(a, 0.5, 1e-3, 500);
    double y_first = get1(a, "y"), p_first = get1(a, "p_A");
    /* Rollback on the same instance continues bit-identically. */
    EXPECT(F.SetFMUstate(a, s), OK);
    run_steps(a, 0.5, 1e-3, 500);
    CHECK(get1(a, "y") == y_first && get1(a, "p_A") == p_first, "rollback continuation differs");
    /* Through bytes into another, uninitialized instance. */
    Comp b = F.Instantiate("b", 1, guid, "", &CB, 0, 0);
    EXPECT(F.DeSerializeFMUstate(b, bytes, n, &sb), OK);
    EXPECT(F.SetFMUstate(b, sb), OK);
    run_steps(b, 0.5, 1e-3, 500);
    CHECK(get1(b, "y") == y_first && get1(b, "p_A") == p_first, "restored continuation differs");
    /* Corrupt blobs are refused; the instance stays usable. */
    memcpy(copy, bytes, n);
    copy[n / 2] ^= 0x10;
    EXPECT(F.DeSerializeFMUstate(b, copy, n, &badst), ERROR);
    LOGGED("checksum");
    EXPECT(F.DeSerializeFMUstate(b, bytes, n - 3, &badst), ERROR);
    EXPECT(F.DeSerializeFMUstate(b, bytes, 0, &badst), ERROR);
    EXPECT(F.DeSerializeFMUstate(b, NULL, n, &badst), ERROR);
    uint64_t x = 0x2545F4914F6CDD1Dull;
    for (size_t i = 0; i < n; i++) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        copy[i] = (unsigned char)x;
    }
    EXPECT(F.DeSerializeFMUstate(b, copy, n, &badst), ERROR);
    memcpy(copy, bytes, n);
    copy[8] = 99;
    EXPECT(F.DeSerializeFMUstate(b, copy, n, &badst), ERROR);
    LOGGED("format version 99");
    CHECK(badst == NULL, "a refused blob gave a state");
    EXPECT(F.SetFMUstate(b, NULL), ERROR);
    EXPECT(F.SetFMUstate(b, (State)&x), ERROR);
    EXPECT(F.SerializedFMUstateSize(b, NULL, &n), ERROR);
    run_steps(b, 1.0, 1e-3, 10);
    EXPECT(F.FreeFMUstate(a, &s), OK);
    CHECK(s == NULL, "freed state pointer cleared");
    EXPECT(F.FreeFMUstate(b, &sb), OK);
    F.FreeInstance(a);
    F.FreeInstance(b);
    free(bytes);
    free(copy);
}

static void model_exchange(void) {
    printf("== model exchange\n");
    double x[256], dx[256], z[256], zp[256], out = 0, one = 1.0, nan_ = NAN;
    Comp c = F.Instantiate("me", 0, guid, "", &CB, 0, 0);
    CHECK(c != NULL, "ME instance");
    EXPECT(F.SetTime(c, 0.0), ERROR);
    LOGGED("fmi2SetTime: illegal call sequence");
    EXPECT(F.GetDerivatives(c, dx, nx), ERROR);
    EXPECT(F.GetNominalsOfContinuousStates(c, x, nx), OK);
    EXPECT(F.DoStep(c, 0.0, 1e-3, 1), ERROR);
    LOGGED("a CoSimulation function");
    EXPECT(F.SetupExperiment(c, 1, 1e-6, 0.0, 1, 10.0), OK);
    EXPECT(F.EnterInitializationMode(c), OK);
    EXPECT(F.GetContinuousStates(c, x, nx), OK);
    int iy = state_index("piston.y"), iv = state_index("piston.v");
    CHECK(x[iy] == 0.1, "piston.y = cylinder.y_start");
    EXPECT(F.ExitInitializationMode(c), OK);
    EXPECT(F.SetContinuousStates(c, x, nx), ERROR);
    LOGGED("not allowed in state EventMode");
    EXPECT(F.NewDiscreteStates(c, NULL), ERROR);
    LOGGED("fmi2EventInfo is NULL");
    EventInfo info = {0};
    EXPECT(F.NewDiscreteStates(c, &info), OK);
    EXPECT(F.EnterContinuousTimeMode(c), OK);
    EXPECT(F.NewDiscreteStates(c, &info), ERROR);
    EXPECT(F.GetDerivatives(c, dx, 3), ERROR);
    LOGGED("nx = 3 does not match");
    EXPECT(F.GetDerivatives(c, NULL, nx), ERROR);
    EXPECT(F.GetEventIndicators(c, z, nz - 1), ERROR);
    EXPECT(F.SetContinuousStates(c, NULL, nx), ERROR);
    EXPECT(F.SetContinuousStates(c, x, nx + 1), ERROR);
    EXPECT(F.GetNominalsOfContinuousStates(c, NULL, nx), ERROR);
    EXPECT(F.GetContinuousStates(c, x, nx), OK);
    memcpy(dx, x, sizeof x);
    dx[iv] = NAN;
    EXPECT(F.SetContinuousStates(c, dx, nx), ERROR);
    LOGGED("piston.v = NaN");
    EXPECT(F.SetTime(c, INFINITY), ERROR);
    LOGGED("time = inf s must be finite");
    Vr state_vr = vars[state_var[iy]].vr, der_y = 0, v_vr = vars[state_var[iv]].vr, u = vr("u");
    for (int i = 0; i < nvars; i++)
        if (vars[i].state == state_var[iy] + 1) der_y = vars[i].vr;
    EXPECT(F.SetReal(c, &state_vr, 1, &one), ERROR);
    LOGGED("cannot be set");
    EXPECT(set1(c, "u", 0.4), OK);
    EXPECT(F.GetDirectionalDerivative(c, &u, 1, &state_vr, 1, &one, &out), ERROR);
    EXPECT(F.GetDirectionalDerivative(c, &der_y, 1, &state_vr, 1, &nan_, &out), ERROR);
    EXPECT(F.GetDirectionalDerivative(c, &der_y, 1, &state_vr, 1, NULL, &out), ERROR);
    EXPECT(F.GetDirectionalDerivative(c, &der_y, 1, &v_vr, 1, &one, &out), OK);
    CHECK(fabs(out - 1.0) < 1e-9, "d der(piston.y) / d piston.v = 1: %g", out);
    int enter = 7, stop_ = 7;
    EXPECT(F.CompletedIntegratorStep(c, 1, NULL, &stop_), ERROR);
    EXPECT(F.CompletedIntegratorStep(c, 1, &enter, &stop_), OK);
    EXPECT(F.Terminate(c), OK);
    EXPECT(F.GetDerivatives(c, dx, nx), OK);
    EXPECT(F.SetTime(c, 0.1), ERROR);
    EXPECT(F.Reset(c), OK);
    F.FreeInstance(c);

    /* Forward Euler with event handling at each sign change of an indicator: the default
     * inputs drive the piston to the extended stop, as the co-simulation run does. */
    c = F.Instantiate("me", 0, guid, "", &CB, 0, 0);
    EXPECT(F.SetupExperiment(c, 1, 1e-6, 0.0, 1, 2.0), OK);
    EXPECT(F.EnterInitializationMode(c), OK);
    EXPECT(F.ExitInitializationMode(c), OK);
    EXPECT(F.NewDiscreteStates(c, &info), OK);
    EXPECT(F.EnterContinuousTimeMode(c), OK);
    EXPECT(F.GetEventIndicators(c, zp, nz), OK);
    double h = 2e-5, t = 0, impact = -1;
    int events = 0, bad = 0;
    for (long k = 0; t < 1.1 - 1e-12; k++) {
        bad |= F.GetContinuousStates(c, x, nx) | F.GetDerivatives(c, dx, nx);
        for (int i = 0; i < nx; i++) x[i] += h * dx[i];
        t += h;
        bad |= F.SetTime(c, t) | F.SetContinuousStates(c, x, nx) | F.GetEventIndicators(c, z, nz);
        int crossed = 0;
        for (int i = 0; i < nz; i++) crossed |= (z[i] > 0) != (zp[i] > 0);
        if (crossed) {
            events++;
            bad |= F.EnterEventMode(c) | F.NewDiscreteStates(c, &info);
            CHECK(info.new_discrete_states_needed == 0, "one call settles");
            bad |= F.EnterContinuousTimeMode(c) | F.GetEventIndicators(c, z, nz);
            printf("event %d at", events);
            hex(t);
            printf(" values changed %d\n", info.values_changed);
            if (get1(c, "y") == 0.3 && impact < 0) impact = t;
        }
        memcpy(zp, z, sizeof z);
        if (k % 5000 == 4999) {
            printf("x(%ld)", k + 1);
            for (int i = 0; i < nx; i++) hex(x[i]);
            printf("\n");
        }
    }
    CHECK(bad == 0, "a model-exchange call failed: %s", last_msg);
    CHECK(get1(c, "y") == 0.3 && get1(c, "v") == 0.0, "held at the extended stop");
    CHECK(fabs(impact - 1.023645) < 2e-5, "impact at %.9g s (co-simulation: 1.0236454 s)", impact);
    CHECK(events >= 3 && events < 40, "%d events", events);
    fprintf(stderr, "model exchange: Euler run to 1.1 s, %d events, impact at %.7f s\n", events, impact);
    F.FreeInstance(c);
}

int main(int argc, char **argv) {
    if (argc < 4) {
        fprintf(stderr, "usage: master protocol|run|save|restore|bench LIB XML ...\n");
        return 2;
    }
#ifdef _WIN32
    _setmode(_fileno(stdout), _O_BINARY); /* "\n", not "\r\n": transcripts compare byte for byte */
#endif
    setvbuf(stdout, NULL, _IOFBF, 1 << 16);
    read_xml(argv[3]);
    load(argv[2]);
    collect_outputs();
    const char *mode = argv[1];
    int rc;
    if (!strcmp(mode, "protocol")) {
        whole_call_sequence();
        misuse();
        fmu_state();
        model_exchange();
        rc = failures != 0;
    } else if (!strcmp(mode, "run")) {
        parse_run_args(argc - 4, argv + 4);
        rc = cmd_run(1);
    } else if ((!strcmp(mode, "save") || !strcmp(mode, "restore") || !strcmp(mode, "bench")) &&
               argc >= 5) {
        int extra = strcmp(mode, "bench") ? 2 : 1;
        parse_run_args(argc - 4 - extra, argv + 4 + extra);
        rc = !strcmp(mode, "save")      ? cmd_save(num(argv[4]), argv[5])
             : !strcmp(mode, "restore") ? cmd_restore(num(argv[4]), argv[5])
                                        : cmd_bench(atoi(argv[4]));
    } else {
        fprintf(stderr, "master: unknown mode %s\n", mode);
        return 2;
    }
    fflush(stdout);
    if (failures) fprintf(stderr, "master: %d check(s) failed\n", failures);
    return rc;
}
