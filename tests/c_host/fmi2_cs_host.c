/* A minimal FMI 2.0 co-simulation host in C, as fmuCheck or a C++ master loads an FMU: dlopen the
 * binary, instantiate, set Real inputs, read Real outputs, step, free, dlclose, exit.
 *
 * usage: fmi2_cs_host UNZIPPED_DIR MODEL_ID GUID STEPS VR=VALUE... -- OUT_VR...
 * Prints each output as "vr value" (%.17g) after the last step; exit status 0 on success. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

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

#define LOAD(name)                                                             \
    name##TYPE* name = (name##TYPE*)dlsym(lib, #name);                         \
    if (!name) { fprintf(stderr, "missing symbol %s\n", #name); return 3; }

int main(int argc, char** argv) {
    if (argc < 5) { fprintf(stderr, "usage: %s DIR MODEL_ID GUID STEPS VR=VALUE... -- OUT_VR...\n", argv[0]); return 2; }
    char path[4096], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(resources, sizeof resources, "file://%s/resources", argv[1]);
    void* lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 4; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2DoStep)
    LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    const int logging = getenv("HOST_LOGGING") != NULL;
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], resources, &cb, fmi2False, logging);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 5; }
    int steps = atoi(argv[4]), i = 5, rc = 0;
    const double h = 1.0 / 1024;
    /* like fmuCheck: on a failing call, still terminate, free the instance and unload the library */
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) { rc = 6; goto done; }
    if (fmi2EnterInitializationMode(c) > fmi2Warning) { rc = 6; goto done; }
    for (; i < argc && strcmp(argv[i], "--") != 0; ++i) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        const char* eq = strchr(argv[i], '=');
        fmi2Real v = eq ? strtod(eq + 1, NULL) : 0.0;
        if (fmi2SetReal(c, &vr, 1, &v) > fmi2Warning) { rc = 7; goto done; }
    }
    if (fmi2ExitInitializationMode(c) > fmi2Warning) { rc = 6; goto done; }
    for (int k = 0; k < steps; ++k)
        if (fmi2DoStep(c, k * h, h, fmi2True) > fmi2Warning) { rc = 8; goto done; }
    for (++i; i < argc; ++i) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        fmi2Real v;
        if (fmi2GetReal(c, &vr, 1, &v) > fmi2Warning) { rc = 9; goto done; }
        printf("%u %.17g\n", (unsigned)vr, v);
    }
    fmi2Terminate(c);
done:
    fmi2FreeInstance(c);
    dlclose(lib);
    fflush(stdout);
    return rc;
}
