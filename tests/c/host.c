/* A plain C co-simulation host for HeadModel.fmu, written against the official FMI 2.0
 * headers (fmi2Functions.h, found by the test in fmpy's c-code folder; not copied here).
 * Usage: host <unpacked FMU directory>. Loads binaries/linux64/HeadModel.so with dlopen,
 * resolves all 34 functions, checks the refusals of fmi2Instantiate, runs a force pulse on
 * the 12 mm head, exercises get/set/serialize of the FMU state, illegal calls and
 * fmi2GetString, and exits 0 when every check passed. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static int failures = 0;
static int log_count = 0;
static int env_ok = 1;
static int env_token = 42;

#define CHECK(cond, ...)                                  \
    do {                                                  \
        if (!(cond)) {                                    \
            fprintf(stdout, "FAIL line %d: ", __LINE__);  \
            fprintf(stdout, __VA_ARGS__);                 \
            fprintf(stdout, "\n");                        \
            failures++;                                   \
        }                                                 \
    } while (0)

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    char buf[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    if (env != &env_token) env_ok = 0;
    log_count++;
    printf("log [%s] %s (%d): %s\n", name ? name : "?", category, (int)status, buf);
}

#define FN(name) static name##TYPE *p_##name;
FN(fmi2GetTypesPlatform) FN(fmi2GetVersion) FN(fmi2SetDebugLogging) FN(fmi2Instantiate)
FN(fmi2FreeInstance) FN(fmi2SetupExperiment) FN(fmi2EnterInitializationMode)
FN(fmi2ExitInitializationMode) FN(fmi2Terminate) FN(fmi2Reset) FN(fmi2GetReal)
FN(fmi2GetInteger) FN(fmi2GetBoolean) FN(fmi2GetString) FN(fmi2SetReal) FN(fmi2SetInteger)
FN(fmi2SetBoolean) FN(fmi2SetString) FN(fmi2GetFMUstate) FN(fmi2SetFMUstate)
FN(fmi2FreeFMUstate) FN(fmi2SerializedFMUstateSize) FN(fmi2SerializeFMUstate)
FN(fmi2DeSerializeFMUstate) FN(fmi2GetDirectionalDerivative) FN(fmi2SetRealInputDerivatives)
FN(fmi2GetRealOutputDerivatives) FN(fmi2DoStep) FN(fmi2CancelStep) FN(fmi2GetStatus)
FN(fmi2GetRealStatus) FN(fmi2GetIntegerStatus) FN(fmi2GetBooleanStatus) FN(fmi2GetStringStatus)

static void *lib;
static int resolve(const char *name, void **slot) {
    *slot = dlsym(lib, name);
    if (!*slot) {
        printf("FAIL: symbol %s missing\n", name);
        failures++;
        return 0;
    }
    return 1;
}
#define RESOLVE(name) resolve(#name, (void **)&p_##name)

/* Reads the guid attribute of modelDescription.xml. */
static int read_guid(const char *dir, char *guid, size_t n) {
    char path[4096];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    static char xml[1 << 20];
    size_t len = fread(xml, 1, sizeof xml - 1, f);
    fclose(f);
    xml[len] = 0;
    char *g = strstr(xml, "guid=\"");
    if (!g) return 0;
    g += 6;
    char *e = strchr(g, '"');
    if (!e || (size_t)(e - g) >= n) return 0;
    memcpy(guid, g, (size_t)(e - g));
    guid[e - g] = 0;
    return 1;
}

enum {
    VR_ELEMENT_SIZE = 1, VR_LABEL_VOLUME = 15, VR_FORCE_Y = 21, VR_HEAD_VEL_Y = 34,
    VR_IMPACT_VEL_Y = 43, VR_TIME_STEP = 47, VR_STEPS = 50, VR_THREADS = 14,
    VR_MAX_P = 45, VR_ENERGY = 49
};

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s <unpacked FMU dir>\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    char so[4096], uri[4200], guid[128];
    snprintf(so, sizeof so, "%s/binaries/linux64/HeadModel.so", dir);
    lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("FAIL: dlopen %s: %s\n", so, dlerror());
        return 1;
    }
    RESOLVE(fmi2GetTypesPlatform); RESOLVE(fmi2GetVersion); RESOLVE(fmi2SetDebugLogging);
    RESOLVE(fmi2Instantiate); RESOLVE(fmi2FreeInstance); RESOLVE(fmi2SetupExperiment);
    RESOLVE(fmi2EnterInitializationMode); RESOLVE(fmi2ExitInitializationMode);
    RESOLVE(fmi2Terminate); RESOLVE(fmi2Reset); RESOLVE(fmi2GetReal); RESOLVE(fmi2GetInteger);
    RESOLVE(fmi2GetBoolean); RESOLVE(fmi2GetString); RESOLVE(fmi2SetReal);
    RESOLVE(fmi2SetInteger); RESOLVE(fmi2SetBoolean); RESOLVE(fmi2SetString);
    RESOLVE(fmi2GetFMUstate); RESOLVE(fmi2SetFMUstate); RESOLVE(fmi2FreeFMUstate);
    RESOLVE(fmi2SerializedFMUstateSize); RESOLVE(fmi2SerializeFMUstate);
    RESOLVE(fmi2DeSerializeFMUstate); RESOLVE(fmi2GetDirectionalDerivative);
    RESOLVE(fmi2SetRealInputDerivatives); RESOLVE(fmi2GetRealOutputDerivatives);
    RESOLVE(fmi2DoStep); RESOLVE(fmi2CancelStep); RESOLVE(fmi2GetStatus);
    RESOLVE(fmi2GetRealStatus); RESOLVE(fmi2GetIntegerStatus); RESOLVE(fmi2GetBooleanStatus);
    RESOLVE(fmi2GetStringStatus);
    if (failures) return 1;
    CHECK(strcmp(p_fmi2GetVersion(), fmi2Version) == 0, "version %s", p_fmi2GetVersion());
    CHECK(strcmp(p_fmi2GetTypesPlatform(), fmi2TypesPlatform) == 0, "platform");
    CHECK(read_guid(dir, guid, sizeof guid), "guid in modelDescription.xml");
    /* The resources folder as a URI with a trailing slash and a percent-escaped letter. */
    snprintf(uri, sizeof uri, "file://%s/resource%%73/", dir);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, &env_token};

    /* Refusals: NULL with a logged reason. */
    int before = log_count;
    CHECK(p_fmi2Instantiate("h", fmi2CoSimulation, "{wrong}", uri, &cb, fmi2False, fmi2False) == NULL, "wrong GUID accepted");
    CHECK(p_fmi2Instantiate("", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False) == NULL, "empty name accepted");
    CHECK(p_fmi2Instantiate("h", fmi2ModelExchange, guid, uri, &cb, fmi2False, fmi2False) == NULL, "ModelExchange accepted");
    CHECK(log_count == before + 3, "refusals logged: %d", log_count - before);
    p_fmi2FreeInstance(NULL);

    fmi2Component c = p_fmi2Instantiate("head", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2True);
    CHECK(c != NULL, "instantiate");
    if (!c) return 1;
    const char *cats[] = {"logEvents", "logStatusWarning", "logStatusError"};
    CHECK(p_fmi2SetDebugLogging(c, fmi2True, 3, cats) == fmi2OK, "debug logging");
    fmi2ValueReference vr_h = VR_ELEMENT_SIZE, vr_thr = VR_THREADS;
    fmi2Real h = 0.012;
    fmi2Integer threads = 2;
    CHECK(p_fmi2SetReal(c, &vr_h, 1, &h) == fmi2OK, "set element size");
    CHECK(p_fmi2SetInteger(c, &vr_thr, 1, &threads) == fmi2OK, "set threads");
    CHECK(p_fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 0.01) == fmi2OK, "setup");
    CHECK(p_fmi2EnterInitializationMode(c) == fmi2OK, "enter");
    CHECK(p_fmi2ExitInitializationMode(c) == fmi2OK, "exit (meshing)");

    fmi2ValueReference vr_s = VR_LABEL_VOLUME;
    fmi2String s1 = NULL;
    CHECK(p_fmi2GetString(c, &vr_s, 1, &s1) == fmi2OK && s1 && s1[0] == 0, "label volume string");

    fmi2ValueReference vr_f = VR_FORCE_Y;
    fmi2ValueReference outs[5] = {VR_HEAD_VEL_Y, VR_IMPACT_VEL_Y, VR_TIME_STEP, VR_MAX_P, VR_ENERGY};
    fmi2Real y[5];
    const double comm = 1e-4, pi = 3.14159265358979323846;
    double t = 0.0;
    fmi2FMUstate mid = NULL;
    double vmid[5] = {0};
    for (int k = 0; k < 20; k++) {
        fmi2Real f = -3000.0 * sin(pi * (k * comm) / 2e-3);
        if (k == 10) {
            CHECK(p_fmi2GetFMUstate(c, &mid) == fmi2OK && mid, "get state");
        }
        CHECK(p_fmi2SetReal(c, &vr_f, 1, &f) == fmi2OK, "set force");
        CHECK(p_fmi2DoStep(c, t, comm, fmi2True) == fmi2OK, "step %d", k);
        t += comm;
        if (k == 10) CHECK(p_fmi2GetReal(c, outs, 5, vmid) == fmi2OK, "get mid");
    }
    CHECK(p_fmi2GetReal(c, outs, 5, y) == fmi2OK, "get outputs");
    fmi2ValueReference vr_n = VR_STEPS;
    fmi2Integer steps = 0;
    CHECK(p_fmi2GetInteger(c, &vr_n, 1, &steps) == fmi2OK && steps == 2000, "steps %d", steps);
    printf("head v_y %.6e m/s, patch v_y %.6e m/s, dt %.3e s, max p %.4e Pa, energy error %.2e %%\n",
           y[0], y[1], y[2], y[3], y[4]);
    CHECK(y[0] < 0 && vmid[1] < vmid[0] && vmid[0] < 0, "head and patch move along the force");
    CHECK(y[2] == 1e-6, "dt");
    CHECK(y[4] < 1e-3, "energy balance");

    /* Serialize the mid state, deserialize, restore, replay: identical outputs. */
    size_t size = 0;
    CHECK(p_fmi2SerializedFMUstateSize(c, mid, &size) == fmi2OK && size > 100, "size");
    char *blob = malloc(size);
    CHECK(p_fmi2SerializeFMUstate(c, mid, blob, size) == fmi2OK, "serialize");
    fmi2FMUstate back = NULL;
    CHECK(p_fmi2DeSerializeFMUstate(c, blob, size, &back) == fmi2OK && back, "deserialize");
    CHECK(p_fmi2SetFMUstate(c, back) == fmi2OK, "set state");
    t = 10 * comm;
    for (int k = 10; k < 20; k++) {
        fmi2Real f = -3000.0 * sin(pi * (k * comm) / 2e-3);
        p_fmi2SetReal(c, &vr_f, 1, &f);
        CHECK(p_fmi2DoStep(c, k * comm, comm, fmi2True) == fmi2OK, "replay step %d", k);
        if (k == 10) {
            fmi2Real v[5];
            p_fmi2GetReal(c, outs, 5, v);
            CHECK(memcmp(v, vmid, sizeof v) == 0, "replayed mid outputs differ");
        }
    }
    fmi2Real y2[5];
    p_fmi2GetReal(c, outs, 5, y2);
    CHECK(memcmp(y, y2, sizeof y) == 0, "replay differs: %.17g vs %.17g", y[0], y2[0]);
    fmi2FMUstate bad = NULL;
    CHECK(p_fmi2DeSerializeFMUstate(c, blob, size / 2, &bad) == fmi2Error && bad == NULL, "truncated blob accepted");
    free(blob);
    CHECK(p_fmi2SetFMUstate(c, mid) == fmi2OK, "restore after error");

    /* Illegal calls and unsupported functions. */
    CHECK(p_fmi2EnterInitializationMode(c) == fmi2Error, "enter init after init");
    CHECK(p_fmi2SetFMUstate(c, mid) == fmi2OK, "restore");
    fmi2Real nan = NAN;
    CHECK(p_fmi2SetReal(c, &vr_f, 1, &nan) == fmi2Error, "NaN input accepted");
    CHECK(p_fmi2SetFMUstate(c, mid) == fmi2OK, "restore");
    CHECK(p_fmi2SetReal(c, &vr_h, 1, &h) == fmi2Error, "fixed parameter accepted after init");
    CHECK(p_fmi2SetFMUstate(c, mid) == fmi2OK, "restore");
    CHECK(p_fmi2DoStep(c, 0.5, comm, fmi2True) == fmi2Error, "wrong communication point accepted");
    CHECK(p_fmi2SetFMUstate(c, mid) == fmi2OK, "restore");
    CHECK(p_fmi2DoStep(c, 10 * comm + 1e-12, comm - 1e-12, fmi2True) == fmi2OK, "jittered step refused");
    fmi2Boolean term = 1;
    CHECK(p_fmi2GetBooleanStatus(c, fmi2Terminated, &term) == fmi2OK && term == 0, "terminated status");
    fmi2Real lst = -1;
    CHECK(p_fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &lst) == fmi2OK && fabs(lst - 11 * comm) < 1e-12, "last successful time %g", lst);
    CHECK(p_fmi2FreeFMUstate(c, &mid) == fmi2OK && mid == NULL, "free state");
    CHECK(p_fmi2FreeFMUstate(c, &back) == fmi2OK && back == NULL, "free state");
    CHECK(p_fmi2Terminate(c) == fmi2OK, "terminate");
    CHECK(p_fmi2DoStep(c, t, comm, fmi2True) == fmi2Error, "step after terminate");
    CHECK(p_fmi2Reset(c) == fmi2OK, "reset");
    p_fmi2FreeInstance(c);
    CHECK(env_ok, "componentEnvironment not passed through");
    dlclose(lib);
    printf("%s: %d failures, %d log messages\n", failures ? "FAILED" : "OK", failures, log_count);
    return failures ? 1 : 0;
}
