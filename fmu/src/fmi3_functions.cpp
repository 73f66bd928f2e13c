// The exported FMI 3.0 API of HER.so (build/fmu/fmi3/HER.fmu): common, Co-Simulation and Model Exchange
// functions over the standard-neutral instance (instance.hpp), the same plant and variables table as the
// FMI 2.0 FMU. Table types map to Float64, Int32 (terrain.kind, range 1..3), Boolean and String; the FMU
// has no variables of the other FMI 3.0 types, no clocks, no arrays, no structural parameters and no
// Scheduled Execution. Every function checks the instance handle and its state against the call's mask
// (the FMI 3.0 state machines), runs inside one try/catch and records the worst status.
#include <cstdint>
#include <type_traits>
#include <utility>

#include "fmi3/fmi3Functions.h"
#include "instance.hpp"

using her::fmi::Instance;
using her::fmi::Status;
using her::fmi::VarType;

namespace {

// ---- legal states of every call (FMI 3.0 Co-Simulation and Model Exchange state machines) -----------
// Step Mode is kStepComplete; kStepFailed is Step Mode after a discarded step (only Get, FMU states,
// Terminate, Reset and FreeInstance remain legal: the run has ended or must be rolled back).
namespace mask {
using namespace her::fmi;
inline constexpr unsigned kAny = kInstantiated | kInitializationMode | kStepComplete | kStepFailed | kTerminated |
                                 kErrorState | kEventMode | kContinuousTimeMode;
inline constexpr unsigned kModelExchangeRunning = kEventMode | kContinuousTimeMode;
inline constexpr unsigned SetDebugLogging = kAny;
inline constexpr unsigned FreeInstance = kAny;
inline constexpr unsigned EnterInitializationMode = kInstantiated;
inline constexpr unsigned ExitInitializationMode = kInitializationMode;
inline constexpr unsigned Terminate = kStepComplete | kStepFailed | kModelExchangeRunning;
inline constexpr unsigned Reset = kAny;
inline constexpr unsigned Get = kInitializationMode | kStepComplete | kStepFailed | kTerminated | kErrorState |
                                kModelExchangeRunning;
inline constexpr unsigned SetFloat64 = kInstantiated | kInitializationMode | kStepComplete | kModelExchangeRunning;
inline constexpr unsigned SetOther = kInstantiated | kInitializationMode | kStepComplete | kEventMode;
inline constexpr unsigned FMUState = kAny;
inline constexpr unsigned GetDerivative = Get;
inline constexpr unsigned DoStep = kStepComplete;
inline constexpr unsigned Unsupported = kAny;  ///< refused with a reason in every state
// Model Exchange
inline constexpr unsigned EnterEventMode = kModelExchangeRunning;
inline constexpr unsigned UpdateDiscreteStates = kEventMode;
inline constexpr unsigned EnterContinuousTimeMode = kEventMode;
inline constexpr unsigned CompletedIntegratorStep = kContinuousTimeMode;
inline constexpr unsigned SetTime = kModelExchangeRunning;
inline constexpr unsigned SetContinuousStates = kModelExchangeRunning;
inline constexpr unsigned GetContinuousStateDerivatives = kInitializationMode | kModelExchangeRunning | kTerminated |
                                                          kErrorState;
inline constexpr unsigned GetEventIndicators = kInitializationMode | kModelExchangeRunning | kTerminated | kErrorState;
inline constexpr unsigned GetContinuousStates = GetEventIndicators;
inline constexpr unsigned GetNominalsOfContinuousStates = kInstantiated | GetEventIndicators;
inline constexpr unsigned GetNumberOf = kAny;
}  // namespace mask

const her::fmi::Standard kFmi3{3, her::fmi::kInstantiationToken, {"Float64", "Int32", "Boolean", "String"},
                               "fmi3SerializedFMUStateSize", "instantiationToken"};

static_assert(static_cast<int>(fmi3OK) == her::fmi::kOK && static_cast<int>(fmi3Warning) == her::fmi::kWarning &&
              static_cast<int>(fmi3Discard) == her::fmi::kDiscard && static_cast<int>(fmi3Error) == her::fmi::kError &&
              static_cast<int>(fmi3Fatal) == her::fmi::kFatal, "fmi3Status values");
static_assert(std::is_same_v<fmi3ValueReference, std::uint32_t>);
static_assert(std::is_same_v<fmi3Float64, double> && std::is_same_v<fmi3Int32, int> &&
              std::is_same_v<fmi3Boolean, bool> && std::is_same_v<fmi3Byte, std::uint8_t>);

fmi3Status to_fmi3(Status s) { return static_cast<fmi3Status>(s); }

/// FMI 3.0's logger takes the message as text (not a format) and no instance name.
void emit(const her::fmi::LogSink& sink, const char* name, Status status, const char* category, const char* message) {
    (void)name;
    const auto logger = reinterpret_cast<fmi3LogMessageCallback>(sink.callback);
    logger(sink.env, to_fmi3(status), category, message);
}

her::fmi::LogSink sink_of(fmi3InstanceEnvironment env, fmi3LogMessageCallback logger) {
    her::fmi::LogSink sink;
    if (logger != nullptr) {
        sink.emit = emit;
        sink.callback = reinterpret_cast<her::fmi::LogSink::Callback>(logger);
        sink.env = env;
    }
    return sink;
}

/// Runs body(instance) for a live instance in a legal state (her::fmi::instance_call).
template <class Body>
fmi3Status call(fmi3Instance c, const char* fn, unsigned legal, Body&& body) noexcept {
    return to_fmi3(her::fmi::instance_call(c, fn, legal, std::forward<Body>(body)));
}

/// A Model Exchange function: like call(), but a Co-Simulation instance refuses it.
template <class Body>
fmi3Status me_call(fmi3Instance c, const char* fn, unsigned legal, Body&& body) noexcept {
    return to_fmi3(her::fmi::interface_call(true, c, fn, legal, std::forward<Body>(body)));
}

/// A function this FMU does not provide: logs why and returns fmi3Error.
fmi3Status unsupported(fmi3Instance c, const char* fn, const char* why) noexcept {
    return call(c, fn, mask::Unsupported, [&](Instance& in) { return in.error(fn, why); });
}

/// FMI 3.0 passes the number of values beside the number of value references; every variable here is a scalar.
bool scalars(const Instance& in, std::size_t nvr, std::size_t n_values, const char* fn) {
    if (n_values == nvr) return true;
    in.log(her::fmi::kError, "%s: nValues = %zu but nValueReferences = %zu (this FMU has scalar variables only)", fn,
           n_values, nvr);
    return false;
}

template <VarType V, class T>
fmi3Status get(fmi3Instance c, const char* fn, const fmi3ValueReference vr[], size_t nvr, T values[],
               size_t n_values) noexcept {
    return call(c, fn, mask::Get, [&](Instance& in) {
        if (!scalars(in, nvr, n_values, fn)) return her::fmi::kError;
        return in.get<V>(vr, nvr, values, fn);
    });
}

template <VarType V, class T>
fmi3Status set(fmi3Instance c, const char* fn, unsigned legal, const fmi3ValueReference vr[], size_t nvr,
               const T values[], size_t n_values) noexcept {
    return call(c, fn, legal, [&](Instance& in) {
        if (!scalars(in, nvr, n_values, fn)) return her::fmi::kError;
        return in.set<V>(vr, nvr, values, fn);
    });
}

/// Get/set of a type this FMU has no variables of.
fmi3Status none_of_type(fmi3Instance c, const char* fn, unsigned legal, const fmi3ValueReference vr[], size_t nvr,
                        const char* type) noexcept {
    return call(c, fn, legal, [&](Instance& in) { return in.no_variables_of_type(vr, nvr, type, fn); });
}

}  // namespace

extern "C" {

// ---- common functions -----------------------------------------------------------------------------

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return call(c, "fmi3SetDebugLogging", mask::SetDebugLogging, [&](Instance& in) {
        return in.set_debug_logging(loggingOn, nCategories, categories, "fmi3SetDebugLogging");
    });
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible;
    return her::fmi::instantiate("fmi3InstantiateModelExchange", kFmi3, instanceName, instantiationToken, resourcePath,
                                 sink_of(instanceEnvironment, logMessage), loggingOn, true);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    // hasEventMode, providesIntermediateUpdate and canReturnEarly are false: these requests are not used.
    (void)visible, (void)eventModeUsed, (void)earlyReturnAllowed, (void)requiredIntermediateVariables,
        (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    return her::fmi::instantiate("fmi3InstantiateCoSimulation", kFmi3, instanceName, instantiationToken, resourcePath,
                                 sink_of(instanceEnvironment, logMessage), loggingOn, false);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn, (void)clockUpdate,
        (void)lockPreemption, (void)unlockPreemption;
    emit_message(sink_of(instanceEnvironment, logMessage), instanceName ? instanceName : "HER", her::fmi::kError,
                 "fmi3InstantiateScheduledExecution: this FMU has no ScheduledExecution interface");
    return nullptr;
}

void fmi3FreeInstance(fmi3Instance c) {
    // Freed in any state (also Fatal) so that the importer never leaks an instance.
    delete Instance::from(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined, (void)tolerance;
    const char* fn = "fmi3EnterInitializationMode";
    return call(c, fn, mask::EnterInitializationMode, [&](Instance& in) {
        const Status s = in.setup_experiment(startTime, stopTimeDefined, stopTime, fn);
        return s != her::fmi::kOK ? s : in.enter_initialization_mode();
    });
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    return call(c, "fmi3ExitInitializationMode", mask::ExitInitializationMode,
                [](Instance& in) { return in.exit_initialization_mode("fmi3ExitInitializationMode"); });
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    return me_call(c, "fmi3EnterEventMode", mask::EnterEventMode, [](Instance& in) { return in.enter_event_mode(); });
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    return call(c, "fmi3Terminate", mask::Terminate, [](Instance& in) { return in.terminate(); });
}

fmi3Status fmi3Reset(fmi3Instance c) {
    return call(c, "fmi3Reset", mask::Reset, [](Instance& in) { return in.reset(); });
}

// ---- variables ------------------------------------------------------------------------------------

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    return get<VarType::Real>(c, "fmi3GetFloat64", vr, nvr, values, nValues);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    return get<VarType::Integer>(c, "fmi3GetInt32", vr, nvr, values, nValues);
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    return get<VarType::Boolean>(c, "fmi3GetBoolean", vr, nvr, values, nValues);
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    return get<VarType::String>(c, "fmi3GetString", vr, nvr, values, nValues);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    return set<VarType::Real>(c, "fmi3SetFloat64", mask::SetFloat64, vr, nvr, values, nValues);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    return set<VarType::Integer>(c, "fmi3SetInt32", mask::SetOther, vr, nvr, values, nValues);
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    return set<VarType::Boolean>(c, "fmi3SetBoolean", mask::SetOther, vr, nvr, values, nValues);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    return set<VarType::String>(c, "fmi3SetString", mask::SetOther, vr, nvr, values, nValues);
}

// Types without variables: a call with value references names the variable's actual type.
#define HER_NO_VARIABLES(Type, CType)                                                                          \
    fmi3Status fmi3Get##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CType values[],        \
                             size_t nValues) {                                                                 \
        (void)values, (void)nValues;                                                                           \
        return none_of_type(c, "fmi3Get" #Type, mask::Get, vr, nvr, #Type);                                    \
    }                                                                                                          \
    fmi3Status fmi3Set##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CType values[],  \
                             size_t nValues) {                                                                 \
        (void)values, (void)nValues;                                                                           \
        return none_of_type(c, "fmi3Set" #Type, mask::SetOther, vr, nvr, #Type);                               \
    }
HER_NO_VARIABLES(Float32, fmi3Float32)
HER_NO_VARIABLES(Int8, fmi3Int8)
HER_NO_VARIABLES(UInt8, fmi3UInt8)
HER_NO_VARIABLES(Int16, fmi3Int16)
HER_NO_VARIABLES(UInt16, fmi3UInt16)
HER_NO_VARIABLES(UInt32, fmi3UInt32)
HER_NO_VARIABLES(Int64, fmi3Int64)
HER_NO_VARIABLES(UInt64, fmi3UInt64)
#undef HER_NO_VARIABLES

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return none_of_type(c, "fmi3GetBinary", mask::Get, vr, nvr, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return none_of_type(c, "fmi3SetBinary", mask::SetOther, vr, nvr, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)values;
    return none_of_type(c, "fmi3GetClock", mask::Get, vr, nvr, "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)values;
    return none_of_type(c, "fmi3SetClock", mask::SetOther, vr, nvr, "Clock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t* nDependencies) {
    (void)valueReference, (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies",
                       "variable dependencies are not provided (providesPerElementDependencies=false)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents,
        (void)dependencyKinds, (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies",
                       "variable dependencies are not provided (providesPerElementDependencies=false)");
}

// ---- FMU state ------------------------------------------------------------------------------------

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState* FMUState) {
    return call(c, "fmi3GetFMUState", mask::FMUState,
                [&](Instance& in) { return in.get_fmu_state(FMUState, "fmi3GetFMUState"); });
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    return call(c, "fmi3SetFMUState", mask::FMUState,
                [&](Instance& in) { return in.set_fmu_state(FMUState, "fmi3SetFMUState"); });
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState* FMUState) {
    return call(c, "fmi3FreeFMUState", mask::FMUState,
                [&](Instance& in) { return in.free_fmu_state(FMUState, "fmi3FreeFMUState"); });
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t* size) {
    return call(c, "fmi3SerializedFMUStateSize", mask::FMUState,
                [&](Instance& in) { return in.serialized_fmu_state_size(FMUState, size, "fmi3SerializedFMUStateSize"); });
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    return call(c, "fmi3SerializeFMUState", mask::FMUState,
                [&](Instance& in) { return in.serialize_fmu_state(FMUState, serializedState, size, "fmi3SerializeFMUState"); });
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState* FMUState) {
    return call(c, "fmi3DeserializeFMUState", mask::FMUState, [&](Instance& in) {
        return in.deserialize_fmu_state(serializedState, size, FMUState, "fmi3DeserializeFMUState");
    });
}

// ---- derivatives ----------------------------------------------------------------------------------

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    const char* fn = "fmi3GetDirectionalDerivative";
    return call(c, fn, mask::GetDerivative, [&](Instance& in) {
        if (nSeed != nKnowns || nSensitivity != nUnknowns) {
            in.log(her::fmi::kError, "%s: nSeed = %zu and nSensitivity = %zu must equal nKnowns = %zu and nUnknowns = "
                                     "%zu (scalar variables)", fn, nSeed, nSensitivity, nKnowns, nUnknowns);
            return her::fmi::kError;
        }
        return in.get_derivative_product(unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity, false, fn);
    });
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    const char* fn = "fmi3GetAdjointDerivative";
    return call(c, fn, mask::GetDerivative, [&](Instance& in) {
        if (nSeed != nUnknowns || nSensitivity != nKnowns) {
            in.log(her::fmi::kError, "%s: nSeed = %zu and nSensitivity = %zu must equal nUnknowns = %zu and nKnowns = "
                                     "%zu (scalar variables)", fn, nSeed, nSensitivity, nUnknowns, nKnowns);
            return her::fmi::kError;
        }
        return in.get_derivative_product(unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity, true, fn);
    });
}

// ---- configuration, clocks, scheduled execution: not provided ----------------------------------------

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return unsupported(c, "fmi3EnterConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return unsupported(c, "fmi3ExitConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)intervals, (void)qualifiers;
    return none_of_type(c, "fmi3GetIntervalDecimal", mask::Get, vr, nvr, "Clock");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)counters, (void)resolutions, (void)qualifiers;
    return none_of_type(c, "fmi3GetIntervalFraction", mask::Get, vr, nvr, "Clock");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)shifts;
    return none_of_type(c, "fmi3GetShiftDecimal", mask::Get, vr, nvr, "Clock");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)counters, (void)resolutions;
    return none_of_type(c, "fmi3GetShiftFraction", mask::Get, vr, nvr, "Clock");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)intervals;
    return none_of_type(c, "fmi3SetIntervalDecimal", mask::SetOther, vr, nvr, "Clock");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters, (void)resolutions;
    return none_of_type(c, "fmi3SetIntervalFraction", mask::SetOther, vr, nvr, "Clock");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    (void)shifts;
    return none_of_type(c, "fmi3SetShiftDecimal", mask::SetOther, vr, nvr, "Clock");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters, (void)resolutions;
    return none_of_type(c, "fmi3SetShiftFraction", mask::SetOther, vr, nvr, "Clock");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return unsupported(c, "fmi3EvaluateDiscreteStates", "this FMU has no clocks");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition", "this FMU has no ScheduledExecution interface");
}

// ---- Model Exchange -------------------------------------------------------------------------------

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean* discreteStatesNeedUpdate,
                                    fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged,
                                    fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined,
                                    fmi3Float64* nextEventTime) {
    const char* fn = "fmi3UpdateDiscreteStates";
    return me_call(c, fn, mask::UpdateDiscreteStates, [&](Instance& in) {
        if (in.null_pointer(discreteStatesNeedUpdate, fn, "discreteStatesNeedUpdate") ||
            in.null_pointer(terminateSimulation, fn, "terminateSimulation") ||
            in.null_pointer(nominalsOfContinuousStatesChanged, fn, "nominalsOfContinuousStatesChanged") ||
            in.null_pointer(valuesOfContinuousStatesChanged, fn, "valuesOfContinuousStatesChanged") ||
            in.null_pointer(nextEventTimeDefined, fn, "nextEventTimeDefined") ||
            in.null_pointer(nextEventTime, fn, "nextEventTime"))
            return her::fmi::kError;
        her::fmi::EventUpdate u;
        const Status s = in.update_discrete_states(u);
        *discreteStatesNeedUpdate = u.discrete_states_need_update;
        *terminateSimulation = u.terminate_simulation;
        *nominalsOfContinuousStatesChanged = u.nominals_changed;
        *valuesOfContinuousStatesChanged = u.values_changed;
        *nextEventTimeDefined = u.next_event_time_defined;
        *nextEventTime = u.next_event_time;
        return s;
    });
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return me_call(c, "fmi3EnterContinuousTimeMode", mask::EnterContinuousTimeMode,
                   [](Instance& in) { return in.enter_continuous_time_mode(); });
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    const char* fn = "fmi3CompletedIntegratorStep";
    return me_call(c, fn, mask::CompletedIntegratorStep, [&](Instance& in) {
        if (in.null_pointer(enterEventMode, fn, "enterEventMode") ||
            in.null_pointer(terminateSimulation, fn, "terminateSimulation"))
            return her::fmi::kError;
        bool enter = false, terminate = false;
        const Status s = in.completed_integrator_step(enter, terminate, fn);
        *enterEventMode = enter;
        *terminateSimulation = terminate;
        return s;
    });
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    return me_call(c, "fmi3SetTime", mask::SetTime, [&](Instance& in) { return in.set_time(time, "fmi3SetTime"); });
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return me_call(c, "fmi3SetContinuousStates", mask::SetContinuousStates, [&](Instance& in) {
        return in.set_continuous_states(continuousStates, nContinuousStates, "fmi3SetContinuousStates");
    });
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates) {
    return me_call(c, "fmi3GetContinuousStateDerivatives", mask::GetContinuousStateDerivatives, [&](Instance& in) {
        return in.get_derivatives(derivatives, nContinuousStates, "fmi3GetContinuousStateDerivatives");
    });
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    return me_call(c, "fmi3GetEventIndicators", mask::GetEventIndicators, [&](Instance& in) {
        return in.get_event_indicators(eventIndicators, nEventIndicators, "fmi3GetEventIndicators");
    });
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return me_call(c, "fmi3GetContinuousStates", mask::GetContinuousStates, [&](Instance& in) {
        return in.get_continuous_states(continuousStates, nContinuousStates, "fmi3GetContinuousStates");
    });
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates) {
    return me_call(c, "fmi3GetNominalsOfContinuousStates", mask::GetNominalsOfContinuousStates, [&](Instance& in) {
        return in.get_nominals_of_continuous_states(nominals, nContinuousStates, "fmi3GetNominalsOfContinuousStates");
    });
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t* nEventIndicators) {
    const char* fn = "fmi3GetNumberOfEventIndicators";
    return me_call(c, fn, mask::GetNumberOf, [&](Instance& in) {
        if (in.null_pointer(nEventIndicators, fn, "nEventIndicators")) return her::fmi::kError;
        *nEventIndicators = static_cast<size_t>(her::kNumEventIndicators);
        return her::fmi::kOK;
    });
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t* nContinuousStates) {
    const char* fn = "fmi3GetNumberOfContinuousStates";
    return me_call(c, fn, mask::GetNumberOf, [&](Instance& in) {
        if (in.null_pointer(nContinuousStates, fn, "nContinuousStates")) return her::fmi::kError;
        *nContinuousStates = her::fmi::kNumStates;
        return her::fmi::kOK;
    });
}

// ---- Co-Simulation --------------------------------------------------------------------------------

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    return unsupported(c, "fmi3EnterStepMode", "this FMU has no event mode in Co-Simulation (hasEventMode=false)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)orders, (void)values, (void)nValues;
    const char* fn = "fmi3GetOutputDerivatives";
    return call(c, fn, mask::Get, [&](Instance& in) {
        if (nvr == 0) return her::fmi::kOK;
        return in.error(fn, "output derivatives are not provided (maxOutputDerivativeOrder=0)");
    });
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* eventHandlingNeeded,
                      fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    const char* fn = "fmi3DoStep";
    return call(c, fn, mask::DoStep, [&](Instance& in) {
        if (in.null_pointer(eventHandlingNeeded, fn, "eventHandlingNeeded") ||
            in.null_pointer(terminateSimulation, fn, "terminateSimulation") ||
            in.null_pointer(earlyReturn, fn, "earlyReturn") ||
            in.null_pointer(lastSuccessfulTime, fn, "lastSuccessfulTime"))
            return her::fmi::kError;
        const Status s = in.do_step(currentCommunicationPoint, communicationStepSize, fn);
        *eventHandlingNeeded = false;
        *earlyReturn = false;
        *terminateSimulation = s == her::fmi::kDiscard && in.terminated();
        *lastSuccessfulTime = in.last_successful_time();
        return s;
    });
}

}  // extern "C"
