// HERControl.so through its FMI 2.0 API (linked directly): direct feedthrough before fmi2DoStep, both laws,
// parameters, refusals (wrong GUID, bad law, fixed parameter after initialization, Model out of range), two
// independent instances, FMU state and its serialisation, and no heap allocation on the step path (set
// inputs, get outputs, doStep).
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstdint>
#include <cstring>
#include <string>

#include "alloc_count.hpp"
#include "expect.hpp"
#include "fmi2/fmi2Functions.h"
#include "fmi2/variables.hpp"

namespace {

std::string last_message;

void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String message, ...) {
    char text[1024];
    std::va_list args;
    va_start(args, message);
    std::vsnprintf(text, sizeof text, message, args);
    va_end(args);
    last_message = text;
}

const fmi2CallbackFunctions kCallbacks = {logger, std::calloc, std::free, nullptr, nullptr};

fmi2Component make(const char* name, const char* guid = her::control::fmi::kGuid) {
    return fmi2Instantiate(name, fmi2CoSimulation, guid, "file:///tmp", &kCallbacks, fmi2False, fmi2False);
}

/// The level-ground case of test_control_laws: Fs = 500 N per wheel, Vd = 1 m/s -> T = 44.1 N m each.
void set_level(fmi2Component c) {
    const fmi2ValueReference vr[] = {17, 18, 19, 20, 21, 22, 24, 25, 26, 28};
    const fmi2Real v[] = {0.0, 0.0, 0.0, -0.005, 0.0, 0.0, -0.005, 0.0, 0.0, 1.0};
    expect(fmi2SetReal(c, vr, 10, v) == fmi2OK, "set the inputs");
    const fmi2ValueReference cvr[] = {23, 27};
    const fmi2Boolean cv[] = {fmi2True, fmi2True};
    expect(fmi2SetBoolean(c, cvr, 2, cv) == fmi2OK, "set the contacts");
}

void test_feedthrough_and_laws() {
    fmi2Component c = make("drtc");
    expect(c != nullptr, "instantiate");
    expect(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "setup");
    expect(fmi2EnterInitializationMode(c) == fmi2OK && fmi2ExitInitializationMode(c) == fmi2OK, "initialize");
    set_level(c);
    const fmi2ValueReference out[] = {29, 30, 33, 48};
    fmi2Real y[4] = {};
    expect(fmi2GetReal(c, out, 4, y) == fmi2OK, "get the outputs before doStep");
    expect(std::fabs(y[0] - 44.1) < 1e-9 && std::fabs(y[1] - 44.1) < 1e-9 && y[2] == 0.0 && y[3] == 0.0,
           "DRTC on level ground: 44.1 N m each, segment, no fault");
    expect(fmi2DoStep(c, 0.0, 1e-3, fmi2True) == fmi2OK, "doStep");
    const fmi2ValueReference mu = 12;
    const fmi2Real half = 0.25;
    expect(fmi2SetReal(c, &mu, 1, &half) == fmi2Error, "a fixed parameter is refused after initialization");
    expect(last_message.find("fixed") != std::string::npos, "and the log says why: " + last_message);
    fmi2FreeInstance(c);

    fmi2Component t = make("tvc");
    const fmi2ValueReference law = her::control::fmi::kLawVr;
    const fmi2String tvc = "tvc";
    expect(fmi2SetString(t, &law, 1, &tvc) == fmi2OK, "law = tvc");
    const fmi2String bad = "pid";
    expect(fmi2SetString(t, &law, 1, &bad) == fmi2Error && last_message.find("drtc or tvc") != std::string::npos,
           "law = pid is refused: " + last_message);
    fmi2FreeInstance(t);
    t = make("tvc");
    expect(fmi2SetString(t, &law, 1, &tvc) == fmi2OK, "law = tvc again");
    fmi2EnterInitializationMode(t);
    fmi2ExitInitializationMode(t);
    set_level(t);
    expect(fmi2GetReal(t, out, 4, y) == fmi2OK && std::fabs(y[0] - 44.1) < 1e-9 && std::isnan(y[2]),
           "TVC: 44.1 N m, case nan");
    fmi2FreeInstance(t);
}

void test_refusals() {
    expect(make("x", "{00000000-0000-0000-0000-000000000000}") == nullptr, "a wrong GUID is refused");
    expect(last_message.find("does not match") != std::string::npos, "with a message: " + last_message);
    fmi2Component c = make("bad-mu");
    const fmi2ValueReference mu = 12;
    const fmi2Real zero = 0.0;
    expect(fmi2SetReal(c, &mu, 1, &zero) == fmi2OK, "mu = 0 can be set before initialization");
    fmi2EnterInitializationMode(c);
    expect(fmi2ExitInitializationMode(c) == fmi2Error && last_message.find("mu") != std::string::npos,
           "but initialization refuses it: " + last_message);
    expect(fmi2DoStep(c, 0.0, 1e-3, fmi2True) == fmi2Error, "an instance in error refuses doStep");
    expect(fmi2Reset(c) == fmi2OK, "reset leaves the error state");
    fmi2FreeInstance(c);
}

/// The instance layer's checks (fmu_base): foreign handles, null arrays, non-finite numbers, illegal calls,
/// the status queries; a call that returns fmi2Error leaves the instance in the Error state.
void test_base_checks() {
    unsigned char not_an_instance[64] = {};
    expect(fmi2Reset(not_an_instance) == fmi2Error && fmi2Reset(nullptr) == fmi2Error,
           "a foreign or null handle is refused");
    fmi2Component c = make("checks");
    expect(fmi2DoStep(c, 0.0, 1e-3, fmi2True) == fmi2Error &&
               last_message == "fmi2DoStep: illegal call in state Instantiated",
           "doStep before initialization is illegal: " + last_message);
    expect(fmi2EnterInitializationMode(c) == fmi2Error, "and leaves the instance in the Error state");
    fmi2Reset(c);
    expect(fmi2SetupExperiment(c, fmi2False, 0.0, NAN, fmi2False, 0.0) == fmi2Error &&
               last_message.find("startTime = nan is not finite") != std::string::npos,
           "a NaN start time is refused: " + last_message);
    fmi2Reset(c);
    const fmi2ValueReference vd = her::control::fmi::kVdVr;
    const fmi2Real inf = INFINITY;
    expect(fmi2SetReal(c, &vd, 1, &inf) == fmi2Error && last_message.find("Vd = inf is not finite") != std::string::npos,
           "a non-finite Vd is refused: " + last_message);
    fmi2Reset(c);
    fmi2Boolean b = fmi2False;
    expect(fmi2GetBoolean(c, nullptr, 1, &b) == fmi2Error &&
               last_message.find("vr[] is a null pointer") != std::string::npos,
           "a null value-reference array is refused: " + last_message);
    fmi2Reset(c);
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    expect(fmi2DoStep(c, 0.0, 1e-3, fmi2True) == fmi2OK, "a step");
    fmi2Real t = 0.0;
    expect(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) == fmi2OK && t == 1e-3, "last successful time 1 ms");
    fmi2Boolean terminated = fmi2True;
    expect(fmi2GetBooleanStatus(c, fmi2Terminated, &terminated) == fmi2OK && terminated == fmi2False,
           "a control law never terminates the run");
    fmi2Status st = fmi2OK;
    expect(fmi2GetStatus(c, fmi2DoStepStatus, &st) == fmi2Discard &&
               last_message.find("is not available") != std::string::npos,
           "another status kind is not available: " + last_message);
    expect(fmi2DoStep(c, 1e-3, 1e-3, fmi2True) == fmi2OK, "fmi2Discard leaves the instance usable");
    fmi2FreeInstance(c);
}

void test_instances_independent() {
    fmi2Component a = make("a"), b = make("b");
    const fmi2ValueReference tb = her::control::fmi::kTieBreakVr;
    const fmi2String paper = "paper";
    fmi2SetString(a, &tb, 1, &paper);
    for (fmi2Component c : {a, b}) {
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        set_level(c);
    }
    const fmi2ValueReference F1 = 34;
    fmi2Real fa = 0, fb = 0;
    fmi2GetReal(a, &F1, 1, &fa);
    fmi2GetReal(b, &F1, 1, &fb);
    expect(std::fabs(fa - 44.0) < 1e-9 && std::fabs(fb - 147.0) < 1e-9, "paper (44 N) beside utilisation (147 N)");
    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
}

void test_step_does_not_allocate() {
    const long before_instantiate = g_mallocs;
    for (const char* law : {"drtc", "tvc"}) {
        fmi2Component c = make(law);
        if (kCountsMalloc) expect(g_mallocs > before_instantiate, "the counter sees fmi2Instantiate's calloc");
        const fmi2ValueReference lvr = her::control::fmi::kLawVr;
        fmi2SetString(c, &lvr, 1, &law);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        const fmi2ValueReference in[] = {17, 18, 19, 20, 21, 22, 24, 25, 26, 28};
        const fmi2ValueReference cvr[] = {23, 27};
        fmi2ValueReference out[2 + her::control::kNumDiagnostics];
        for (std::uint32_t i = 0; i < 2 + her::control::kNumDiagnostics; ++i) out[i] = her::control::fmi::kT1Vr + i;
        fmi2Real y[2 + her::control::kNumDiagnostics];
        int bad = 0;
        const long before = g_mallocs;
        for (int k = 0; k < 1000; ++k) {  // every branch: contact loss, vertices, the segment, a sensor fault
            const double u = k / 1000.0;
            const fmi2Real v[] = {u, 0.2 * u - 0.1, 0.3 - u, -0.005 * u, 0.01, 0.05 - u * 0.1, -0.004, -0.01,
                                  k % 97 == 0 ? NAN : 0.02, 4.0 * u - 1.0};
            const fmi2Boolean cv[] = {k % 7 != 0, k % 11 != 0};
            bad += fmi2SetReal(c, in, 10, v) != fmi2OK;
            bad += fmi2SetBoolean(c, cvr, 2, cv) != fmi2OK;
            bad += fmi2GetReal(c, out, 2 + her::control::kNumDiagnostics, y) != fmi2OK;
            bad += fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True) != fmi2OK;
        }
        const long allocated = g_mallocs - before;
        expect(bad == 0, std::string(law) + ": every step call returned fmi2OK");
        if (kCountsMalloc)
            expect(allocated == 0, std::string(law) + ": 1000 steps allocated " + std::to_string(allocated) + " times");
        fmi2FreeInstance(c);
    }
}


/// FMU state: a saved state restores the inputs and the time exactly (the outputs are recomputed from them),
/// its serialised bytes restore it in another instance, and foreign states or bytes are refused.
void test_fmu_state() {
    fmi2Component c = make("state");
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    set_level(c);
    const fmi2ValueReference out[] = {29, 30};
    fmi2Real before[2] = {}, after[2] = {}, other[2] = {};
    fmi2GetReal(c, out, 2, before);
    fmi2FMUstate s = nullptr;
    expect(fmi2GetFMUstate(c, &s) == fmi2OK && s != nullptr, "get the state");
    expect(fmi2DoStep(c, 0.0, 1e-3, fmi2True) == fmi2OK, "doStep");
    const fmi2ValueReference vd = her::control::fmi::kVdVr;
    const fmi2Real fast = 3.0;
    fmi2SetReal(c, &vd, 1, &fast);
    fmi2GetReal(c, out, 2, other);
    expect(other[0] != before[0], "another Vd gives other torques");
    expect(fmi2SetFMUstate(c, s) == fmi2OK, "set the state");
    fmi2GetReal(c, out, 2, after);
    fmi2Real t = -1;
    fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t);
    expect(after[0] == before[0] && after[1] == before[1] && t == 0.0, "the torques and time of the state");
    size_t n = 0;
    expect(fmi2SerializedFMUstateSize(c, s, &n) == fmi2OK && n > 0, "serialised size");
    std::string bytes(n, '\0');
    expect(fmi2SerializeFMUstate(c, s, bytes.data(), n) == fmi2OK, "serialise");
    fmi2Component d = make("copy");
    fmi2EnterInitializationMode(d);
    fmi2ExitInitializationMode(d);
    fmi2FMUstate s2 = nullptr;
    expect(fmi2DeSerializeFMUstate(d, bytes.data(), n, &s2) == fmi2OK && fmi2SetFMUstate(d, s2) == fmi2OK,
           "deserialise into another instance");
    fmi2GetReal(d, out, 2, other);
    expect(other[0] == before[0] && other[1] == before[1], "the other instance gives the same torques");
    bytes[0] ^= 1;
    fmi2FMUstate bad = nullptr;
    expect(fmi2DeSerializeFMUstate(d, bytes.data(), n, &bad) == fmi2Error && bad == nullptr,
           "altered bytes are refused: " + last_message);
    fmi2Reset(d);
    expect(fmi2DeSerializeFMUstate(d, bytes.data(), n - 1, &bad) == fmi2Error, "short bytes are refused");
    fmi2Reset(d);
    expect(fmi2FreeFMUstate(c, &s) == fmi2OK && s == nullptr && fmi2FreeFMUstate(d, &s2) == fmi2OK, "free");
    fmi2FreeInstance(c);
    fmi2FreeInstance(d);
}

}  // namespace

int main() {
    test_feedthrough_and_laws();
    test_refusals();
    test_base_checks();
    test_instances_independent();
    test_step_does_not_allocate();
    test_fmu_state();
    if (failures) std::printf("%d check(s) failed\n", failures);
    return failures ? 1 : 0;
}
