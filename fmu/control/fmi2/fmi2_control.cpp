// HERControl.so: the FMI 2.0 Co-Simulation API around her::control::Drtc and Tvc (her_control.hpp), on the
// project's model-independent instance layer (fmu_base.hpp: logging, the state machine, argument checks; and
// fmi2_common.hpp: the FMI 2.0 logger adapter, status queries).
//
// The laws are memoryless and their outputs are direct feedthrough: T1, T2 and ctrl.* are a function of the
// inputs set at t_k, computed on the first fmi2GetReal after an input changed (valid before fmi2DoStep, as a
// Gauss-Seidel master needs them); fmi2DoStep only advances the time. Built with -fno-exceptions: no call
// throws, and after fmi2Instantiate no call allocates (messages are formatted on the stack). Errors go
// through the importer's logger and the status codes; only fmi2GetFMUstate and fmi2DeSerializeFMUstate
// allocate (a new state, with the importer's allocator); an instance that returned fmi2Error accepts only
// fmi2Reset, fmi2Terminate and fmi2FreeInstance (and the getters of its last values).
#include <cmath>
#include <cstring>
#include <new>
#include <utility>

#include "fmi2/variables.hpp"
#include "fmi2_common.hpp"
#include "fmu_base.hpp"
#include "her_control.hpp"

namespace {

using namespace her::control;
using namespace her::control::fmi;
using her::fmi::kError;
using her::fmi::kOK;
using her::fmi::Status;

/// The Model field of each Real parameter row, in table order.
constexpr double Model::*kModelFields[] = {&Model::m,  &Model::I,  &Model::r,     &Model::L1,    &Model::L2,
                                           &Model::h1, &Model::h2, &Model::K,     &Model::c,     &Model::Fsat1,
                                           &Model::Fsat2, &Model::g, &Model::mu,  &Model::sf,    &Model::Kp};
static_assert(sizeof(kModelFields) / sizeof(kModelFields[0]) == kTieBreakVr, "one row per Model field");

enum class Law { drtc, tvc };

class Instance : public her::fmi::InstanceBase {
public:
    static constexpr std::uint64_t kTag = 0x48455243'544c3230ull;  // "HERCTL20"

    Instance(const char* name, her::fmi::LogSink sink, bool logging_on, fmi2CallbackAllocateMemory allocate_memory,
             fmi2CallbackFreeMemory free_memory)
        : InstanceBase(kTag, name, sink, logging_on, 2), allocate_memory(allocate_memory), free_memory(free_memory) {
        reset();
    }

    /// The instance behind an importer's handle, or nullptr when it is null or not a live instance.
    static Instance* from(void* c) noexcept {
        return is_instance(c, kTag) ? static_cast<Instance*>(static_cast<InstanceBase*>(c)) : nullptr;
    }

    fmi2CallbackAllocateMemory allocate_memory;  ///< the importer's allocator (FMU states)
    fmi2CallbackFreeMemory free_memory;  ///< releases this instance's memory (the importer's allocator)
    Model model;
    TieBreak tie_break = TieBreak::utilisation;
    Law law = Law::drtc;
    Drtc drtc{Model{}};
    Tvc tvc{Model{}};
    bool laws_stale = true;     ///< a parameter changed since drtc/tvc were built
    bool outputs_stale = true;  ///< an input or parameter changed since the outputs were computed
    Measurement y;
    double vd = 0.0;
    Command cmd;
    double time = 0.0;

    void reset() noexcept {
        phase_ = her::fmi::kInstantiated;
        model = Model{};
        tie_break = TieBreak::utilisation;
        law = Law::drtc;
        laws_stale = outputs_stale = true;
        y = Measurement{};
        vd = 0.0;
        cmd = Command{};
        time = 0.0;
    }

    /// Moves to state `phase` (one of her::fmi::Phase).
    void enter(unsigned phase) noexcept { phase_ = phase; }

    /// Recomputes the outputs when an input or parameter changed; false (logged) for an invalid model.
    bool update() noexcept {
        if (!outputs_stale) return true;
        if (laws_stale) {
            if (const char* why = validate(model)) {
                log(kError, "parameter %s", why);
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

// ---- legal states of every call ------------------------------------------------------------------------
using her::fmi::kErrorState;
using her::fmi::kInitializationMode;
using her::fmi::kInstantiated;
using her::fmi::kStepComplete;
using her::fmi::kTerminated;
constexpr unsigned kSetup = kInstantiated | kInitializationMode;
constexpr unsigned kRunning = kInitializationMode | kStepComplete;
constexpr unsigned kAny = kSetup | kStepComplete | kTerminated | kErrorState;
constexpr unsigned kGet = kRunning | kTerminated | kErrorState;

/// Runs body(instance) for a live instance in a legal state (her::fmi::guarded_call): an illegal call and
/// every fmi2Error leave the instance in the Error state.
template <class Body>
fmi2Status call(fmi2Component c, const char* fn, unsigned legal, Body&& body) noexcept {
    return her::fmi::to_fmi2(her::fmi::guarded_call(Instance::from(c), fn, legal, std::forward<Body>(body)));
}

/// A function HERControl does not provide (its capability flags say so): fmi2Error, in any state.
fmi2Status unsupported(fmi2Component c, const char* fn) noexcept {
    Instance* in = Instance::from(c);
    if (in == nullptr) return fmi2Error;
    in->log(kError, "%s: not supported by HERControl", fn);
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

/// fmi2GetInteger / fmi2SetInteger: HERControl has no Integer variable.
fmi2Status no_integers(fmi2Component c, const char* fn, const fmi2ValueReference vr[], size_t nvr) noexcept {
    return call(c, fn, kAny, [&](Instance& in) {
        if (nvr == 0) return kOK;
        in.log(kError, "%s: HERControl has no Integer variable (value reference %u)", fn, vr ? vr[0] : 0u);
        return kError;
    });
}

/// A saved HERControl state: what the outputs are a function of (the laws are memoryless).
struct HerControlState {
    std::uint64_t tag;   ///< kStateTag while live; 0 once freed
    std::uint32_t size;  ///< sizeof(HerControlState): a state of another build is refused
    unsigned phase;
    Model model;
    TieBreak tie_break;
    Law law;
    Measurement y;
    double vd;
    double time;
};
constexpr std::uint64_t kStateTag = 0x48455243'53544131ull;  // "HERCSTA1"

bool is_state(const HerControlState* s) noexcept {
    return s != nullptr && s->tag == kStateTag && s->size == sizeof(HerControlState);
}

bool valid_phase(unsigned phase) noexcept {
    return phase == kInitializationMode || phase == kStepComplete || phase == kTerminated;
}

void save_state(const Instance& in, HerControlState& s) noexcept {
    s.tag = kStateTag;
    s.size = sizeof(HerControlState);
    s.phase = in.phase();
    s.model = in.model;
    s.tie_break = in.tie_break;
    s.law = in.law;
    s.y = in.y;
    s.vd = in.vd;
    s.time = in.time;
}

void restore_state(Instance& in, const HerControlState& s) noexcept {
    in.enter(s.phase);
    in.model = s.model;
    in.tie_break = s.tie_break;
    in.law = s.law;
    in.y = s.y;
    in.vd = s.vd;
    in.time = s.time;
    in.laws_stale = in.outputs_stale = true;  // drtc/tvc and cmd are rebuilt from what was restored
}

}  // namespace

using her::fmi::Answered;
using her::fmi::kNone;
using her::fmi::status_answer;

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
    const her::fmi::LogSink sink = her::fmi::fmi2_sink(functions);
    const char* who = instanceName ? instanceName : "HERControl";
    if (her::fmi::enum_bits(fmuType) != static_cast<int>(fmi2CoSimulation)) {
        emit_message(sink, who, kError, "fmi2Instantiate: HERControl implements Co-Simulation only");
        return nullptr;
    }
    if (fmuGUID == nullptr || std::strcmp(fmuGUID, kGuid) != 0) {
        emit_message(sink, who, kError, "fmi2Instantiate: GUID %s does not match HERControl's %s",
                     fmuGUID ? fmuGUID : "(null)", kGuid);
        return nullptr;
    }
    void* mem = functions->allocateMemory(1, sizeof(Instance));
    if (mem == nullptr) {
        emit_message(sink, who, kError, "fmi2Instantiate: out of memory");
        return nullptr;
    }
    auto* in = new (mem) Instance(who, sink, loggingOn != fmi2False, functions->allocateMemory, functions->freeMemory);
    return static_cast<her::fmi::InstanceBase*>(in);
}

void fmi2FreeInstance(fmi2Component c) {
    Instance* in = Instance::from(c);
    if (in == nullptr) return;
    const fmi2CallbackFreeMemory free_memory = in->free_memory;
    in->~Instance();
    free_memory(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    const char* fn = "fmi2SetDebugLogging";
    return call(c, fn, kAny, [&](Instance& in) {
        // Only HERControl's own categories; errors are always logged, so none is switched off.
        for (size_t i = 0; i < nCategories; ++i) {
            const char* cat = categories ? categories[i] : nullptr;
            if (cat == nullptr || (std::strcmp(cat, "logStatusError") != 0 &&
                                   std::strcmp(cat, "logStatusWarning") != 0 && std::strcmp(cat, "logAll") != 0)) {
                in.log(kError, "%s: unknown log category %s", fn, cat ? cat : "(null)");
                return kError;
            }
        }
        return in.set_debug_logging(loggingOn != fmi2False, 0, nullptr, fn);
    });
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    const char* fn = "fmi2SetupExperiment";
    return call(c, fn, kInstantiated, [&](Instance& in) {
        if (in.invalid_number(startTime, fn, "startTime")) return kError;
        in.time = startTime;
        return kOK;
    });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return call(c, "fmi2EnterInitializationMode", kInstantiated, [](Instance& in) {
        in.enter(kInitializationMode);
        return kOK;
    });
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return call(c, "fmi2ExitInitializationMode", kInitializationMode, [](Instance& in) {
        if (const char* why = validate(in.model)) {
            in.log(kError, "fmi2ExitInitializationMode: parameter %s", why);
            return kError;
        }
        in.enter(kStepComplete);
        return kOK;
    });
}

fmi2Status fmi2Terminate(fmi2Component c) {
    return call(c, "fmi2Terminate", kStepComplete | kErrorState, [](Instance& in) {
        in.enter(kTerminated);
        return kOK;
    });
}

fmi2Status fmi2Reset(fmi2Component c) {
    return call(c, "fmi2Reset", kAny, [](Instance& in) {
        in.reset();
        return kOK;
    });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    const char* fn = "fmi2GetReal";
    return call(c, fn, kGet | kInstantiated, [&](Instance& in) {
        if (nvr > 0 && in.null_arrays(vr, value, fn)) return kError;
        for (size_t i = 0; i < nvr; ++i) {
            const std::uint32_t r = vr[i];
            if (r < kTieBreakVr) {
                value[i] = in.model.*kModelFields[r];
            } else if (is(r, Type::Real, Causality::input)) {
                value[i] = *real_input(in, r);
            } else if (is(r, Type::Real, Causality::output)) {
                if (in.phase() == kInstantiated) {
                    in.log(kError, "%s: outputs are computed from initialization mode on", fn);
                    return kError;
                }
                if (in.phase() != kErrorState && in.phase() != kTerminated && !in.update()) return kError;
                value[i] = r == kT1Vr ? in.cmd.T1
                         : r == kT2Vr ? in.cmd.T2
                                      : in.cmd.diag.*kDiagnosticFields[r - kFirstDiagnostic];
            } else {
                in.log(kError, "%s: %u is not the value reference of a Real variable", fn, r);
                return kError;
            }
        }
        return kOK;
    });
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    const char* fn = "fmi2SetReal";
    return call(c, fn, kSetup | kStepComplete, [&](Instance& in) {
        if (nvr > 0 && in.null_arrays(vr, value, fn)) return kError;
        for (size_t i = 0; i < nvr; ++i) {
            const std::uint32_t r = vr[i];
            if (r < kTieBreakVr) {
                if (in.phase() == kStepComplete) {
                    in.log(kError, "%s: parameter %s is fixed after initialization", fn, kVariables[r].name);
                    return kError;
                }
                in.model.*kModelFields[r] = value[i];
                in.laws_stale = true;
            } else if (is(r, Type::Real, Causality::input)) {
                if (r == kVdVr && in.invalid_number(value[i], fn, "Vd")) return kError;
                *real_input(in, r) = value[i];  // a non-finite measurement is the law's sensor fault
            } else {
                in.log(kError, "%s: %u is not the value reference of a Real parameter or input", fn, r);
                return kError;
            }
            in.outputs_stale = true;
        }
        return kOK;
    });
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    const char* fn = "fmi2GetBoolean";
    return call(c, fn, kGet | kInstantiated, [&](Instance& in) {
        if (nvr > 0 && in.null_arrays(vr, value, fn)) return kError;
        for (size_t i = 0; i < nvr; ++i) {
            if (vr[i] == 23 || vr[i] == 27) {
                value[i] = in.y.wheel[vr[i] == 23 ? 0 : 1].contact ? fmi2True : fmi2False;
            } else {
                in.log(kError, "%s: %u is not the value reference of a Boolean variable", fn, vr[i]);
                return kError;
            }
        }
        return kOK;
    });
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    const char* fn = "fmi2SetBoolean";
    return call(c, fn, kSetup | kStepComplete, [&](Instance& in) {
        if (nvr > 0 && in.null_arrays(vr, value, fn)) return kError;
        for (size_t i = 0; i < nvr; ++i) {
            if (vr[i] == 23 || vr[i] == 27) {
                in.y.wheel[vr[i] == 23 ? 0 : 1].contact = value[i] != fmi2False;
                in.outputs_stale = true;
            } else {
                in.log(kError, "%s: %u is not the value reference of a Boolean input", fn, vr[i]);
                return kError;
            }
        }
        return kOK;
    });
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)value;
    return no_integers(c, "fmi2GetInteger", vr, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)value;
    return no_integers(c, "fmi2SetInteger", vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    const char* fn = "fmi2GetString";
    return call(c, fn, kAny, [&](Instance& in) {
        if (nvr > 0 && in.null_arrays(vr, value, fn)) return kError;
        for (size_t i = 0; i < nvr; ++i) {
            if (vr[i] == kTieBreakVr) {
                value[i] = in.tie_break == TieBreak::utilisation ? "utilisation" : "paper";
            } else if (vr[i] == kLawVr) {
                value[i] = in.law == Law::drtc ? "drtc" : "tvc";
            } else {
                in.log(kError, "%s: %u is not the value reference of a String variable", fn, vr[i]);
                return kError;
            }
        }
        return kOK;
    });
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    const char* fn = "fmi2SetString";
    return call(c, fn, kSetup, [&](Instance& in) {
        if (nvr > 0 && in.null_arrays(vr, value, fn)) return kError;
        for (size_t i = 0; i < nvr; ++i) {
            const char* v = value[i] ? value[i] : "";
            if (vr[i] == kTieBreakVr && (std::strcmp(v, "utilisation") == 0 || std::strcmp(v, "paper") == 0)) {
                in.tie_break = v[0] == 'u' ? TieBreak::utilisation : TieBreak::paper;
            } else if (vr[i] == kLawVr && (std::strcmp(v, "drtc") == 0 || std::strcmp(v, "tvc") == 0)) {
                in.law = v[0] == 'd' ? Law::drtc : Law::tvc;
            } else if (vr[i] == kTieBreakVr || vr[i] == kLawVr) {
                in.log(kError, "%s: %s must be %s, got \"%s\"", fn, kVariables[vr[i]].name,
                       vr[i] == kLawVr ? "drtc or tvc" : "utilisation or paper", v);
                return kError;
            } else {
                in.log(kError, "%s: %u is not the value reference of a String parameter", fn, vr[i]);
                return kError;
            }
            in.laws_stale = in.outputs_stale = true;
        }
        return kOK;
    });
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    const char* fn = "fmi2DoStep";
    return call(c, fn, kStepComplete, [&](Instance& in) {
        if (!(communicationStepSize > 0.0) || !std::isfinite(communicationStepSize) ||
            !std::isfinite(currentCommunicationPoint)) {
            in.log(kError, "%s: step size %g at %g must be positive and finite", fn, communicationStepSize,
                   currentCommunicationPoint);
            return kError;
        }
        in.time = currentCommunicationPoint + communicationStepSize;
        return kOK;
    });
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

// Status queries: fmi2LastSuccessfulTime (the time after the last step) and fmi2Terminated (a control law
// never ends the simulation); every other kind is fmi2Discard.
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    const char* fn = "fmi2GetStatus";
    return call(c, fn, kGet, status_answer(fn, s, value, kNone, fmi2OK, " (fmi2DoStep never returns fmi2Pending)"));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    const char* fn = "fmi2GetRealStatus";
    const Instance* in = Instance::from(c);
    return call(c, fn, kGet,
                status_answer(fn, s, value, Answered{true, static_cast<int>(fmi2LastSuccessfulTime)},
                              in ? in->time : 0.0, " (only fmi2LastSuccessfulTime)"));
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    const char* fn = "fmi2GetIntegerStatus";
    return call(c, fn, kGet, status_answer(fn, s, value, kNone, 0, ""));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    const char* fn = "fmi2GetBooleanStatus";
    return call(c, fn, kGet,
                status_answer(fn, s, value, Answered{true, static_cast<int>(fmi2Terminated)}, fmi2False,
                              " (only fmi2Terminated)"));
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    const char* fn = "fmi2GetStringStatus";
    return call(c, fn, kGet, status_answer<fmi2String>(fn, s, value, kNone, nullptr, " (fmi2DoStep is synchronous)"));
}

// FMU state (canGetAndSetFMUstate, canSerializeFMUstate): the laws are memoryless, so a state is the
// instance's settings and inputs (HerControlState, plain data), allocated with the importer's allocator. Its
// serialised form is the same bytes; the header's tag and size refuse bytes of another FMU or version.
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
    const char* fn = "fmi2GetFMUstate";
    return call(c, fn, kRunning | kTerminated, [&](Instance& in) {
        if (in.null_pointer(state, fn, "FMUstate")) return kError;
        auto* s = static_cast<HerControlState*>(*state);
        if (s == nullptr) {
            s = static_cast<HerControlState*>(in.allocate_memory(1, sizeof(HerControlState)));
            if (s == nullptr) {
                in.log(kError, "%s: out of memory", fn);
                return kError;
            }
        } else if (!is_state(s)) {
            in.log(kError, "%s: *FMUstate is not a HERControl state", fn);
            return kError;
        }
        save_state(in, *s);
        *state = s;
        return kOK;
    });
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    const char* fn = "fmi2SetFMUstate";
    return call(c, fn, kRunning | kTerminated, [&](Instance& in) {
        const auto* s = static_cast<const HerControlState*>(state);
        if (!is_state(s)) {
            in.log(kError, "%s: not a HERControl state", fn);
            return kError;
        }
        restore_state(in, *s);
        return kOK;
    });
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
    const char* fn = "fmi2FreeFMUstate";
    return call(c, fn, kAny, [&](Instance& in) {
        if (state == nullptr || *state == nullptr) return kOK;
        if (!is_state(static_cast<const HerControlState*>(*state))) {
            in.log(kError, "%s: not a HERControl state", fn);
            return kError;
        }
        static_cast<HerControlState*>(*state)->tag = 0;
        in.free_memory(*state);
        *state = nullptr;
        return kOK;
    });
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) {
    const char* fn = "fmi2SerializedFMUstateSize";
    return call(c, fn, kAny, [&](Instance& in) {
        if (in.null_pointer(size, fn, "size")) return kError;
        if (!is_state(static_cast<const HerControlState*>(state))) {
            in.log(kError, "%s: not a HERControl state", fn);
            return kError;
        }
        *size = sizeof(HerControlState);
        return kOK;
    });
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    const char* fn = "fmi2SerializeFMUstate";
    return call(c, fn, kAny, [&](Instance& in) {
        if (in.null_pointer(bytes, fn, "serializedState")) return kError;
        if (!is_state(static_cast<const HerControlState*>(state))) {
            in.log(kError, "%s: not a HERControl state", fn);
            return kError;
        }
        if (size < sizeof(HerControlState)) {
            in.log(kError, "%s: size %zu is smaller than the state's %zu bytes", fn, size, sizeof(HerControlState));
            return kError;
        }
        std::memcpy(bytes, state, sizeof(HerControlState));
        return kOK;
    });
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state) {
    const char* fn = "fmi2DeSerializeFMUstate";
    return call(c, fn, kAny, [&](Instance& in) {
        if (in.null_pointer(bytes, fn, "serializedState") || in.null_pointer(state, fn, "FMUstate")) return kError;
        HerControlState s;
        if (size != sizeof s) {
            in.log(kError, "%s: %zu bytes are not a HERControl state (%zu bytes)", fn, size, sizeof s);
            return kError;
        }
        std::memcpy(&s, bytes, sizeof s);
        if (!is_state(&s) || !valid_phase(s.phase)) {
            in.log(kError, "%s: the bytes are not a HERControl state of this version", fn);
            return kError;
        }
        void* mem = in.allocate_memory(1, sizeof s);
        if (mem == nullptr) {
            in.log(kError, "%s: out of memory", fn);
            return kError;
        }
        std::memcpy(mem, &s, sizeof s);
        *state = mem;
        return kOK;
    });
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
