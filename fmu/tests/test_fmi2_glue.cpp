// FMI glue checks against the built HER shared library: instantiation checks, the state machine, null and
// bad arguments, step/time checks, discard at the end of the terrain, FMU states and their serialization,
// the Model Exchange face (states, derivatives, directional derivatives, termination).
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <string>
#include <string_view>
#include <vector>

#include "fmi2/fmi2Functions.h"
#include "variables.hpp"
#include "alloc_count.hpp"
#include "expect.hpp"

namespace {

using her::test::Log;

void logger(fmi2ComponentEnvironment env, fmi2String, fmi2Status, fmi2String category, fmi2String message, ...) {
    char text[2048];
    std::va_list args;
    va_start(args, message);
    std::vsnprintf(text, sizeof text, message, args);
    va_end(args);
    static_cast<Log*>(env)->messages.push_back(std::string(category) + ": " + text);
}

fmi2CallbackFunctions callbacks(Log& log) { return fmi2CallbackFunctions{logger, nullptr, nullptr, nullptr, &log}; }

constexpr fmi2ValueReference vr_of(const char* name) {
    for (const auto& v : her::fmi::kVariables)
        if (std::string_view(v.name) == name) return v.vr;
    return 9999;
}

const fmi2ValueReference kT[2] = {vr_of("T1"), vr_of("T2")};

fmi2Component make(Log& log, const char* resources = nullptr) {
    const fmi2CallbackFunctions cb = callbacks(log);
    return fmi2Instantiate("test", fmi2CoSimulation, her::fmi::kGuid, resources, &cb, fmi2False, fmi2False);
}

double get(fmi2Component c, const char* name) {
    const fmi2ValueReference vr = vr_of(name);
    double v = NAN;
    fmi2GetReal(c, &vr, 1, &v);
    return v;
}

fmi2Status set(fmi2Component c, const char* name, double v) {
    const fmi2ValueReference vr = vr_of(name);
    return fmi2SetReal(c, &vr, 1, &v);
}

fmi2Status start(fmi2Component c) {
    fmi2Status s = fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (s == fmi2OK) s = fmi2EnterInitializationMode(c);
    if (s == fmi2OK) s = fmi2ExitInitializationMode(c);
    return s;
}

void test_instantiate() {
    Log log;
    fmi2CallbackFunctions cb = callbacks(log);
    expect(fmi2Instantiate("a", fmi2CoSimulation, "{wrong}", nullptr, &cb, 0, 0) == nullptr, "wrong GUID refused");
    expect(log.has("GUID"), "wrong GUID logged");
    fmi2Component me = fmi2Instantiate("a", fmi2ModelExchange, her::fmi::kGuid, nullptr, &cb, 0, 0);
    expect(me != nullptr, "ME instantiated");
    fmi2FreeInstance(me);
    expect(fmi2Instantiate("a", static_cast<fmi2Type>(7), her::fmi::kGuid, nullptr, &cb, 0, 0) == nullptr,
           "unknown fmuType refused");
    expect(fmi2Instantiate("a", fmi2CoSimulation, her::fmi::kGuid, nullptr, nullptr, 0, 0) == nullptr,
           "null callbacks refused");
    expect(fmi2Instantiate("a", fmi2CoSimulation, her::fmi::kGuid, "http://x/y", &cb, 0, 0) == nullptr,
           "http resource location refused");
    expect(fmi2Instantiate("a", fmi2CoSimulation, her::fmi::kGuid, "file:///a%zz", &cb, 0, 0) == nullptr,
           "bad percent-encoding refused");
    cb.logger = nullptr;  // no logger: still works, silently
    fmi2Component c = fmi2Instantiate("a", fmi2CoSimulation, her::fmi::kGuid, nullptr, &cb, 0, 0);
    expect(c != nullptr && start(c) == fmi2OK, "instance without logger");
    fmi2FreeInstance(c);
    fmi2FreeInstance(nullptr);
}

void test_resources_percent_decoded() {
    const std::string dir = std::string(TEST_TMP_DIR) + "/res dir";
    std::string cmd = "mkdir -p '" + dir + "'";
    expect(std::system(cmd.c_str()) == 0, "mkdir");
    {
        std::ofstream f(dir + "/flat.csv");
        f << "x,y\n";
        for (int k = 0; k <= 2000; ++k) f << -5.0 + 0.01 * k << ",0\n";
    }
    std::string uri = "file://" + std::string(TEST_TMP_DIR) + "/res%20dir/";
    Log log;
    fmi2Component c = make(log, uri.c_str());
    expect(c != nullptr, "instantiate with percent-encoded resources");
    const fmi2ValueReference kind = vr_of("terrain.kind"), file = vr_of("terrain.file");
    const fmi2Integer three = 3;
    const fmi2String name = "flat.csv";
    expect(fmi2SetInteger(c, &kind, 1, &three) == fmi2OK, "set terrain.kind");
    expect(fmi2SetString(c, &file, 1, &name) == fmi2OK, "set terrain.file");
    expect(start(c) == fmi2OK, "table terrain from the resources folder");
    fmi2String back = nullptr;
    expect(fmi2GetString(c, &file, 1, &back) == fmi2OK && back && std::string(back) == "flat.csv", "get string");
    fmi2FreeInstance(c);
}

void test_lifecycle_and_errors() {
    Log log;
    fmi2Component c = make(log);
    double v = 0.0;
    const fmi2ValueReference m = vr_of("m");
    expect(fmi2GetReal(c, &m, 1, &v) == fmi2Error && log.has("illegal call"), "GetReal in Instantiated is illegal");
    fmi2Reset(c);
    expect(set(c, "terrain.slope", 0.2) == fmi2OK, "set slope");
    expect(fmi2SetupExperiment(c, 0, 0, 0.0, fmi2True, 10.0) == fmi2OK, "setup");
    expect(fmi2EnterInitializationMode(c) == fmi2OK, "enter init");
    const double F_hold = get(c, "F_hold");
    expect(std::fabs(F_hold - 0.5 * 120 * 9.8 * std::sin(std::atan(0.2))) < 1.0, "F_hold lazily computed in init mode");
    expect(fmi2ExitInitializationMode(c) == fmi2OK, "exit init");
    expect(set(c, "m", 100.0) == fmi2Error && log.has("parameter m"), "parameter after init refused");
    fmi2Reset(c);
    start(c);
    expect(fmi2GetReal(c, nullptr, 1, &v) == fmi2Error && log.has("vr[] is a null pointer"), "null vr");
    fmi2Reset(c);
    start(c);
    expect(fmi2GetReal(c, nullptr, 0, nullptr) == fmi2OK, "nvr = 0 with null arrays");
    const fmi2ValueReference bad = 12345;
    expect(fmi2GetReal(c, &bad, 1, &v) == fmi2Error && log.has("unknown value reference 12345"), "bad vr");
    fmi2Reset(c);
    start(c);
    const fmi2ValueReference kind = vr_of("terrain.kind");
    expect(fmi2GetReal(c, &kind, 1, &v) == fmi2Error && log.has("is a Integer, not a Real"), "type mismatch");
    fmi2Reset(c);
    start(c);
    expect(set(c, "T1", NAN) == fmi2Error && log.has("T1 = nan"), "NaN input refused, naming it");
    fmi2Reset(c);
    start(c);
    expect(fmi2DoStep(c, 0.0, 0.0, fmi2True) == fmi2Error && log.has("communicationStepSize"), "zero step");
    fmi2Reset(c);
    start(c);
    expect(fmi2DoStep(c, 0.0, 1e-3, fmi2True) == fmi2OK, "step");
    expect(fmi2DoStep(c, 0.5, 1e-3, fmi2True) == fmi2Error && log.has("does not match"), "time mismatch");
    expect(fmi2DoStep(c, 1e-3, 1e-3, fmi2True) == fmi2Error, "no step in the Error state");
    expect(fmi2Reset(c) == fmi2OK, "reset from Error");
    expect(fmi2EnterInitializationMode(c) == fmi2OK && get(c, "terrain.slope") == 0.0, "reset restores defaults");
    fmi2Reset(c);
    const fmi2String none[] = {"logNothing"};
    expect(fmi2SetDebugLogging(c, fmi2True, 1, none) == fmi2Error && log.has("unknown log category"), "category");
    fmi2Reset(c);
    expect(fmi2EnterEventMode(c) == fmi2Error && log.has("Model Exchange"), "ME function refused by a CS instance");
    fmi2Reset(c);
    start(c);
    fmi2FreeInstance(c);
    expect(fmi2DoStep(nullptr, 0.0, 1e-3, fmi2True) == fmi2Error, "null instance");
}

void test_end_of_terrain_discards() {
    Log log;
    fmi2Component c = make(log);
    set(c, "terrain.x_max", 3.0);
    start(c);
    const double T[2] = {96.0, 96.0};
    fmi2SetReal(c, kT, 2, T);
    double t = 0.0;
    fmi2Status s = fmi2OK;
    for (int k = 0; k < 5000 && s == fmi2OK; ++k) {
        s = fmi2DoStep(c, t, 1e-3, fmi2True);
        if (s == fmi2OK) t += 1e-3;
    }
    expect(s == fmi2Discard && log.has("end of the terrain"), "end of terrain discards with a message");
    fmi2Boolean terminated = fmi2False;
    expect(fmi2GetBooleanStatus(c, fmi2Terminated, &terminated) == fmi2OK && terminated, "terminated status");
    double last = -1.0;
    fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last);
    expect(last >= t && last < t + 1e-3 + 1e-12, "last successful time within the failed step");
    expect(std::isfinite(get(c, "x")), "outputs readable after discard");
    const fmi2ValueReference eot = vr_of("end_of_terrain"), flipped = vr_of("flipped");
    fmi2Boolean flags[2] = {fmi2False, fmi2True};
    const fmi2ValueReference both[2] = {eot, flipped};
    expect(fmi2GetBoolean(c, both, 2, flags) == fmi2OK && flags[0] && !flags[1], "end_of_terrain output latched");
    fmi2FMUstate at_end = nullptr;
    fmi2GetFMUstate(c, &at_end);
    size_t n = 0;
    fmi2SerializedFMUstateSize(c, at_end, &n);
    std::vector<fmi2Byte> bytes(n);
    fmi2SerializeFMUstate(c, at_end, bytes.data(), n);
    fmi2FMUstate back = nullptr;
    expect(fmi2DeSerializeFMUstate(c, bytes.data(), n, &back) == fmi2OK, "state at the end round-trips");
    fmi2FreeFMUstate(c, &at_end);
    fmi2FreeFMUstate(c, &back);
    expect(fmi2Terminate(c) == fmi2OK, "terminate from StepFailed");
    expect(fmi2DoStep(c, last, 1e-3, fmi2True) == fmi2Error, "no step after terminate");
    fmi2FreeInstance(c);
}

void test_fmu_state() {
    Log log;
    fmi2Component c = make(log);
    set(c, "terrain.slope", 0.2);
    start(c);
    const double T[2] = {60.0, 60.0};
    fmi2SetReal(c, kT, 2, T);
    double t = 0.0;
    for (int k = 0; k < 100; ++k, t += 1e-3) fmi2DoStep(c, t, 1e-3, fmi2True);
    fmi2FMUstate state = nullptr;
    expect(fmi2GetFMUstate(c, &state) == fmi2OK && state, "get state");
    for (int k = 0; k < 100; ++k, t += 1e-3) fmi2DoStep(c, t, 1e-3, fmi2True);
    const double x_ref = get(c, "x");
    expect(fmi2SetFMUstate(c, state) == fmi2OK, "set state");
    t = 0.1;
    for (int k = 0; k < 100; ++k, t += 1e-3) fmi2DoStep(c, 0.1 + k * 1e-3, 1e-3, fmi2True);
    expect(get(c, "x") == x_ref, "replay from a state is bit-identical");

    size_t size = 0;
    expect(fmi2SerializedFMUstateSize(c, state, &size) == fmi2OK && size > 64, "serialized size");
    std::vector<fmi2Byte> buf(size);
    expect(fmi2SerializeFMUstate(c, state, buf.data(), size) == fmi2OK, "serialize");
    fmi2FMUstate copy = nullptr;
    expect(fmi2DeSerializeFMUstate(c, buf.data(), size, &copy) == fmi2OK && copy, "deserialize");

    // A fresh instance with other parameters adopts the state (and its parameters).
    Log log2;
    fmi2Component d = make(log2);
    start(d);
    expect(fmi2SetFMUstate(d, copy) == fmi2OK, "state into another instance");
    for (int k = 0; k < 100; ++k) fmi2DoStep(d, 0.1 + k * 1e-3, 1e-3, fmi2True);
    expect(get(d, "x") == x_ref, "deserialized state replays bit-identically in another instance");
    expect(get(d, "terrain.slope") == 0.2, "state carries the parameters");

    fmi2FMUstate junk = nullptr;
    expect(fmi2DeSerializeFMUstate(c, buf.data(), size / 2, &junk) == fmi2Error && log.has("truncated"), "truncated");
    fmi2Reset(c);
    std::vector<fmi2Byte> bad = buf;
    bad[size / 2] ^= 0x5a;
    expect(fmi2DeSerializeFMUstate(c, bad.data(), size, &junk) == fmi2Error && log.has("checksum"), "corrupted");
    fmi2Reset(c);
    expect(fmi2DeSerializeFMUstate(c, buf.data(), 3, &junk) == fmi2Error, "tiny buffer");
    fmi2Reset(c);
    expect(fmi2DeSerializeFMUstate(c, nullptr, size, &junk) == fmi2Error, "null buffer");
    fmi2Reset(c);
    double not_a_state[8] = {0};
    expect(fmi2SetFMUstate(c, not_a_state) == fmi2Error && log.has("not made by this FMU"), "foreign handle");
    fmi2Reset(c);
    expect(fmi2FreeFMUstate(c, &state) == fmi2OK && state == nullptr, "free state");
    expect(fmi2FreeFMUstate(c, &copy) == fmi2OK, "free copy");
    fmi2FreeInstance(c);
    fmi2FreeInstance(d);
}

// Regression (freed FMU state handle read after free): snapshot_from read the tag inside the pointee to
// recognise a handle, so a freed handle was read after `delete` (heap-use-after-free under ASan) and a
// small foreign buffer was read past its end. Handles are now looked up in the library's state table.
void test_freed_fmu_state_handle_is_refused() {
    Log log;
    fmi2Component c = make(log);
    start(c);
    fmi2FMUstate state = nullptr, alias = nullptr;
    expect(fmi2GetFMUstate(c, &state) == fmi2OK && state, "get state");
    alias = state;
    expect(fmi2FreeFMUstate(c, &state) == fmi2OK && state == nullptr, "free state");
    expect(fmi2SetFMUstate(c, alias) == fmi2Error && log.has("already freed"), "a freed handle is refused");
    fmi2Reset(c);
    expect(fmi2FreeFMUstate(c, &alias) == fmi2Error, "a double free is refused");
    fmi2Reset(c);
    size_t size = 0;
    expect(fmi2SerializedFMUstateSize(c, alias, &size) == fmi2Error, "size of a freed handle is refused");
    fmi2Reset(c);
    unsigned char tiny = 0;
    expect(fmi2SetFMUstate(c, &tiny) == fmi2Error, "a 1-byte foreign buffer is refused without reading past it");
    fmi2Reset(c);
    fmi2FMUstate reuse = alias;
    expect(fmi2GetFMUstate(c, &reuse) == fmi2Error, "get into a freed handle is refused");
    fmi2FreeInstance(c);
}

// States the importer did not free are freed with their instance (no leak under ASan/valgrind); a state
// of a freed instance is refused by another instance.
void test_free_instance_frees_its_states() {
    Log la, lb;
    fmi2Component a = make(la), b = make(lb);
    start(a);
    start(b);
    fmi2FMUstate kept = nullptr;
    expect(fmi2GetFMUstate(a, &kept) == fmi2OK, "get state");
    expect(fmi2SetFMUstate(b, kept) == fmi2OK, "a live state of another instance is accepted");
    fmi2FreeInstance(a);
    expect(fmi2SetFMUstate(b, kept) == fmi2Error && lb.has("already freed"), "a state of a freed instance is refused");
    fmi2FreeInstance(b);
}

// fmi2SetReal + fmi2DoStep + fmi2GetReal (all Real outputs) allocate nothing, on every terrain kind (slope,
// sine, table), with changing torques (HIL needs a doStep free of heap allocation).
void test_step_does_not_allocate() {
    const std::string dir = std::string(TEST_TMP_DIR) + "/alloc";
    std::string cmd = "mkdir -p '" + dir + "'";
    expect(std::system(cmd.c_str()) == 0, "mkdir");
    {
        std::ofstream f(dir + "/bumpy.csv");
        f << "x,y\n";
        for (int k = 0; k <= 9000; ++k) {
            const double x = -5.0 + 0.005 * k;
            f << x << "," << 0.08 * std::sin(2.1 * x) + 0.03 * std::sin(7.3 * x) << "\n";
        }
    }
    const std::string uri = "file://" + dir + "/";
    std::vector<fmi2ValueReference> outputs;
    for (const auto& v : her::fmi::kVariables)
        if (v.causality == her::fmi::Causality::output && v.type == her::fmi::VarType::Real) outputs.push_back(v.vr);
    std::vector<double> values(outputs.size());
    const fmi2ValueReference kind = vr_of("terrain.kind"), file = vr_of("terrain.file");
    const char* names[] = {"", "slope", "sine", "table"};
    for (fmi2Integer k_kind = 1; k_kind <= 3; ++k_kind) {
        Log log;
        const long n0 = g_allocations, m0 = g_mallocs;
        fmi2Component c = make(log, uri.c_str());
        if (kCountsMalloc) expect(g_mallocs > m0, "the malloc counter sees the instance's allocations");
        expect(g_allocations > n0, "the operator new counter sees the instance's allocations");
        set(c, "terrain.kind", 0.0);  // (a type error, logged: exercises the error path before the check)
        fmi2Reset(c);
        fmi2SetInteger(c, &kind, 1, &k_kind);
        if (k_kind == 1) set(c, "terrain.slope", 0.2);
        if (k_kind == 2) set(c, "terrain.amplitude", 0.05);
        if (k_kind == 3) {
            const fmi2String name = "bumpy.csv";
            fmi2SetString(c, &file, 1, &name);
        }
        expect(start(c) == fmi2OK, std::string("start on ") + names[k_kind]);
        const long before = g_allocations, before_c = g_mallocs;
        int ok_steps = 0;
        for (int k = 0; k < 1000; ++k) {
            const double T[2] = {20.0 + 0.05 * k, 20.0 + 0.03 * k};
            fmi2SetReal(c, kT, 2, T);
            ok_steps += fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True) == fmi2OK;
            fmi2GetReal(c, outputs.data(), outputs.size(), values.data());
        }
        const long allocated = g_allocations - before, c_allocated = g_mallocs - before_c;
        expect(ok_steps == 1000, std::string("1000 steps on ") + names[k_kind]);
        expect(allocated == 0, std::string("set inputs / doStep / get outputs do not allocate on ") + names[k_kind] +
                                   " (" + std::to_string(allocated) + " operator new)");
        expect(c_allocated == 0, std::string("no malloc/calloc/realloc in the step loop on ") + names[k_kind] + " (" +
                                     std::to_string(c_allocated) + ")");
        fmi2FreeInstance(c);
    }
}

// fmi2SetFMUstate / fmi2GetFMUstate into an existing handle allocate nothing while the parameters are those of
// the state; restoring a state with other parameters re-initializes the plant with the state's.
void test_set_fmu_state_allocation() {
    Log log;
    fmi2Component a = make(log), b = make(log), other = make(log);
    set(other, "terrain.slope", 0.1);
    expect(start(a) == fmi2OK && start(b) == fmi2OK && start(other) == fmi2OK, "three instances");
    const double T[2] = {30.0, 25.0};
    fmi2SetReal(a, kT, 2, T);
    for (int k = 0; k < 200; ++k) fmi2DoStep(a, k * 1e-3, 1e-3, fmi2True);
    fmi2FMUstate s = nullptr;
    expect(fmi2GetFMUstate(a, &s) == fmi2OK && s, "get state");
    // (no expect() inside the measurement: its message strings allocate)
    long n0 = g_allocations, m0 = g_mallocs;
    const fmi2Status set_a = fmi2SetFMUstate(a, s);
    const fmi2Status get_a = fmi2GetFMUstate(a, &s);
    const fmi2Status set_b = fmi2SetFMUstate(b, s);
    const long allocated = g_allocations - n0, c_allocated = g_mallocs - m0;
    expect(set_a == fmi2OK && get_a == fmi2OK && set_b == fmi2OK, "set, get into the same handle, set in b");
    // (g_mallocs counts nothing under a sanitizer)
    expect(allocated == 0 && c_allocated == 0,
           "fmi2SetFMUstate / fmi2GetFMUstate with the same parameters do not allocate (" +
               std::to_string(allocated) + " operator new, " + std::to_string(c_allocated) + " malloc)");
    // A state with other parameters re-initializes the plant with the state's (its terrain vectors keep their
    // capacity, so a terrain of the same size is rebuilt in place) and replays like the original.
    expect(fmi2SetFMUstate(other, s) == fmi2OK && get(other, "terrain.slope") == 0.0, "the state's parameters");
    fmi2SetReal(other, kT, 2, T);
    for (int k = 200; k < 400; ++k) {
        fmi2DoStep(a, k * 1e-3, 1e-3, fmi2True);
        fmi2DoStep(other, k * 1e-3, 1e-3, fmi2True);
    }
    expect(get(other, "x") == get(a, "x") && get(other, "alpha") == get(a, "alpha"),
           "a state restored over other parameters replays bit-identically");
    fmi2FreeFMUstate(a, &s);
    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
    fmi2FreeInstance(other);
}

void test_independent_instances() {
    Log la, lb;
    fmi2Component a = make(la), b = make(lb);
    set(a, "terrain.slope", 0.2);
    start(a);
    start(b);
    for (int k = 0; k < 200; ++k) {
        fmi2DoStep(a, k * 1e-3, 1e-3, fmi2True);
        fmi2DoStep(b, k * 1e-3, 1e-3, fmi2True);
    }
    expect(get(b, "x") == 0.0 && get(a, "x") < 0.0, "instances are independent");
    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
}

}  // namespace

void test_model_exchange() {
    Log log;
    const fmi2CallbackFunctions cb = callbacks(log);
    fmi2Component c = fmi2Instantiate("me", fmi2ModelExchange, her::fmi::kGuid, nullptr, &cb, fmi2False, fmi2False);
    expect(c != nullptr, "ME instance");
    double nominal[6] = {0, 0, 0, 0, 0, 0};
    expect(fmi2GetNominalsOfContinuousStates(c, nominal, 6) == fmi2OK && nominal[0] == 1.0, "nominals");
    expect(set(c, "terrain.slope", 0.2) == fmi2OK && start(c) == fmi2OK, "ME start");
    expect(fmi2DoStep(c, 0.0, 1e-3, fmi2True) == fmi2Error && log.has("illegal call in state EventMode"),
           "no doStep in ME");
    fmi2Reset(c);
    expect(set(c, "terrain.slope", 0.2) == fmi2OK && start(c) == fmi2OK, "ME restart");
    fmi2EventInfo info{};
    info.newDiscreteStatesNeeded = fmi2True;
    expect(fmi2NewDiscreteStates(c, &info) == fmi2OK && !info.newDiscreteStatesNeeded && !info.terminateSimulation,
           "new discrete states");
    expect(fmi2EnterContinuousTimeMode(c) == fmi2OK, "continuous time mode");
    double x[6], dx[6];
    expect(fmi2GetContinuousStates(c, x, 6) == fmi2OK && x[0] == 0.0 && std::fabs(x[2] - std::atan(0.2)) < 0.05,
           "states at rest on the slope");
    expect(fmi2GetContinuousStates(c, x, 5) == fmi2Error && log.has("6 continuous states"), "nx checked");
    fmi2Reset(c);
    set(c, "terrain.slope", 0.2);
    start(c);
    fmi2EnterContinuousTimeMode(c);
    fmi2GetContinuousStates(c, x, 6);
    const double F_hold = get(c, "F_hold");
    const double T[2] = {F_hold * 0.3, F_hold * 0.3};
    expect(fmi2SetReal(c, kT, 2, T) == fmi2OK, "inputs in CT mode");
    expect(fmi2GetDerivatives(c, dx, 6) == fmi2OK, "derivatives");
    double worst = 0.0;
    for (double v : dx) worst = std::fmax(worst, std::fabs(v));
    expect(worst < 1e-6, "at rest, held by F_hold: zero derivatives");
    const fmi2ValueReference der_vx = vr_of("der(vx)");
    expect(std::fabs(get(c, "der(vx)") - dx[3]) < 1e-15 && der_vx == 71, "der(vx) readable by value reference");
    // d der(vx) / d T1 = cos(gamma) / (r m cos(delta)) ~ 1 / (0.3 * 120) along the slope
    const fmi2ValueReference unk[2] = {vr_of("der(vx)"), vr_of("V_L")}, kn[1] = {vr_of("T1")};
    const double seed[1] = {1.0};
    double dd[2] = {0, 0};
    expect(fmi2GetDirectionalDerivative(c, unk, 2, kn, 1, seed, dd) == fmi2OK, "directional derivative");
    expect(std::fabs(dd[0] - std::cos(std::atan(0.2)) / 36.0) < 2e-3 && std::fabs(dd[1]) < 1e-9,
           "d der(vx)/d T1 and d V_L/d T1");
    double again[6];
    fmi2GetDerivatives(c, again, 6);
    expect(std::memcmp(again, dx, sizeof dx) == 0, "directional derivative leaves the state unchanged");
    const fmi2ValueReference bad_known[1] = {vr_of("m")};
    expect(fmi2GetDirectionalDerivative(c, unk, 2, bad_known, 1, seed, dd) == fmi2Error &&
           log.has("neither a continuous state nor an input"), "parameter as known refused");
    fmi2Reset(c);
    set(c, "terrain.slope", 0.2);
    start(c);
    fmi2EnterContinuousTimeMode(c);
    fmi2GetContinuousStates(c, x, 6);
    x[2] = 2.0;  // > 90 deg
    fmi2Boolean enter = fmi2True, stop = fmi2False;
    expect(fmi2SetContinuousStates(c, x, 6) == fmi2OK, "set states");
    expect(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &stop) == fmi2OK && stop && !enter,
           "flip-over terminates the simulation");
    bool flipped_flag = false;
    const fmi2ValueReference flipped = vr_of("flipped");
    fmi2Boolean b = fmi2False;
    flipped_flag = fmi2GetBoolean(c, &flipped, 1, &b) == fmi2OK && b;
    expect(flipped_flag, "flipped output set");
    expect(fmi2Terminate(c) == fmi2OK, "terminate from CT mode");
    // An ME FMU state is not restored into a CS instance.
    fmi2FMUstate st = nullptr;
    expect(fmi2GetFMUstate(c, &st) == fmi2OK, "ME FMU state");
    Log cs_log;
    fmi2Component cs = make(cs_log);
    expect(fmi2SetFMUstate(cs, st) == fmi2Error && cs_log.has("Model Exchange instance"), "ME state refused by CS");
    fmi2FreeFMUstate(c, &st);
    fmi2FreeInstance(cs);
    fmi2FreeInstance(c);
}

/// canInterpolateInputs: zero derivatives step as held inputs (bit for bit), a ramp changes the step, a
/// value set for T1 resets its derivatives, and bad orders, inputs and values are refused.
void test_input_derivatives() {
    Log log;
    fmi2Component held = make(log), ramped = make(log);
    start(held);
    start(ramped);
    const fmi2Real T[2] = {40.0, 40.0};
    fmi2SetReal(held, kT, 2, T);
    fmi2SetReal(ramped, kT, 2, T);
    const fmi2ValueReference vr[6] = {kT[0], kT[1], kT[0], kT[1], kT[0], kT[1]};
    const fmi2Integer order[6] = {1, 1, 2, 2, 3, 3};
    const fmi2Real zero[6] = {}, ramp[6] = {2000.0, -1000.0, 0.0, 0.0, 0.0, 0.0};
    expect(fmi2SetRealInputDerivatives(ramped, vr, 6, order, zero) == fmi2OK, "orders 1..3 taken");
    expect(fmi2DoStep(held, 0.0, 1e-3, fmi2True) == fmi2OK && fmi2DoStep(ramped, 0.0, 1e-3, fmi2True) == fmi2OK,
           "step");
    expect(get(held, "vx") == get(ramped, "vx") && get(held, "omega") == get(ramped, "omega"),
           "zero derivatives: the held step bit for bit");
    expect(fmi2SetRealInputDerivatives(ramped, vr, 2, order, ramp) == fmi2OK, "a ramp");
    fmi2DoStep(held, 1e-3, 1e-3, fmi2True);
    fmi2DoStep(ramped, 1e-3, 1e-3, fmi2True);
    expect(get(held, "vx") != get(ramped, "vx"), "a ramp changes the step");
    expect(get(ramped, "T1") == 40.0, "the input keeps the value set");
    const fmi2Integer four = 4;
    expect(fmi2SetRealInputDerivatives(ramped, kT, 1, &four, ramp) == fmi2Error && log.has("highest"),
           "order 4 refused");
    fmi2FreeInstance(ramped);
    ramped = make(log);
    start(ramped);
    const fmi2ValueReference m = vr_of("m");
    expect(fmi2SetRealInputDerivatives(ramped, &m, 1, order, ramp) == fmi2Error && log.has("not a Real input"),
           "a parameter refused");
    fmi2Reset(ramped);
    start(ramped);
    const fmi2Real nan[1] = {NAN};
    expect(fmi2SetRealInputDerivatives(ramped, kT, 1, order, nan) == fmi2Error, "a NaN derivative refused");
    fmi2FreeInstance(ramped);
    fmi2FreeInstance(held);
}

int main() {
    test_instantiate();
    test_resources_percent_decoded();
    test_lifecycle_and_errors();
    test_end_of_terrain_discards();
    test_fmu_state();
    test_set_fmu_state_allocation();
    test_independent_instances();
    test_freed_fmu_state_handle_is_refused();
    test_free_instance_frees_its_states();
    test_step_does_not_allocate();
    test_model_exchange();
    test_input_derivatives();
    if (failures == 0) std::printf("all FMI glue checks passed\n");
    return failures == 0 ? 0 : 1;
}
