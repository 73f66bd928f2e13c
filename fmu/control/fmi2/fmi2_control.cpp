// HERControl.so: the FMI 2.0 Co-Simulation API around her::control::Drtc and Tvc (her_control.hpp).
//
// The laws are memoryless and their outputs are direct feedthrough: T1, T2 and ctrl.* are a function of the
// inputs set at t_k, computed on the first fmi2GetReal after an input changed (valid before fmi2DoStep, as a
// Gauss-Seidel master needs them); fmi2DoStep only advances the time. Built with -fno-exceptions: no call
// throws, and after fmi2Instantiate no call allocates. Errors go through the importer's logger and the
// status codes; an instance that returned fmi2Error accepts only fmi2Reset, fmi2Terminate and
// fmi2FreeInstance (and the getters of its last values).
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <new>

#include "fmi2/fmi2Functions.h"
#include "fmi2/variables.hpp"
#include "her_control.hpp"

namespace {

using namespace her::control;
using namespace her::control::fmi;

enum class State { instantiated, initialization, step_complete, terminated, error };

/// The Model field of each Real parameter row, in table order.
constexpr double Model::*kModelFields[] = {&Model::m,  &Model::I,  &Model::r,     &Model::L1,    &Model::L2,
                                           &Model::h1, &Model::h2, &Model::K,     &Model::c,     &Model::Fsat1,
                                           &Model::Fsat2, &Model::g, &Model::mu,  &Model::sf,    &Model::Kp};
static_assert(sizeof(kModelFields) / sizeof(kModelFields[0]) == kTieBreakVr, "one row per Model field");

enum class Law { drtc, tvc };

struct Instance {
    fmi2CallbackFunctions cb;
    char* name;
    bool logging_on;
    State state;
    Model model;
    TieBreak tie_break;
    Law law;
    Drtc drtc{Model{}};
    Tvc tvc{Model{}};
    bool laws_stale;   ///< a parameter changed since drtc/tvc were built
    bool outputs_stale;  ///< an input or parameter changed since the outputs were computed
    Measurement y;
    double vd;
    Command cmd;
    double time;

    void reset() noexcept {
        state = State::instantiated;
        model = Model{};
        tie_break = TieBreak::utilisation;
        law = Law::drtc;
        laws_stale = outputs_stale = true;
        y = Measurement{};
        vd = 0.0;
        cmd = Command{};
        time = 0.0;
    }

    void log(fmi2Status status, const char* fmt, ...) noexcept __attribute__((format(printf, 3, 4)));

    /// Recomputes the outputs when an input or parameter changed; false (logged) for an invalid model.
    bool update() noexcept {
        if (!outputs_stale) return true;
        if (laws_stale) {
            if (const char* why = validate(model)) {
                log(fmi2Error, "parameter %s", why);
                return false;
            }
            drtc = Drtc(model, tie_break);
            tvc = Tvc(model);
            laws_stale = false;
        }
        cmd = law == Law::drtc ? drtc.step(vd, y) : tvc.step(vd, y);
        outputs_stale = false;
        return true;
    }
};

void Instance::log(fmi2Status status, const char* fmt, ...) noexcept {
    if (cb.logger == nullptr) return;
    if (status == fmi2OK && !logging_on) return;
    char text[512];
    std::va_list args;
    va_start(args, fmt);
    std::vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    char escaped[2 * sizeof text];  // the logger formats its message: a literal % must be %%
    std::size_t j = 0;
    for (std::size_t i = 0; text[i] != '\0'; ++i) {
        escaped[j++] = text[i];
        if (text[i] == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    const char* category = status >= fmi2Error ? "logStatusError" : (status == fmi2Warning ? "logStatusWarning" : "logAll");
    cb.logger(cb.componentEnvironment, name, status, category, escaped);
}

constexpr unsigned bit(State s) { return 1u << static_cast<unsigned>(s); }
constexpr unsigned kSetup = bit(State::instantiated) | bit(State::initialization);
constexpr unsigned kRunning = bit(State::initialization) | bit(State::step_complete);
constexpr unsigned kAny = kSetup | bit(State::step_complete) | bit(State::terminated) | bit(State::error);
constexpr unsigned kGet = kRunning | bit(State::terminated) | bit(State::error);

const char* state_name(State s) {
    switch (s) {
        case State::instantiated: return "instantiated";
        case State::initialization: return "initialization mode";
        case State::step_complete: return "step complete";
        case State::terminated: return "terminated";
        case State::error: return "error";
    }
    return "";
}

/// The instance of c when it may call fn in its state, else nullptr (logged; the state becomes error).
Instance* enter(fmi2Component c, const char* fn, unsigned legal) noexcept {
    auto* in = static_cast<Instance*>(c);
    if (in == nullptr) return nullptr;
    if ((bit(in->state) & legal) == 0) {
        in->log(fmi2Error, "%s: not allowed in state %s", fn, state_name(in->state));
        if (in->state != State::error) in->state = State::error;
        return nullptr;
    }
    return in;
}

fmi2Status fail(Instance* in) noexcept {
    in->state = State::error;
    return fmi2Error;
}

fmi2Status unsupported(fmi2Component c, const char* fn) noexcept {
    auto* in = static_cast<Instance*>(c);
    if (in == nullptr) return fmi2Error;
    in->log(fmi2Error, "%s: not supported by HERControl", fn);
    return fmi2Error;
}

bool is(std::uint32_t vr, Type type, Causality causality) {
    return vr < kNumVariables && kVariables[vr].type == type && kVariables[vr].causality == causality;
}

/// The input field of a Real input row other than Vd.
double* real_input(Instance& in, std::uint32_t vr) noexcept {
    switch (vr) {
        case 17: return &in.y.V_L;
        case 18: return &in.y.alpha;
        case 19: return &in.y.omega;
        case 20: return &in.y.wheel[0].xi;
        case 21: return &in.y.wheel[0].xi_dot;
        case 22: return &in.y.wheel[0].gamma;
        case 24: return &in.y.wheel[1].xi;
        case 25: return &in.y.wheel[1].xi_dot;
        case 26: return &in.y.wheel[1].gamma;
        case kVdVr: return &in.vd;
        default: return nullptr;
    }
}

}  // namespace

extern "C" {

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == nullptr || functions->allocateMemory == nullptr || functions->freeMemory == nullptr)
        return nullptr;
    const char* who = instanceName ? instanceName : "HERControl";
    auto refuse = [&](const char* message, const char* a, const char* b) -> fmi2Component {
        if (functions->logger != nullptr)
            functions->logger(functions->componentEnvironment, who, fmi2Error, "logStatusError", message, a, b);
        return nullptr;
    };
    int type = 0;
    std::memcpy(&type, &fmuType, sizeof type);  // any int may arrive; compare bits, not the enum
    if (type != static_cast<int>(fmi2CoSimulation))
        return refuse("fmi2Instantiate: HERControl implements Co-Simulation only%s%s", "", "");
    if (fmuGUID == nullptr || std::strcmp(fmuGUID, kGuid) != 0)
        return refuse("fmi2Instantiate: GUID %s does not match HERControl's %s", fmuGUID ? fmuGUID : "(null)", kGuid);
    void* mem = functions->allocateMemory(1, sizeof(Instance));
    const std::size_t n = std::strlen(who) + 1;
    void* name = functions->allocateMemory(n, 1);
    if (mem == nullptr || name == nullptr) {
        if (mem) functions->freeMemory(mem);
        if (name) functions->freeMemory(name);
        return refuse("fmi2Instantiate: out of memory%s%s", "", "");
    }
    auto* in = new (mem) Instance{};
    in->cb = *functions;
    in->name = static_cast<char*>(std::memcpy(name, who, n));
    in->logging_on = loggingOn != fmi2False;
    in->reset();
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    auto* in = static_cast<Instance*>(c);
    if (in == nullptr) return;
    const fmi2CallbackFunctions cb = in->cb;
    char* name = in->name;
    in->~Instance();
    cb.freeMemory(name);
    cb.freeMemory(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance* in = enter(c, "fmi2SetDebugLogging", kAny);
    if (in == nullptr) return fmi2Error;
    for (size_t i = 0; i < nCategories; ++i) {
        const char* cat = categories ? categories[i] : nullptr;
        if (cat == nullptr || (std::strcmp(cat, "logStatusError") != 0 && std::strcmp(cat, "logStatusWarning") != 0 &&
                               std::strcmp(cat, "logAll") != 0)) {
            in->log(fmi2Error, "fmi2SetDebugLogging: unknown log category %s", cat ? cat : "(null)");
            return fmi2Error;
        }
    }
    in->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    Instance* in = enter(c, "fmi2SetupExperiment", bit(State::instantiated));
    if (in == nullptr) return fmi2Error;
    if (!std::isfinite(startTime)) {
        in->log(fmi2Error, "fmi2SetupExperiment: startTime must be finite");
        return fail(in);
    }
    in->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance* in = enter(c, "fmi2EnterInitializationMode", bit(State::instantiated));
    if (in == nullptr) return fmi2Error;
    in->state = State::initialization;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance* in = enter(c, "fmi2ExitInitializationMode", bit(State::initialization));
    if (in == nullptr) return fmi2Error;
    if (const char* why = validate(in->model)) {
        in->log(fmi2Error, "fmi2ExitInitializationMode: parameter %s", why);
        return fail(in);
    }
    in->state = State::step_complete;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance* in = enter(c, "fmi2Terminate", bit(State::step_complete) | bit(State::error));
    if (in == nullptr) return fmi2Error;
    in->state = State::terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance* in = enter(c, "fmi2Reset", kAny);
    if (in == nullptr) return fmi2Error;
    in->reset();
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance* in = enter(c, "fmi2GetReal", kGet | bit(State::instantiated));
    if (in == nullptr) return fmi2Error;
    if (nvr > 0 && (vr == nullptr || value == nullptr)) {
        in->log(fmi2Error, "fmi2GetReal: null array");
        return fail(in);
    }
    for (size_t i = 0; i < nvr; ++i) {
        const std::uint32_t r = vr[i];
        if (r < kTieBreakVr) {
            value[i] = in->model.*kModelFields[r];
        } else if (is(r, Type::Real, Causality::input)) {
            value[i] = *real_input(*in, r);
        } else if (is(r, Type::Real, Causality::output)) {
            if (in->state == State::instantiated) {
                in->log(fmi2Error, "fmi2GetReal: outputs are computed from initialization mode on");
                return fail(in);
            }
            if (in->state != State::error && in->state != State::terminated && !in->update()) return fail(in);
            value[i] = r == kT1Vr ? in->cmd.T1
                     : r == kT2Vr ? in->cmd.T2
                                  : in->cmd.diag.*kDiagnosticFields[r - kFirstDiagnostic];
        } else {
            in->log(fmi2Error, "fmi2GetReal: %u is not the value reference of a Real variable", r);
            return fail(in);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance* in = enter(c, "fmi2SetReal", kSetup | bit(State::step_complete));
    if (in == nullptr) return fmi2Error;
    if (nvr > 0 && (vr == nullptr || value == nullptr)) {
        in->log(fmi2Error, "fmi2SetReal: null array");
        return fail(in);
    }
    for (size_t i = 0; i < nvr; ++i) {
        const std::uint32_t r = vr[i];
        if (r < kTieBreakVr) {
            if (in->state == State::step_complete) {
                in->log(fmi2Error, "fmi2SetReal: parameter %s is fixed after initialization", kVariables[r].name);
                return fail(in);
            }
            in->model.*kModelFields[r] = value[i];
            in->laws_stale = true;
        } else if (is(r, Type::Real, Causality::input)) {
            if (r == kVdVr && !std::isfinite(value[i])) {
                in->log(fmi2Error, "fmi2SetReal: Vd must be finite, got %g", value[i]);
                return fail(in);
            }
            *real_input(*in, r) = value[i];  // a non-finite measurement is the law's sensor fault
        } else {
            in->log(fmi2Error, "fmi2SetReal: %u is not the value reference of a Real parameter or input", r);
            return fail(in);
        }
        in->outputs_stale = true;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance* in = enter(c, "fmi2GetBoolean", kGet | bit(State::instantiated));
    if (in == nullptr) return fmi2Error;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] == 23 || vr[i] == 27) {
            value[i] = in->y.wheel[vr[i] == 23 ? 0 : 1].contact ? fmi2True : fmi2False;
        } else {
            in->log(fmi2Error, "fmi2GetBoolean: %u is not the value reference of a Boolean variable", vr[i]);
            return fail(in);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance* in = enter(c, "fmi2SetBoolean", kSetup | bit(State::step_complete));
    if (in == nullptr) return fmi2Error;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] == 23 || vr[i] == 27) {
            in->y.wheel[vr[i] == 23 ? 0 : 1].contact = value[i] != fmi2False;
            in->outputs_stale = true;
        } else {
            in->log(fmi2Error, "fmi2SetBoolean: %u is not the value reference of a Boolean input", vr[i]);
            return fail(in);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)value;
    Instance* in = enter(c, "fmi2GetInteger", kAny);
    if (in == nullptr) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    in->log(fmi2Error, "fmi2GetInteger: HERControl has no Integer variable (value reference %u)", vr ? vr[0] : 0u);
    return fail(in);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)value;
    Instance* in = enter(c, "fmi2SetInteger", kAny);
    if (in == nullptr) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    in->log(fmi2Error, "fmi2SetInteger: HERControl has no Integer variable (value reference %u)", vr ? vr[0] : 0u);
    return fail(in);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance* in = enter(c, "fmi2GetString", kAny);
    if (in == nullptr) return fmi2Error;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] == kTieBreakVr) {
            value[i] = in->tie_break == TieBreak::utilisation ? "utilisation" : "paper";
        } else if (vr[i] == kLawVr) {
            value[i] = in->law == Law::drtc ? "drtc" : "tvc";
        } else {
            in->log(fmi2Error, "fmi2GetString: %u is not the value reference of a String variable", vr[i]);
            return fail(in);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance* in = enter(c, "fmi2SetString", kSetup);
    if (in == nullptr) return fmi2Error;
    for (size_t i = 0; i < nvr; ++i) {
        const char* v = value[i] ? value[i] : "";
        if (vr[i] == kTieBreakVr && (std::strcmp(v, "utilisation") == 0 || std::strcmp(v, "paper") == 0)) {
            in->tie_break = v[0] == 'u' ? TieBreak::utilisation : TieBreak::paper;
        } else if (vr[i] == kLawVr && (std::strcmp(v, "drtc") == 0 || std::strcmp(v, "tvc") == 0)) {
            in->law = v[0] == 'd' ? Law::drtc : Law::tvc;
        } else if (vr[i] == kTieBreakVr || vr[i] == kLawVr) {
            in->log(fmi2Error, "fmi2SetString: %s must be %s, got \"%s\"", kVariables[vr[i]].name,
                    vr[i] == kLawVr ? "drtc or tvc" : "utilisation or paper", v);
            return fail(in);
        } else {
            in->log(fmi2Error, "fmi2SetString: %u is not the value reference of a String parameter", vr[i]);
            return fail(in);
        }
        in->laws_stale = in->outputs_stale = true;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance* in = enter(c, "fmi2DoStep", bit(State::step_complete));
    if (in == nullptr) return fmi2Error;
    if (!(communicationStepSize > 0.0) || !std::isfinite(communicationStepSize) ||
        !std::isfinite(currentCommunicationPoint)) {
        in->log(fmi2Error, "fmi2DoStep: step size %g at %g must be positive and finite", communicationStepSize,
                currentCommunicationPoint);
        return fail(in);
    }
    in->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    Instance* in = enter(c, "fmi2GetRealStatus", kGet);
    if (in == nullptr) return fmi2Error;
    int kind = 0;
    std::memcpy(&kind, &s, sizeof kind);
    if (kind != static_cast<int>(fmi2LastSuccessfulTime) || value == nullptr) {
        in->log(fmi2Error, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided");
        return fmi2Error;
    }
    *value = in->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    Instance* in = enter(c, "fmi2GetBooleanStatus", kGet);
    if (in == nullptr) return fmi2Error;
    int kind = 0;
    std::memcpy(&kind, &s, sizeof kind);
    if (kind != static_cast<int>(fmi2Terminated) || value == nullptr) {
        in->log(fmi2Error, "fmi2GetBooleanStatus: only fmi2Terminated is provided");
        return fmi2Error;
    }
    *value = fmi2False;  // a control law never ends the simulation
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
    (void)state;
    return unsupported(c, "fmi2GetFMUstate");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    (void)state;
    return unsupported(c, "fmi2SetFMUstate");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
    (void)state;
    return unsupported(c, "fmi2FreeFMUstate");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) {
    (void)state, (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state, (void)bytes, (void)size;
    return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state) {
    (void)bytes, (void)size, (void)state;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

}  // extern "C"
