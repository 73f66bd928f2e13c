/* A closed loop of two FMI 2.0 co-simulation FMUs in C, as a C++ master on Linux or Windows loads
 * them: load each binary (dlopen / LoadLibrary), instantiate, set start values, then per step copy the
 * plant's outputs to the controller's inputs, step the controller, copy its outputs to the plant's
 * inputs and step the plant (Gauss-Seidel, her-cosim's default coupling). Builds natively (gcc, -ldl)
 * and with MinGW-w64 for Windows (the win64 test runs it under Wine).
 *
 * usage: fmi2_loop_host PLATFORM STEPS H  PLANT_DIR PLANT_ID PLANT_GUID  CTRL_DIR CTRL_ID CTRL_GUID
 *                       [SET...] -- LINK... -- LINK... -- OUT_VR...
 *   PLATFORM   binaries/ folder: linux64 (.so) or win64 (.dll); DIR: the unzipped FMU (absolute path,
 *              on Windows a drive path such as Z:/tmp/x)
 *   SET        pr:VR=REAL, pi:VR=INT, ps:VR=STRING (plant), cr:/ci:/cs: (controller) start values
 *   LINKs      first group: plant output VR:controller input VR; second: controller output VR:plant input VR
 *              (Real; bVR:VR for a Boolean)
 * Prints one line per step, t and the plant's OUT_VRs (%.17g); exit status 0 on success. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Lib;
static Lib lib_open(const char* path) { return LoadLibraryA(path); }
static void* lib_sym(Lib lib, const char* name) { return (void*)GetProcAddress(lib, name); }
static void lib_close(Lib lib) { FreeLibrary(lib); }
#define LIB_SUFFIX ".dll"
#else
#include <dlfcn.h>
typedef void* Lib;
static Lib lib_open(const char* path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void* lib_sym(Lib lib, const char* name) { return dlsym(lib, name); }
static void lib_close(Lib lib) { dlclose(lib); }
#define LIB_SUFFIX ".so"
#endif

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

typedef struct {
    Lib lib;
    fmi2Component c;
    fmi2InstantiateTYPE* instantiate;
    fmi2SetupExperimentTYPE* setup;
    fmi2EnterInitializationModeTYPE* enter_init;
    fmi2ExitInitializationModeTYPE* exit_init;
    fmi2SetRealTYPE* set_real;
    fmi2SetIntegerTYPE* set_integer;
    fmi2SetStringTYPE* set_string;
    fmi2GetRealTYPE* get_real;
    fmi2GetBooleanTYPE* get_boolean;
    fmi2SetBooleanTYPE* set_boolean;
    fmi2DoStepTYPE* do_step;
    fmi2TerminateTYPE* terminate;
    fmi2FreeInstanceTYPE* free_instance;
} Fmu;

static int load(Fmu* f, const char* platform, const char* dir, const char* id, const char* guid) {
    char path[4096], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/%s/%s%s", dir, platform, id, LIB_SUFFIX);
    /* file:///Z:/tmp/x/resources on Windows, file:///tmp/x/resources elsewhere */
    snprintf(resources, sizeof resources, "file://%s%s/resources", dir[0] == '/' ? "" : "/", dir);
    f->lib = lib_open(path);
    if (!f->lib) { fprintf(stderr, "cannot load %s\n", path); return 4; }
#define SYM(field, name)                                                        \
    if (!(*(void**)&f->field = lib_sym(f->lib, #name))) {                       \
        fprintf(stderr, "%s: missing symbol %s\n", path, #name);                \
        return 3;                                                               \
    }
    SYM(instantiate, fmi2Instantiate) SYM(setup, fmi2SetupExperiment)
    SYM(enter_init, fmi2EnterInitializationMode) SYM(exit_init, fmi2ExitInitializationMode)
    SYM(set_real, fmi2SetReal) SYM(set_integer, fmi2SetInteger) SYM(set_string, fmi2SetString)
    SYM(get_real, fmi2GetReal) SYM(get_boolean, fmi2GetBoolean) SYM(set_boolean, fmi2SetBoolean)
    SYM(do_step, fmi2DoStep) SYM(terminate, fmi2Terminate)
    SYM(free_instance, fmi2FreeInstance)
#undef SYM
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    f->c = f->instantiate(id, fmi2CoSimulation, guid, resources, &cb, fmi2False, getenv("HOST_LOGGING") != NULL);
    if (!f->c) { fprintf(stderr, "%s: fmi2Instantiate failed\n", id); return 5; }
    if (f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) return 6;
    return f->enter_init(f->c) > fmi2Warning ? 6 : 0;
}

static int set_start(Fmu* f, char kind, const char* spec) {
    fmi2ValueReference vr = (fmi2ValueReference)strtoul(spec, NULL, 10);
    const char* eq = strchr(spec, '=');
    if (!eq) return 2;
    if (kind == 'r') { fmi2Real v = strtod(eq + 1, NULL); return f->set_real(f->c, &vr, 1, &v) > fmi2Warning; }
    if (kind == 'i') { fmi2Integer v = atoi(eq + 1); return f->set_integer(f->c, &vr, 1, &v) > fmi2Warning; }
    if (kind == 's') { fmi2String v = eq + 1; return f->set_string(f->c, &vr, 1, &v) > fmi2Warning; }
    return 2;
}

enum { MAXN = 256 };
/* Links from one FMU's outputs to another's inputs: Real and Boolean value references. */
typedef struct {
    fmi2ValueReference src[MAXN], dst[MAXN], bsrc[MAXN], bdst[MAXN];
    size_t n, nb;
} Links;

static int copy(Fmu* from, Fmu* to, const Links* l) {
    fmi2Real r[MAXN];
    fmi2Boolean b[MAXN];
    if (l->n && (from->get_real(from->c, l->src, l->n, r) > fmi2Warning ||
                 to->set_real(to->c, l->dst, l->n, r) > fmi2Warning))
        return 1;
    if (l->nb && (from->get_boolean(from->c, l->bsrc, l->nb, b) > fmi2Warning ||
                  to->set_boolean(to->c, l->bdst, l->nb, b) > fmi2Warning))
        return 1;
    return 0;
}

int main(int argc, char** argv) {
    if (argc < 10) { fprintf(stderr, "usage: see tests/c_host/fmi2_loop_host.c\n"); return 2; }
    const char* platform = argv[1];
    const int steps = atoi(argv[2]);
    const double h = strtod(argv[3], NULL);
    Fmu plant, ctrl;
    int rc = load(&plant, platform, argv[4], argv[5], argv[6]);
    if (rc == 0) rc = load(&ctrl, platform, argv[7], argv[8], argv[9]);
    if (rc) return rc;
    int i = 10;
    for (; i < argc && strcmp(argv[i], "--") != 0; ++i) {
        Fmu* f = argv[i][0] == 'p' ? &plant : &ctrl;
        if (strlen(argv[i]) < 3 || argv[i][2] != ':' || set_start(f, argv[i][1], argv[i] + 3)) {
            fprintf(stderr, "bad start value %s\n", argv[i]);
            return 7;
        }
    }
    static Links links[2];
    fmi2ValueReference out[MAXN];
    size_t n_out = 0;
    for (int g = 0; g < 2; ++g)
        for (++i; i < argc && strcmp(argv[i], "--") != 0; ++i) {
            Links* l = &links[g];
            const int boolean = argv[i][0] == 'b';
            char* colon;
            const fmi2ValueReference a = (fmi2ValueReference)strtoul(argv[i] + boolean, &colon, 10);
            const fmi2ValueReference d = (fmi2ValueReference)strtoul(colon + 1, NULL, 10);
            if ((boolean ? l->nb : l->n) == MAXN) { fprintf(stderr, "too many links\n"); return 2; }
            if (boolean) { l->bsrc[l->nb] = a; l->bdst[l->nb++] = d; }
            else { l->src[l->n] = a; l->dst[l->n++] = d; }
        }
    for (++i; i < argc && n_out < MAXN; ++i) out[n_out++] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
    fmi2Real buf[MAXN];
    if (plant.exit_init(plant.c) > fmi2Warning || ctrl.exit_init(ctrl.c) > fmi2Warning) return 6;
    for (int k = 0; k < steps && rc == 0; ++k) {
        const double t = k * h;
        if (copy(&plant, &ctrl, &links[0]) || ctrl.do_step(ctrl.c, t, h, fmi2True) > fmi2Warning ||
            copy(&ctrl, &plant, &links[1]) || plant.do_step(plant.c, t, h, fmi2True) > fmi2Warning) {
            rc = 8;
            break;
        }
        if (plant.get_real(plant.c, out, n_out, buf) > fmi2Warning) { rc = 9; break; }
        printf("%.17g", t + h);
        for (size_t j = 0; j < n_out; ++j) printf(",%.17g", buf[j]);
        putchar('\n');
    }
    plant.terminate(plant.c);
    ctrl.terminate(ctrl.c);
    plant.free_instance(plant.c);
    ctrl.free_instance(ctrl.c);
    lib_close(ctrl.lib);
    lib_close(plant.lib);
    fflush(stdout);
    return rc;
}
