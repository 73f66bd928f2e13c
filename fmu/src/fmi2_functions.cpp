// The exported FMI 2.0 API of HER.so: common, Co-Simulation and Model Exchange functions.
// Every function checks the instance handle and its state against the call's mask, runs inside one
// try/catch (nothing crosses the C boundary), and leaves through one exit that records the worst status.
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <string>
#include <utility>

#include "fmi2/fmi2Functions.h"
#include "fmi2_instance.hpp"

using her::fmi::Instance;
namespace mask = her::fmi::mask;

namespace {

/// Runs body(instance) for a live instance in a legal state; turns exceptions into fmi2Error/fmi2Fatal.
template <class Body>
fmi2Status call(fmi2Component c, const char* fn, unsigned legal, Body&& body) noexcept {
    Instance* in = Instance::from(c);
    if (in == nullptr) return fmi2Error;  // no instance: nobody to log to
    fmi2Status status = fmi2Error;
    if (in->allowed(legal, fn)) {
        try {
            status = body(*in);
        } catch (const std::bad_alloc&) {
            in->log(fmi2Error, "%s: out of memory", fn);
            status = fmi2Error;
        } catch (const std::exception& e) {
            in->log(fmi2Error, "%s: %s", fn, e.what());
            status = fmi2Error;
        } catch (...) {
            in->log(fmi2Fatal, "%s: unknown exception", fn);
            status = fmi2Fatal;
        }
    }
    in->after_call(status);
    return status;
}

/// A function this FMU does not implement: logs why and returns fmi2Error.
fmi2Status unsupported(fmi2Component c, const char* fn, const char* why) noexcept {
    Instance* in = Instance::from(c);
    if (in == nullptr) return fmi2Error;
    in->log(fmi2Error, "%s: %s", fn, why);
    in->after_call(fmi2Error);
    return fmi2Error;
}

/// The int value of an enum argument. Importers (C code, Python ctypes) may pass any int; reading an
/// out-of-range value through the C++ enum type is undefined behaviour (UBSan: "not a valid value for
/// type 'fmi2StatusKind'"), so enum arguments are copied out as their int bits and only compared as int.
template <class E>
int enum_bits(const E& e) noexcept {
    static_assert(sizeof(E) == sizeof(int), "FMI enums are int-sized");
    int v = 0;
    std::memcpy(&v, &e, sizeof v);
    return v;
}

/// A Model Exchange function: like call(), but a Co-Simulation instance refuses it with a message that says so.
template <class Body>
fmi2Status me_call(fmi2Component c, const char* fn, unsigned legal, Body&& body) noexcept {
    Instance* in = Instance::from(c);
    if (in == nullptr) return fmi2Error;
    if (!in->model_exchange()) {
        in->log(fmi2Error, "%s: a Model Exchange function, but this instance was instantiated as Co-Simulation", fn);
        in->after_call(fmi2Error);
        return fmi2Error;
    }
    return call(c, fn, legal, std::forward<Body>(body));
}

/// Logs through the importer's callback before an instance exists.
void log_instantiate(const fmi2CallbackFunctions* f, fmi2String name, const char* fmt, ...) noexcept
    HER_PRINTF_FORMAT(3, 4);
void log_instantiate(const fmi2CallbackFunctions* f, fmi2String name, const char* fmt, ...) noexcept {
    if (f == nullptr || f->logger == nullptr) return;
    char text[1024];
    std::va_list args;
    va_start(args, fmt);
    std::vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    char escaped[2 * sizeof text];
    std::size_t j = 0;
    for (std::size_t i = 0; text[i] != '\0' && j + 2 < sizeof escaped; ++i) {
        escaped[j++] = text[i];
        if (text[i] == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    f->logger(f->componentEnvironment, name ? name : "HER", fmi2Error, "logStatusError", escaped);
}

}  // namespace

extern "C" {

// ---- common functions -----------------------------------------------------------------------------

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return call(c, "fmi2SetDebugLogging", mask::SetDebugLogging, [&](Instance& in) {
        return in.set_debug_logging(loggingOn != fmi2False, nCategories, categories);
    });
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    try {
        if (functions == nullptr) return nullptr;
        const int type = enum_bits(fmuType);
        if (type != static_cast<int>(fmi2CoSimulation) && type != static_cast<int>(fmi2ModelExchange)) {
            log_instantiate(functions, instanceName,
                            "fmi2Instantiate: fmuType %d is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)",
                            type);
            return nullptr;
        }
        if (fmuGUID == nullptr || std::strcmp(fmuGUID, her::fmi::kGuid) != 0) {
            log_instantiate(functions, instanceName, "fmi2Instantiate: GUID %s does not match this FMU's %s",
                            fmuGUID ? fmuGUID : "(null)", her::fmi::kGuid);
            return nullptr;
        }
        std::string dir;
        const std::string bad = her::fmi::resource_directory(fmuResourceLocation, dir);
        if (!bad.empty()) {
            log_instantiate(functions, instanceName, "fmi2Instantiate: %s", bad.c_str());
            return nullptr;
        }
        return new Instance(instanceName, *functions, loggingOn != fmi2False, std::move(dir),
                            type == static_cast<int>(fmi2ModelExchange));
    } catch (const std::bad_alloc&) {
        log_instantiate(functions, instanceName, "fmi2Instantiate: out of memory");
    } catch (...) {
        log_instantiate(functions, instanceName, "fmi2Instantiate: unexpected exception");
    }
    return nullptr;
}

void fmi2FreeInstance(fmi2Component c) {
    // Freed in any state (also Fatal) so that the importer never leaks an instance.
    delete Instance::from(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    return call(c, "fmi2SetupExperiment", mask::SetupExperiment, [&](Instance& in) {
        return in.setup_experiment(toleranceDefined != fmi2False, tolerance, startTime, stopTimeDefined != fmi2False,
                                   stopTime);
    });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return call(c, "fmi2EnterInitializationMode", mask::EnterInitializationMode,
                [](Instance& in) { return in.enter_initialization_mode(); });
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return call(c, "fmi2ExitInitializationMode", mask::ExitInitializationMode,
                [](Instance& in) { return in.exit_initialization_mode(); });
}

fmi2Status fmi2Terminate(fmi2Component c) {
    return call(c, "fmi2Terminate", mask::Terminate, [](Instance& in) { return in.terminate(); });
}

fmi2Status fmi2Reset(fmi2Component c) {
    return call(c, "fmi2Reset", mask::Reset, [](Instance& in) { return in.reset(); });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return call(c, "fmi2GetReal", mask::Get, [&](Instance& in) { return in.get_real(vr, nvr, value); });
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return call(c, "fmi2GetInteger", mask::Get, [&](Instance& in) { return in.get_integer(vr, nvr, value); });
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return call(c, "fmi2GetBoolean", mask::Get, [&](Instance& in) { return in.get_boolean(vr, nvr, value); });
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return call(c, "fmi2GetString", mask::Get, [&](Instance& in) { return in.get_string(vr, nvr, value); });
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return call(c, "fmi2SetReal", mask::SetReal,
                [&](Instance& in) { return in.set_real(vr, nvr, value, "fmi2SetReal"); });
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return call(c, "fmi2SetInteger", mask::SetOther, [&](Instance& in) { return in.set_integer(vr, nvr, value); });
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return call(c, "fmi2SetBoolean", mask::SetOther, [&](Instance& in) { return in.set_boolean(vr, nvr, value); });
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return call(c, "fmi2SetString", mask::SetOther, [&](Instance& in) { return in.set_string(vr, nvr, value); });
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    return call(c, "fmi2GetFMUstate", mask::FMUstate, [&](Instance& in) { return in.get_fmu_state(FMUstate); });
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return call(c, "fmi2SetFMUstate", mask::FMUstate, [&](Instance& in) { return in.set_fmu_state(FMUstate); });
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    return call(c, "fmi2FreeFMUstate", mask::FMUstate, [&](Instance& in) { return in.free_fmu_state(FMUstate); });
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t* size) {
    return call(c, "fmi2SerializedFMUstateSize", mask::FMUstate,
                [&](Instance& in) { return in.serialized_fmu_state_size(FMUstate, size); });
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return call(c, "fmi2SerializeFMUstate", mask::FMUstate,
                [&](Instance& in) { return in.serialize_fmu_state(FMUstate, serializedState, size); });
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate* FMUstate) {
    return call(c, "fmi2DeSerializeFMUstate", mask::FMUstate,
                [&](Instance& in) { return in.deserialize_fmu_state(serializedState, size, FMUstate); });
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    return call(c, "fmi2GetDirectionalDerivative", mask::GetDirectionalDerivative, [&](Instance& in) {
        return in.get_directional_derivative(vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
    });
}

// ---- Model Exchange -------------------------------------------------------------------------------

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    return me_call(c, "fmi2EnterEventMode", mask::EnterEventMode, [](Instance& in) { return in.enter_event_mode(); });
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* fmi2eventInfo) {
    return me_call(c, "fmi2NewDiscreteStates", mask::NewDiscreteStates,
                   [&](Instance& in) { return in.new_discrete_states(fmi2eventInfo); });
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return me_call(c, "fmi2EnterContinuousTimeMode", mask::EnterContinuousTimeMode,
                   [](Instance& in) { return in.enter_continuous_time_mode(); });
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode, fmi2Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return me_call(c, "fmi2CompletedIntegratorStep", mask::CompletedIntegratorStep, [&](Instance& in) {
        return in.completed_integrator_step(enterEventMode, terminateSimulation);
    });
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    return me_call(c, "fmi2SetTime", mask::SetTime, [&](Instance& in) { return in.set_time(time); });
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return me_call(c, "fmi2SetContinuousStates", mask::SetContinuousStates,
                   [&](Instance& in) { return in.set_continuous_states(x, nx); });
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return me_call(c, "fmi2GetDerivatives", mask::GetDerivatives,
                   [&](Instance& in) { return in.get_derivatives(derivatives, nx); });
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    return me_call(c, "fmi2GetEventIndicators", mask::GetEventIndicators,
                   [&](Instance& in) { return in.get_event_indicators(eventIndicators, ni); });
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return me_call(c, "fmi2GetContinuousStates", mask::GetContinuousStates,
                   [&](Instance& in) { return in.get_continuous_states(x, nx); });
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return me_call(c, "fmi2GetNominalsOfContinuousStates", mask::GetNominalsOfContinuousStates,
                   [&](Instance& in) { return in.get_nominals_of_continuous_states(x_nominal, nx); });
}

// ---- Co-Simulation --------------------------------------------------------------------------------

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return call(c, "fmi2SetRealInputDerivatives", mask::SetRealInputDerivatives, [&](Instance& in) {
        const char* fn = "fmi2SetRealInputDerivatives";
        if (nvr == 0) return fmi2OK;
        if (vr == nullptr || order == nullptr || value == nullptr)
            return in.error(fn, "vr[], order[] or value[] is a null pointer");
        for (size_t i = 0; i < nvr; ++i) {
            if (order[i] < 1) {
                in.log(fmi2Error, "%s: order %d of value reference %u is invalid (must be >= 1)", fn,
                       static_cast<int>(order[i]), vr[i]);
                return fmi2Error;
            }
        }
        return in.error(fn, "input derivatives are not supported (canInterpolateInputs=false): "
                            "inputs are held constant over a step");
    });
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)order, (void)value;
    return call(c, "fmi2GetRealOutputDerivatives", mask::GetRealOutputDerivatives, [&](Instance& in) {
        if (nvr == 0) return fmi2OK;
        return in.error("fmi2GetRealOutputDerivatives",
                        "output derivatives are not provided (maxOutputDerivativeOrder=0)");
    });
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return call(c, "fmi2DoStep", mask::DoStep,
                [&](Instance& in) { return in.do_step(currentCommunicationPoint, communicationStepSize); });
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance* in = Instance::from(c);
    if (in == nullptr) return fmi2Error;
    if (!(in->phase() & mask::CancelStep))
        return unsupported(c, "fmi2CancelStep", "fmi2DoStep is synchronous (canRunAsynchronuously=false): no step to cancel");
    return call(c, "fmi2CancelStep", mask::CancelStep, [](Instance&) { return fmi2OK; });
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    return call(c, "fmi2GetStatus", mask::GetStatus, [&](Instance& in) { return in.get_status(enum_bits(s), value); });
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    return call(c, "fmi2GetRealStatus", mask::GetStatus, [&](Instance& in) { return in.get_real_status(enum_bits(s), value); });
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    return call(c, "fmi2GetIntegerStatus", mask::GetStatus,
                [&](Instance& in) { return in.get_integer_status(enum_bits(s), value); });
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    return call(c, "fmi2GetBooleanStatus", mask::GetStatus,
                [&](Instance& in) { return in.get_boolean_status(enum_bits(s), value); });
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    return call(c, "fmi2GetStringStatus", mask::GetStatus,
                [&](Instance& in) { return in.get_string_status(enum_bits(s), value); });
}

}  // extern "C"
