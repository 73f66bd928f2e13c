// The exported FMI 2.0 API of HER.so: common, Co-Simulation and Model Exchange functions over the
// standard-neutral instance (instance.hpp). Every function checks the instance handle and its state
// against the call's mask (the FMI 2.0 state tables), runs inside one try/catch (nothing crosses the C
// boundary), and leaves through one exit that records the worst status.
#include <cstdint>
#include <type_traits>
#include <utility>

#include "fmi2_common.hpp"
#include "instance.hpp"

using her::fmi::Answered;
using her::fmi::enum_bits;
using her::fmi::Instance;
using her::fmi::kNone;
using her::fmi::to_fmi2;
using her::fmi::Status;
using her::fmi::VarType;

namespace {

// ---- legal states of every call (FMI 2.0 Co-Simulation and Model Exchange state tables) ------------
namespace mask {
using namespace her::fmi;
inline constexpr unsigned kAny = kInstantiated | kInitializationMode | kStepComplete | kStepInProgress | kStepFailed |
                                 kStepCanceled | kTerminated | kErrorState | kEventMode | kContinuousTimeMode;
inline constexpr unsigned kModelExchangeRunning = kEventMode | kContinuousTimeMode;
inline constexpr unsigned SetDebugLogging = kAny;
inline constexpr unsigned FreeInstance = kAny & ~kStepInProgress;
inline constexpr unsigned SetupExperiment = kInstantiated;
inline constexpr unsigned EnterInitializationMode = kInstantiated;
inline constexpr unsigned ExitInitializationMode = kInitializationMode;
inline constexpr unsigned Terminate = kStepComplete | kStepFailed | kModelExchangeRunning;
inline constexpr unsigned Reset = FreeInstance;
inline constexpr unsigned Get = kInitializationMode | kStepComplete | kStepFailed | kStepCanceled | kTerminated | kErrorState |
                                kModelExchangeRunning;
inline constexpr unsigned SetReal = kInstantiated | kInitializationMode | kStepComplete | kModelExchangeRunning;
inline constexpr unsigned SetOther = kInstantiated | kInitializationMode | kStepComplete | kEventMode;
inline constexpr unsigned FMUstate = FreeInstance;
inline constexpr unsigned GetDirectionalDerivative = Get;
inline constexpr unsigned SetRealInputDerivatives = kInstantiated | kInitializationMode | kStepComplete;
inline constexpr unsigned GetRealOutputDerivatives = kStepComplete | kStepFailed | kStepCanceled | kTerminated | kErrorState;
inline constexpr unsigned DoStep = kStepComplete;
inline constexpr unsigned CancelStep = kStepInProgress;
inline constexpr unsigned GetStatus = kStepComplete | kStepInProgress | kStepFailed | kTerminated;
// Model Exchange
inline constexpr unsigned EnterEventMode = kModelExchangeRunning;
inline constexpr unsigned NewDiscreteStates = kEventMode;
inline constexpr unsigned EnterContinuousTimeMode = kEventMode;
inline constexpr unsigned CompletedIntegratorStep = kContinuousTimeMode;
inline constexpr unsigned SetTime = kModelExchangeRunning;
inline constexpr unsigned SetContinuousStates = kModelExchangeRunning;  ///< FMI 2.0.1 also allows Event Mode
inline constexpr unsigned GetEventIndicators = kInitializationMode | kModelExchangeRunning | kTerminated | kErrorState;
inline constexpr unsigned GetContinuousStates = GetEventIndicators;
inline constexpr unsigned GetDerivatives = kModelExchangeRunning | kTerminated | kErrorState;
inline constexpr unsigned GetNominalsOfContinuousStates = kInstantiated | kModelExchangeRunning | kTerminated | kErrorState;
}  // namespace mask

const her::fmi::Standard kFmi2{2, her::fmi::kGuid, {"Real", "Integer", "Boolean", "String"},
                               "fmi2SerializedFMUstateSize", "GUID"};

static_assert(std::is_same_v<fmi2ValueReference, unsigned int> && sizeof(unsigned int) == sizeof(std::uint32_t));
static_assert(std::is_same_v<fmi2Real, double> && std::is_same_v<fmi2Integer, int> && std::is_same_v<fmi2Boolean, int>);

/// Runs body(instance) for a live instance in a legal state (her::fmi::instance_call).
template <class Body>
fmi2Status call(fmi2Component c, const char* fn, unsigned legal, Body&& body) noexcept {
    return to_fmi2(her::fmi::instance_call(c, fn, legal, std::forward<Body>(body)));
}

/// A Model Exchange function: like call(), but a Co-Simulation instance refuses it.
template <class Body>
fmi2Status me_call(fmi2Component c, const char* fn, unsigned legal, Body&& body) noexcept {
    return to_fmi2(her::fmi::interface_call(true, c, fn, legal, std::forward<Body>(body)));
}

/// A Co-Simulation function: like call(), but a Model Exchange instance refuses it.
template <class Body>
fmi2Status cs_call(fmi2Component c, const char* fn, unsigned legal, Body&& body) noexcept {
    return to_fmi2(her::fmi::interface_call(false, c, fn, legal, std::forward<Body>(body)));
}

/// One fmi2Get*Status query of a Co-Simulation instance (her::fmi::status_answer).
template <class T>
fmi2Status status_query(fmi2Component c, const char* fn, const fmi2StatusKind& kind, T* value, Answered answered,
                        T answer, const char* why) noexcept {
    return cs_call(c, fn, mask::GetStatus, her::fmi::status_answer(fn, kind, value, answered, answer, why));
}

}  // namespace

extern "C" {

// ---- common functions -----------------------------------------------------------------------------

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return call(c, "fmi2SetDebugLogging", mask::SetDebugLogging, [&](Instance& in) {
        return in.set_debug_logging(loggingOn != fmi2False, nCategories, categories, "fmi2SetDebugLogging");
    });
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    if (functions == nullptr) return nullptr;
    const her::fmi::LogSink sink = her::fmi::fmi2_sink(functions);
    const int type = enum_bits(fmuType);
    if (type != static_cast<int>(fmi2CoSimulation) && type != static_cast<int>(fmi2ModelExchange)) {
        emit_message(sink, instanceName ? instanceName : "HER", her::fmi::kError,
                     "fmi2Instantiate: fmuType %d is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)", type);
        return nullptr;
    }
    return her::fmi::instantiate("fmi2Instantiate", kFmi2, instanceName, fmuGUID, fmuResourceLocation, sink,
                                 loggingOn != fmi2False, type == static_cast<int>(fmi2ModelExchange));
}

void fmi2FreeInstance(fmi2Component c) {
    // Freed in any state (also Fatal) so that the importer never leaks an instance.
    delete Instance::from(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined, (void)tolerance;
    return call(c, "fmi2SetupExperiment", mask::SetupExperiment, [&](Instance& in) {
        return in.setup_experiment(startTime, stopTimeDefined != fmi2False, stopTime, "fmi2SetupExperiment");
    });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return call(c, "fmi2EnterInitializationMode", mask::EnterInitializationMode,
                [](Instance& in) { return in.enter_initialization_mode(); });
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return call(c, "fmi2ExitInitializationMode", mask::ExitInitializationMode,
                [](Instance& in) { return in.exit_initialization_mode("fmi2ExitInitializationMode"); });
}

fmi2Status fmi2Terminate(fmi2Component c) {
    return call(c, "fmi2Terminate", mask::Terminate, [](Instance& in) { return in.terminate(); });
}

fmi2Status fmi2Reset(fmi2Component c) {
    return call(c, "fmi2Reset", mask::Reset, [](Instance& in) { return in.reset(); });
}

// ---- variables ------------------------------------------------------------------------------------

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return call(c, "fmi2GetReal", mask::Get,
                [&](Instance& in) { return in.get<VarType::Real>(vr, nvr, value, "fmi2GetReal"); });
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return call(c, "fmi2GetInteger", mask::Get,
                [&](Instance& in) { return in.get<VarType::Integer>(vr, nvr, value, "fmi2GetInteger"); });
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return call(c, "fmi2GetBoolean", mask::Get,
                [&](Instance& in) { return in.get<VarType::Boolean>(vr, nvr, value, "fmi2GetBoolean"); });
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return call(c, "fmi2GetString", mask::Get,
                [&](Instance& in) { return in.get<VarType::String>(vr, nvr, value, "fmi2GetString"); });
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return call(c, "fmi2SetReal", mask::SetReal,
                [&](Instance& in) { return in.set<VarType::Real>(vr, nvr, value, "fmi2SetReal"); });
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return call(c, "fmi2SetInteger", mask::SetOther,
                [&](Instance& in) { return in.set<VarType::Integer>(vr, nvr, value, "fmi2SetInteger"); });
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return call(c, "fmi2SetBoolean", mask::SetOther,
                [&](Instance& in) { return in.set<VarType::Boolean>(vr, nvr, value, "fmi2SetBoolean"); });
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return call(c, "fmi2SetString", mask::SetOther,
                [&](Instance& in) { return in.set<VarType::String>(vr, nvr, value, "fmi2SetString"); });
}

// ---- FMU state ------------------------------------------------------------------------------------

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    return call(c, "fmi2GetFMUstate", mask::FMUstate,
                [&](Instance& in) { return in.get_fmu_state(FMUstate, "fmi2GetFMUstate"); });
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return call(c, "fmi2SetFMUstate", mask::FMUstate,
                [&](Instance& in) { return in.set_fmu_state(FMUstate, "fmi2SetFMUstate"); });
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    return call(c, "fmi2FreeFMUstate", mask::FMUstate,
                [&](Instance& in) { return in.free_fmu_state(FMUstate, "fmi2FreeFMUstate"); });
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t* size) {
    return call(c, "fmi2SerializedFMUstateSize", mask::FMUstate,
                [&](Instance& in) { return in.serialized_fmu_state_size(FMUstate, size, "fmi2SerializedFMUstateSize"); });
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return call(c, "fmi2SerializeFMUstate", mask::FMUstate, [&](Instance& in) {
        return in.serialize_fmu_state(FMUstate, reinterpret_cast<unsigned char*>(serializedState), size,
                                      "fmi2SerializeFMUstate");
    });
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate* FMUstate) {
    return call(c, "fmi2DeSerializeFMUstate", mask::FMUstate, [&](Instance& in) {
        return in.deserialize_fmu_state(reinterpret_cast<const unsigned char*>(serializedState), size, FMUstate,
                                        "fmi2DeSerializeFMUstate");
    });
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    return call(c, "fmi2GetDirectionalDerivative", mask::GetDirectionalDerivative, [&](Instance& in) {
        return in.get_derivative_product(vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown, false,
                                         "fmi2GetDirectionalDerivative");
    });
}

// ---- Model Exchange -------------------------------------------------------------------------------

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    return me_call(c, "fmi2EnterEventMode", mask::EnterEventMode, [](Instance& in) { return in.enter_event_mode(); });
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* fmi2eventInfo) {
    const char* fn = "fmi2NewDiscreteStates";
    return me_call(c, fn, mask::NewDiscreteStates, [&](Instance& in) {
        if (in.null_pointer(fmi2eventInfo, fn, "fmi2eventInfo")) return her::fmi::kError;
        her::fmi::EventUpdate u;
        const Status s = in.update_discrete_states(u);
        fmi2eventInfo->newDiscreteStatesNeeded = u.discrete_states_need_update ? fmi2True : fmi2False;
        fmi2eventInfo->terminateSimulation = u.terminate_simulation ? fmi2True : fmi2False;
        fmi2eventInfo->nominalsOfContinuousStatesChanged = u.nominals_changed ? fmi2True : fmi2False;
        fmi2eventInfo->valuesOfContinuousStatesChanged = u.values_changed ? fmi2True : fmi2False;
        fmi2eventInfo->nextEventTimeDefined = u.next_event_time_defined ? fmi2True : fmi2False;
        fmi2eventInfo->nextEventTime = u.next_event_time;
        return s;
    });
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return me_call(c, "fmi2EnterContinuousTimeMode", mask::EnterContinuousTimeMode,
                   [](Instance& in) { return in.enter_continuous_time_mode(); });
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode, fmi2Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    const char* fn = "fmi2CompletedIntegratorStep";
    return me_call(c, fn, mask::CompletedIntegratorStep, [&](Instance& in) {
        if (in.null_pointer(enterEventMode, fn, "enterEventMode") ||
            in.null_pointer(terminateSimulation, fn, "terminateSimulation"))
            return her::fmi::kError;
        bool enter = false, terminate = false;
        const Status s = in.completed_integrator_step(enter, terminate, fn);
        *enterEventMode = enter ? fmi2True : fmi2False;
        *terminateSimulation = terminate ? fmi2True : fmi2False;
        return s;
    });
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    return me_call(c, "fmi2SetTime", mask::SetTime, [&](Instance& in) { return in.set_time(time, "fmi2SetTime"); });
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return me_call(c, "fmi2SetContinuousStates", mask::SetContinuousStates,
                   [&](Instance& in) { return in.set_continuous_states(x, nx, "fmi2SetContinuousStates"); });
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return me_call(c, "fmi2GetDerivatives", mask::GetDerivatives,
                   [&](Instance& in) { return in.get_derivatives(derivatives, nx, "fmi2GetDerivatives"); });
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    return me_call(c, "fmi2GetEventIndicators", mask::GetEventIndicators,
                   [&](Instance& in) { return in.get_event_indicators(eventIndicators, ni, "fmi2GetEventIndicators"); });
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return me_call(c, "fmi2GetContinuousStates", mask::GetContinuousStates,
                   [&](Instance& in) { return in.get_continuous_states(x, nx, "fmi2GetContinuousStates"); });
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return me_call(c, "fmi2GetNominalsOfContinuousStates", mask::GetNominalsOfContinuousStates, [&](Instance& in) {
        return in.get_nominals_of_continuous_states(x_nominal, nx, "fmi2GetNominalsOfContinuousStates");
    });
}

// ---- Co-Simulation --------------------------------------------------------------------------------

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    const char* fn = "fmi2SetRealInputDerivatives";
    return cs_call(c, fn, mask::SetRealInputDerivatives, [&](Instance& in) {
        if (nvr == 0) return her::fmi::kOK;
        if (in.null_pointer(vr, fn, "vr[]") || in.null_pointer(order, fn, "order[]") ||
            in.null_pointer(value, fn, "value[]"))
            return her::fmi::kError;
        for (size_t i = 0; i < nvr; ++i) {
            if (order[i] < 1) {
                in.log(her::fmi::kError, "%s: order %d of value reference %u is invalid (must be >= 1)", fn,
                       static_cast<int>(order[i]), vr[i]);
                return her::fmi::kError;
            }
        }
        return in.set_input_derivatives(vr, nvr, order, value, fn);
    });
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)order, (void)value;
    return cs_call(c, "fmi2GetRealOutputDerivatives", mask::GetRealOutputDerivatives, [&](Instance& in) {
        if (nvr == 0) return her::fmi::kOK;
        return in.error("fmi2GetRealOutputDerivatives",
                        "output derivatives are not provided (maxOutputDerivativeOrder=0)");
    });
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return call(c, "fmi2DoStep", mask::DoStep, [&](Instance& in) {
        return in.do_step(currentCommunicationPoint, communicationStepSize, "fmi2DoStep");
    });
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance* in = Instance::from(c);
    if (in == nullptr) return fmi2Error;
    if (!(in->phase() & mask::CancelStep)) {
        in->log(her::fmi::kError, "fmi2CancelStep: fmi2DoStep is synchronous (canRunAsynchronuously=false): "
                                  "no step to cancel");
        in->after_call(her::fmi::kError);
        return fmi2Error;
    }
    return call(c, "fmi2CancelStep", mask::CancelStep, [](Instance&) { return her::fmi::kOK; });
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    return status_query(c, "fmi2GetStatus", s, value, kNone, fmi2OK, " (fmi2DoStep never returns fmi2Pending)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    const Instance* in = Instance::from(c);
    return status_query(c, "fmi2GetRealStatus", s, value, Answered{true, static_cast<int>(fmi2LastSuccessfulTime)},
                        in ? in->last_successful_time() : 0.0, " (only fmi2LastSuccessfulTime)");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    return status_query(c, "fmi2GetIntegerStatus", s, value, kNone, 0, "");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    const Instance* in = Instance::from(c);
    return status_query(c, "fmi2GetBooleanStatus", s, value, Answered{true, static_cast<int>(fmi2Terminated)},
                        in && in->terminated() ? fmi2True : fmi2False, " (only fmi2Terminated)");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    return status_query<fmi2String>(c, "fmi2GetStringStatus", s, value, kNone, nullptr,
                                    " (fmi2DoStep is synchronous)");
}

}  // extern "C"
