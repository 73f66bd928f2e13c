// FMI 3.0 glue checks against the built FMI 3.0 HER shared library (build/cmake/fmi3/HER.so): instantiation,
// the state machine, the FMI 3.0 types (Float64, Int32, Boolean, String, the independent variable time, the
// types without variables), nValues checks, fmi3Discard at the end of the terrain with the latched flag and
// DoStep's outputs, FMU states (round trip, serialization across instances, allocation behaviour of
// fmi3GetFMUState/fmi3SetFMUState), and the Model Exchange face (derivatives, directional = adjoint).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>
#include <string_view>
#include <vector>

#include "fmi3/fmi3Functions.h"
#include "variables.hpp"
#include "alloc_count.hpp"
#include "expect.hpp"

namespace {

using her::test::Log;

void logger(fmi3InstanceEnvironment env, fmi3Status, fmi3String category, fmi3String message) {
    static_cast<Log*>(env)->messages.push_back(std::string(category) + ": " + message);
}

constexpr fmi3ValueReference vr_of(const char* name) {
    for (const auto& v : her::fmi::kVariables)
        if (std::string_view(v.name) == name) return v.vr;
    return 9999;
}

const fmi3ValueReference kT[2] = {vr_of("T1"), vr_of("T2")};

fmi3Instance make_cs(Log& log, const char* token = her::fmi::kInstantiationToken) {
    return fmi3InstantiateCoSimulation("test", token, nullptr, fmi3False, fmi3False, fmi3False, fmi3False, nullptr,
                                       0, &log, logger, nullptr);
}

fmi3Instance make_me(Log& log) {
    return fmi3InstantiateModelExchange("me", her::fmi::kInstantiationToken, nullptr, fmi3False, fmi3False, &log,
                                        logger);
}

double get(fmi3Instance c, const char* name) {
    const fmi3ValueReference vr = vr_of(name);
    double v = NAN;
    fmi3GetFloat64(c, &vr, 1, &v, 1);
    return v;
}

fmi3Status set(fmi3Instance c, const char* name, double v) {
    const fmi3ValueReference vr = vr_of(name);
    return fmi3SetFloat64(c, &vr, 1, &v, 1);
}

fmi3Status start(fmi3Instance c, double t0 = 0.0) {
    fmi3Status s = fmi3EnterInitializationMode(c, fmi3False, 0.0, t0, fmi3False, 0.0);
    if (s == fmi3OK) s = fmi3ExitInitializationMode(c);
    return s;
}

struct StepResult {
    fmi3Status status;
    bool event, terminate, early;
    double last;
};

StepResult step(fmi3Instance c, double t, double h) {
    StepResult r{};
    fmi3Boolean e = true, term = true, early = true;
    r.status = fmi3DoStep(c, t, h, fmi3True, &e, &term, &early, &r.last);
    r.event = e, r.terminate = term, r.early = early;
    return r;
}

void test_instantiate_and_types() {
    Log log;
    expect(make_cs(log, "{wrong}") == nullptr && log.has("instantiationToken"), "a wrong token is refused");
    expect(fmi3InstantiateScheduledExecution("s", her::fmi::kInstantiationToken, nullptr, fmi3False, fmi3False, &log,
                                             logger, nullptr, nullptr, nullptr) == nullptr &&
               log.has("ScheduledExecution"),
           "no Scheduled Execution");
    fmi3Instance c = make_cs(log);
    expect(c != nullptr, "instantiate CS");
    expect(std::strcmp(fmi3GetVersion(), "3.0") == 0, "version 3.0");
    double v = 0.0;
    const fmi3ValueReference m = vr_of("m");
    expect(fmi3GetFloat64(c, &m, 1, &v, 1) == fmi3Error && log.has("illegal call in state Instantiated"),
           "GetFloat64 in Instantiated is illegal");
    fmi3Reset(c);
    const fmi3ValueReference kind = vr_of("terrain.kind");
    const fmi3Int32 bad_kind = 7, sine = 2;
    expect(fmi3SetInt32(c, &kind, 1, &bad_kind, 1) == fmi3Error && log.has("is not a terrain kind"),
           "terrain kind 7 refused at once (plant validate)");
    fmi3Reset(c);
    expect(fmi3SetInt32(c, &kind, 1, &sine, 1) == fmi3OK, "terrain kind 2");
    expect(set(c, "terrain.amplitude", 0.05) == fmi3OK, "amplitude");
    const double two[2] = {1.0, 2.0};
    expect(fmi3SetFloat64(c, kT, 2, two, 3) == fmi3Error && log.has("nValues = 3"), "nValues must match");
    fmi3Reset(c);
    expect(fmi3SetInt32(c, &kind, 1, &sine, 1) == fmi3OK, "terrain kind 2 again");
    expect(start(c, 0.5) == fmi3OK, "start at t = 0.5");
    const fmi3ValueReference time_vr = her::fmi::kTimeVr;
    expect(fmi3GetFloat64(c, &time_vr, 1, &v, 1) == fmi3OK && v == 0.5, "the independent variable time");
    expect(fmi3SetFloat64(c, &time_vr, 1, &v, 1) == fmi3Error && log.has("cannot be set"), "time is not settable");
    fmi3Reset(c);
    expect(start(c) == fmi3OK, "start after reset");
    fmi3Int32 k = 0;
    expect(fmi3GetInt32(c, &kind, 1, &k, 1) == fmi3OK && k == 1, "reset restores the default kind");
    fmi3Boolean flag = true;
    const fmi3ValueReference flipped = vr_of("flipped");
    expect(fmi3GetBoolean(c, &flipped, 1, &flag, 1) == fmi3OK && !flag, "Boolean output");
    fmi3String file = nullptr;
    const fmi3ValueReference file_vr = vr_of("terrain.file");
    expect(fmi3GetString(c, &file_vr, 1, &file, 1) == fmi3OK && file && *file == '\0', "String parameter");
    float f32 = 0.0f;
    expect(fmi3GetFloat32(c, &m, 1, &f32, 1) == fmi3Error && log.has("is a Float64, not a Float32"),
           "no Float32 variables");
    fmi3Reset(c);
    expect(start(c) == fmi3OK, "start");
    expect(fmi3GetInt64(c, nullptr, 0, nullptr, 0) == fmi3OK, "no values, no error");
    expect(fmi3EnterConfigurationMode(c) == fmi3Error && log.has("structural"), "no configuration mode");
    fmi3Reset(c);
    expect(fmi3EnterEventMode(c) == fmi3Error && log.has("Model Exchange"), "ME function refused by CS");
    fmi3FreeInstance(c);
    fmi3FreeInstance(nullptr);
}

void test_end_of_terrain_discards() {
    Log log;
    fmi3Instance c = make_cs(log);
    expect(set(c, "terrain.x_max", 3.0) == fmi3OK && start(c) == fmi3OK, "short terrain");
    const double T[2] = {60.0, 60.0};
    fmi3SetFloat64(c, kT, 2, T, 2);
    StepResult r{};
    int k = 0;
    for (; k < 20000; ++k) {
        r = step(c, k * 1e-3, 1e-3);
        if (r.status != fmi3OK) break;
        expect(!r.terminate && !r.event && !r.early, "DoStep's outputs on an ordinary step");
    }
    expect(r.status == fmi3Discard && r.terminate && log.has("end of the terrain"), "end of terrain: fmi3Discard");
    expect(r.last > (k - 1) * 1e-3 && r.last <= k * 1e-3 + 1e-3, "lastSuccessfulTime inside the step");
    fmi3Boolean end = false;
    const fmi3ValueReference eot = vr_of("end_of_terrain");
    expect(fmi3GetBoolean(c, &eot, 1, &end, 1) == fmi3OK && end, "end_of_terrain latched");
    expect(step(c, r.last, 1e-3).status == fmi3Error, "no step after the run ended");
    fmi3FreeInstance(c);
}

void test_fmu_state_and_allocation() {
    Log log;
    fmi3Instance a = make_cs(log), b = make_cs(log);
    expect(start(a) == fmi3OK && start(b) == fmi3OK, "two instances");
    const double T[2] = {30.0, 25.0};
    fmi3SetFloat64(a, kT, 2, T, 2);
    for (int k = 0; k < 300; ++k) step(a, k * 1e-3, 1e-3);
    fmi3FMUState s = nullptr;
    expect(fmi3GetFMUState(a, &s) == fmi3OK && s, "get state");
    for (int k = 300; k < 600; ++k) step(a, k * 1e-3, 1e-3);
    const double x_ref = get(a, "x");

    // A state handed back is reused: getting and setting it again allocates nothing (same parameters).
    // (no expect() inside the measurement: its message strings allocate)
    const long n0 = g_allocations, m0 = g_mallocs;
    const fmi3Status set_a = fmi3SetFMUState(a, s);
    const fmi3Status get_a = fmi3GetFMUState(a, &s);
    const fmi3Status set_b = fmi3SetFMUState(b, s);  // another instance with the same parameters
    const long allocated = g_allocations - n0, c_allocated = g_mallocs - m0;
    expect(set_a == fmi3OK && get_a == fmi3OK && set_b == fmi3OK, "set, get into the same handle, set in b");
    expect(allocated == 0 && c_allocated == 0,
           "fmi3SetFMUState / fmi3GetFMUState on an existing handle do not allocate (" + std::to_string(allocated) +
               " operator new, " + std::to_string(c_allocated) + " malloc)");
    for (int k = 300; k < 600; ++k) step(a, k * 1e-3, 1e-3);
    expect(get(a, "x") == x_ref, "restored state replays bit-identically");
    fmi3SetFloat64(b, kT, 2, T, 2);
    for (int k = 300; k < 600; ++k) step(b, k * 1e-3, 1e-3);
    expect(get(b, "x") == x_ref, "the state replays bit-identically in another instance");

    size_t size = 0;
    expect(fmi3SerializedFMUStateSize(a, s, &size) == fmi3OK && size > 64, "serialized size");
    std::vector<fmi3Byte> buf(size);
    expect(fmi3SerializeFMUState(a, s, buf.data(), size) == fmi3OK, "serialize");
    fmi3FMUState copy = nullptr;
    expect(fmi3DeserializeFMUState(b, buf.data(), size, &copy) == fmi3OK && copy, "deserialize in b");
    expect(fmi3SetFMUState(b, copy) == fmi3OK, "set the deserialized state");
    for (int k = 300; k < 600; ++k) step(b, k * 1e-3, 1e-3);
    expect(get(b, "x") == x_ref, "deserialized state replays bit-identically");
    buf[buf.size() / 2] ^= 0x55;
    fmi3FMUState junk = nullptr;
    expect(fmi3DeserializeFMUState(b, buf.data(), size, &junk) == fmi3Error && log.has("checksum"), "corrupted");
    fmi3Reset(b);
    expect(fmi3FreeFMUState(b, &copy) == fmi3OK && copy == nullptr, "free");
    expect(fmi3FreeFMUState(a, &s) == fmi3OK, "free");
    fmi3FreeInstance(a);
    fmi3FreeInstance(b);
}

void test_model_exchange() {
    Log log;
    fmi3Instance c = make_me(log);
    expect(c != nullptr, "instantiate ME");
    expect(set(c, "terrain.slope", 0.2) == fmi3OK && start(c) == fmi3OK, "ME start in Event Mode");
    size_t nx = 0, nz = 9;
    expect(fmi3GetNumberOfContinuousStates(c, &nx) == fmi3OK && nx == 6, "6 states");
    expect(fmi3GetNumberOfEventIndicators(c, &nz) == fmi3OK && nz == 13, "13 event indicators");
    double z[13] = {};
    expect(fmi3GetEventIndicators(c, z, 13) == fmi3OK && z[0] > 0.0 && z[6] > 0.0 && z[1] > 0.0,
           "event indicators at rest on the slope: both wheels in contact, suspensions loaded");
    fmi3Boolean need = true, term = true, nom = true, val = true, next = true;
    double next_time = 1.0;
    expect(fmi3UpdateDiscreteStates(c, &need, &term, &nom, &val, &next, &next_time) == fmi3OK && !need && !term &&
               !nom && !val && !next,
           "update discrete states: nothing to do");
    expect(fmi3EnterContinuousTimeMode(c) == fmi3OK, "continuous-time mode");
    double x[6], dx[6];
    expect(fmi3GetContinuousStates(c, x, 6) == fmi3OK, "states");
    expect(fmi3GetContinuousStateDerivatives(c, dx, 5) == fmi3Error && log.has("6 continuous states"), "nx checked");
    const double T[2] = {40.0, 30.0};
    fmi3SetFloat64(c, kT, 2, T, 2);
    expect(fmi3GetContinuousStateDerivatives(c, dx, 6) == fmi3OK && dx[0] == x[3], "der(x) = vx");
    fmi3ValueReference unknown[6], known[8];
    for (int i = 0; i < 6; ++i) unknown[i] = her::fmi::kDerivativeVr[i], known[i] = her::fmi::kStateVr[i];
    known[6] = kT[0], known[7] = kT[1];
    double J[6][8], Ja[6][8];
    for (int k = 0; k < 8; ++k) {
        double seed[8] = {0}, col[6];
        seed[k] = 1.0;
        expect(fmi3GetDirectionalDerivative(c, unknown, 6, known, 8, seed, 8, col, 6) == fmi3OK, "directional");
        for (int i = 0; i < 6; ++i) J[i][k] = col[i];
    }
    for (int i = 0; i < 6; ++i) {
        double seed[6] = {0}, row[8];
        seed[i] = 1.0;
        expect(fmi3GetAdjointDerivative(c, unknown, 6, known, 8, seed, 6, row, 8) == fmi3OK, "adjoint");
        for (int k = 0; k < 8; ++k) Ja[i][k] = row[k];
    }
    bool same = true;
    for (int i = 0; i < 6; ++i)
        for (int k = 0; k < 8; ++k) same = same && J[i][k] == Ja[i][k];
    expect(same, "adjoint rows are the transposed directional columns");
    expect(J[0][3] == 1.0 && J[1][4] == 1.0 && J[2][5] == 1.0, "der(x)/d vx = 1");
    double s1[6];
    expect(fmi3GetDirectionalDerivative(c, unknown, 6, known, 8, s1, 6, s1, 6) == fmi3Error &&
               log.has("nSeed = 6"),
           "nSeed must equal nKnowns");
    fmi3Reset(c);
    expect(start(c) == fmi3OK && fmi3EnterContinuousTimeMode(c) == fmi3OK, "restart");
    fmi3Boolean enter = true, stop = true;
    expect(fmi3CompletedIntegratorStep(c, fmi3True, &enter, &stop) == fmi3OK && !enter && !stop,
           "completed integrator step");
    fmi3FMUState st = nullptr;
    expect(fmi3GetFMUState(c, &st) == fmi3OK, "ME state");
    Log cs_log;
    fmi3Instance cs = make_cs(cs_log);
    expect(fmi3SetFMUState(cs, st) == fmi3Error && cs_log.has("Model Exchange instance"), "ME state refused by CS");
    fmi3FreeFMUState(c, &st);
    fmi3FreeInstance(cs);
    fmi3FreeInstance(c);
}

}  // namespace

int main() {
    test_instantiate_and_types();
    test_end_of_terrain_discards();
    test_fmu_state_and_allocation();
    test_model_exchange();
    if (failures) std::printf("%d check(s) failed\n", failures);
    else std::printf("all FMI 3.0 glue checks passed\n");
    return failures ? 1 : 0;
}
