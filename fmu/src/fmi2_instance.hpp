// One FMI 2.0 instance of the HER plant, Co-Simulation or Model Exchange: the state machine (a bitmask of
// legal states per call, as in the modelica Reference-FMUs), logging through the importer's callback, variable
// access through the value-reference table (variables.hpp), stepping (CS), continuous states, derivatives and
// directional derivatives (ME), and FMU states. Knows nothing of wheels.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "fmi2/fmi2Functions.h"
#include "plant/plant.hpp"
#include "plant/terrain.hpp"
#include "variables.hpp"

#if defined(__GNUC__) || defined(__clang__)
#define HER_PRINTF_FORMAT(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define HER_PRINTF_FORMAT(fmt, args)
#endif

namespace her::fmi {

/// The FMI 2.0 Co-Simulation (section 4.2.4) and Model Exchange (section 3.2.3) states, one bit each.
/// A CS instance never enters the ME-only states and vice versa, so one mask per call serves both.
enum Phase : unsigned {
    kInstantiated = 1u << 0,
    kInitializationMode = 1u << 1,
    kStepComplete = 1u << 2,
    kStepInProgress = 1u << 3,  ///< never entered: fmi2DoStep is synchronous
    kStepFailed = 1u << 4,
    kStepCanceled = 1u << 5,    ///< never entered
    kTerminated = 1u << 6,
    kError = 1u << 7,
    kFatal = 1u << 8,
    kEventMode = 1u << 9,           ///< Model Exchange only
    kContinuousTimeMode = 1u << 10, ///< Model Exchange only
};

/// Legal states of every call (FMI 2.0 Co-Simulation and Model Exchange state tables).
namespace mask {
inline constexpr unsigned kAny = kInstantiated | kInitializationMode | kStepComplete | kStepInProgress | kStepFailed |
                                 kStepCanceled | kTerminated | kError | kEventMode | kContinuousTimeMode;
inline constexpr unsigned kModelExchangeRunning = kEventMode | kContinuousTimeMode;
inline constexpr unsigned SetDebugLogging = kAny;
inline constexpr unsigned FreeInstance = kAny & ~kStepInProgress;
inline constexpr unsigned SetupExperiment = kInstantiated;
inline constexpr unsigned EnterInitializationMode = kInstantiated;
inline constexpr unsigned ExitInitializationMode = kInitializationMode;
inline constexpr unsigned Terminate = kStepComplete | kStepFailed | kModelExchangeRunning;
inline constexpr unsigned Reset = FreeInstance;
inline constexpr unsigned Get = kInitializationMode | kStepComplete | kStepFailed | kStepCanceled | kTerminated | kError |
                                kModelExchangeRunning;
inline constexpr unsigned SetReal = kInstantiated | kInitializationMode | kStepComplete | kModelExchangeRunning;
inline constexpr unsigned SetOther = kInstantiated | kInitializationMode | kStepComplete | kEventMode;
inline constexpr unsigned FMUstate = FreeInstance;
inline constexpr unsigned GetDirectionalDerivative = Get;
inline constexpr unsigned SetRealInputDerivatives = kInstantiated | kInitializationMode | kStepComplete;
inline constexpr unsigned GetRealOutputDerivatives = kStepComplete | kStepFailed | kStepCanceled | kTerminated | kError;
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
inline constexpr unsigned GetEventIndicators = kInitializationMode | kModelExchangeRunning | kTerminated | kError;
inline constexpr unsigned GetContinuousStates = GetEventIndicators;
inline constexpr unsigned GetDerivatives = kModelExchangeRunning | kTerminated | kError;
inline constexpr unsigned GetNominalsOfContinuousStates = kInstantiated | kModelExchangeRunning | kTerminated | kError;
}  // namespace mask

/// Log categories of modelDescription.xml, in this order.
enum class LogCategory : unsigned { Events, StatusWarning, StatusDiscard, StatusError, StatusFatal, All };
inline constexpr const char* kLogCategoryNames[] = {"logEvents", "logStatusWarning", "logStatusDiscard",
                                                    "logStatusError", "logStatusFatal", "logAll"};
inline constexpr const char* kLogCategoryDescriptions[] = {
    "lifecycle and debug messages", "messages with status fmi2Warning", "messages with status fmi2Discard",
    "messages with status fmi2Error", "messages with status fmi2Fatal", "all categories"};
inline constexpr std::size_t kNumLogCategories = sizeof(kLogCategoryNames) / sizeof(kLogCategoryNames[0]);

/// A copy of everything that makes up the instance's FMU state (fmi2GetFMUstate).
struct Snapshot {
    static constexpr std::uint64_t kTag = 0x48455253'4e415031ull;  // "HERSNAP1"
    std::uint64_t tag = kTag;  ///< first member: recognises handles made by this FMU (best effort)
    unsigned phase = kInstantiated;
    HerParams params;
    TerrainSpec terrain;
    double torque[2] = {0.0, 0.0};
    bool plant_ready = false;  ///< the plant was initialized with `params`/`terrain`
    HerState plant_state;
    double time = 0.0, start_time = 0.0, stop_time = 0.0, last_successful_time = 0.0;
    bool stop_time_defined = false;
    std::uint8_t stop_reason = 0;  ///< StepStatus of the step that failed (0: Ok, none)
    bool model_exchange = false;   ///< made by a Model Exchange instance (restored only into one)
};

/// Serialized FMU state: header, payload, FNV-1a checksum (see fmi2_instance.cpp).
std::size_t serialized_size(const Snapshot& s);
void serialize(const Snapshot& s, unsigned char* out);  ///< writes serialized_size(s) bytes
/// Parses `size` bytes into `s`; returns "" or what is wrong with the buffer.
std::string deserialize(const unsigned char* in, std::size_t size, Snapshot& s);

/// Decodes an fmuResourceLocation (file:// URI with percent-encoding, or a plain path) into a directory.
/// Returns "" on success, otherwise what is wrong; a null or empty location gives an empty directory.
std::string resource_directory(const char* location, std::string& dir);

class Instance {
public:
    static constexpr std::uint64_t kTag = 0x48455246'4d553230ull;  // "HERFMU20"

    Instance(const char* name, const fmi2CallbackFunctions& callbacks, bool logging_on, std::string resource_dir,
             bool model_exchange = false);
    ~Instance();
    Instance(const Instance&) = delete;
    Instance& operator=(const Instance&) = delete;

    /// True when `c` points to a live instance (non-null and tagged).
    static Instance* from(fmi2Component c) noexcept;

    // --- logging -----------------------------------------------------------------------------------
    /// Sends a printf-formatted message through the logger callback when its category is enabled:
    /// Discard/Error/Fatal messages unless their category was switched off, others only with debug logging on.
    void log(fmi2Status status, const char* fmt, ...) const noexcept HER_PRINTF_FORMAT(3, 4);
    void log_event(const char* fmt, ...) const noexcept HER_PRINTF_FORMAT(2, 3);
    bool event_logging() const noexcept;
    fmi2Status set_debug_logging(bool on, std::size_t n, const fmi2String categories[]);

    // --- state machine -----------------------------------------------------------------------------
    unsigned phase() const noexcept { return phase_; }
    /// Instantiated as fmi2ModelExchange (otherwise fmi2CoSimulation).
    bool model_exchange() const noexcept { return model_exchange_; }
    /// Checks the current state against `legal`; logs "fn: illegal call in state X" and returns false otherwise.
    bool allowed(unsigned legal, const char* fn) const noexcept;
    /// Records the outcome of a call: fmi2Error moves to the Error state, fmi2Fatal to Fatal.
    void after_call(fmi2Status status) noexcept;
    static const char* phase_name(unsigned phase) noexcept;

    // --- lifecycle ---------------------------------------------------------------------------------
    fmi2Status setup_experiment(bool tolerance_defined, double tolerance, double start, bool stop_defined, double stop);
    fmi2Status enter_initialization_mode();
    fmi2Status exit_initialization_mode();
    fmi2Status terminate();
    fmi2Status reset();

    // --- variables ---------------------------------------------------------------------------------
    fmi2Status get_real(const fmi2ValueReference vr[], std::size_t n, fmi2Real value[]);
    fmi2Status get_integer(const fmi2ValueReference vr[], std::size_t n, fmi2Integer value[]);
    fmi2Status get_boolean(const fmi2ValueReference vr[], std::size_t n, fmi2Boolean value[]);
    fmi2Status get_string(const fmi2ValueReference vr[], std::size_t n, fmi2String value[]);
    fmi2Status set_real(const fmi2ValueReference vr[], std::size_t n, const fmi2Real value[], const char* fn);
    fmi2Status set_integer(const fmi2ValueReference vr[], std::size_t n, const fmi2Integer value[]);
    fmi2Status set_boolean(const fmi2ValueReference vr[], std::size_t n, const fmi2Boolean value[]);
    fmi2Status set_string(const fmi2ValueReference vr[], std::size_t n, const fmi2String value[]);

    // --- co-simulation -----------------------------------------------------------------------------
    fmi2Status do_step(double t, double h);
    // Status kinds arrive as int (see enum_bits in fmi2_functions.cpp): any value is answered.
    fmi2Status get_status(int kind, fmi2Status* value);
    fmi2Status get_real_status(int kind, fmi2Real* value);
    fmi2Status get_integer_status(int kind, fmi2Integer* value);
    fmi2Status get_boolean_status(int kind, fmi2Boolean* value);
    fmi2Status get_string_status(int kind, fmi2String* value);

    // --- model exchange ----------------------------------------------------------------------------
    // The continuous states are HerState::q (x, y, alpha, vx, vy, omega). The warm start of the wheel-position
    // solve is internal: the one of the initialization (or of the last FMU state restored), never changed by
    // fmi2SetContinuousStates, so derivatives and outputs are a pure function of (states, inputs).
    fmi2Status enter_event_mode();
    fmi2Status new_discrete_states(fmi2EventInfo* info);
    fmi2Status enter_continuous_time_mode();
    fmi2Status completed_integrator_step(fmi2Boolean* enter_event_mode, fmi2Boolean* terminate_simulation);
    fmi2Status set_time(double t);
    fmi2Status set_continuous_states(const fmi2Real x[], std::size_t nx);
    fmi2Status get_derivatives(fmi2Real dx[], std::size_t nx);
    fmi2Status get_event_indicators(fmi2Real z[], std::size_t nz);
    fmi2Status get_continuous_states(fmi2Real x[], std::size_t nx);
    fmi2Status get_nominals_of_continuous_states(fmi2Real x_nominal[], std::size_t nx);
    /// Directional derivative of derivatives/Real outputs (unknowns) along states/inputs (knowns), by
    /// central finite differences of the plant: one pair of model evaluations per known with a non-zero
    /// seed, step 1e-6 max(1, |value|). Model Exchange instances only.
    fmi2Status get_directional_derivative(const fmi2ValueReference unknown[], std::size_t n_unknown,
                                          const fmi2ValueReference known[], std::size_t n_known,
                                          const fmi2Real dv_known[], fmi2Real dv_unknown[]);

    // --- FMU state ---------------------------------------------------------------------------------
    fmi2Status get_fmu_state(fmi2FMUstate* state);
    fmi2Status set_fmu_state(fmi2FMUstate state);
    fmi2Status free_fmu_state(fmi2FMUstate* state);
    fmi2Status serialized_fmu_state_size(fmi2FMUstate state, std::size_t* size);
    fmi2Status serialize_fmu_state(fmi2FMUstate state, fmi2Byte out[], std::size_t size);
    fmi2Status deserialize_fmu_state(const fmi2Byte in[], std::size_t size, fmi2FMUstate* state);

    /// A status-only error: logs "fn: message" with fmi2Error and returns fmi2Error.
    fmi2Status error(const char* fn, const char* what) const noexcept;

private:
    /// The table's view of this instance; F_hold may be null when no calculated parameter is read.
    Bindings bindings(const double* F_hold, const double* der = nullptr) noexcept;
    /// True when one of vr[0..n) is a state-derivative row (the reader must compute dq/dt).
    static bool reads_derivatives(const fmi2ValueReference vr[], std::size_t n) noexcept;
    /// Plant readiness check shared by the ME functions (initializes it in initialization mode).
    fmi2Status need_plant(const char* fn);
    /// Initializes the plant if parameters changed since the last initialization (init mode only).
    fmi2Status ensure_plant(const char* fn);
    /// Before reading calculated parameters or outputs: the plant must be initialized and see the inputs.
    fmi2Status prepare_read(const fmi2ValueReference vr[], std::size_t n, const char* fn);
    /// Checks that variable vr may be set now; returns its row or nullptr after logging why not.
    const VarInfo* settable(fmi2ValueReference vr, VarType type, const char* fn);
    const VarInfo* readable(fmi2ValueReference vr, VarType type, const char* fn) const;
    /// The live state behind a handle (looked up in the library's state table, never dereferenced
    /// first); nullptr after logging why when it is null, foreign or freed.
    Snapshot* snapshot_from(fmi2FMUstate state, const char* fn) const;
    /// Frees the FMU states this instance made that the importer did not free (fmi2FreeInstance).
    void free_owned_states() noexcept;
    void take(Snapshot& s) const;
    fmi2Status restore(const Snapshot& s);
    void set_defaults();

    std::uint64_t tag_ = kTag;  // first member, see from()
    std::string name_;
    fmi2CallbackLogger logger_ = nullptr;
    fmi2ComponentEnvironment env_ = nullptr;
    bool logging_on_ = false;
    unsigned categories_on_ = 0;  ///< bit i: LogCategory i enabled
    std::string resource_dir_;

    unsigned phase_ = kInstantiated;
    bool model_exchange_ = false;
    HerParams params_;
    TerrainSpec terrain_;
    double torque_[2] = {0.0, 0.0};
    Plant plant_;
    const HerOutputs blank_outputs_{};  ///< bound instead of the plant's outputs before initialization
    const double blank_F_hold_ = 0.0;
    bool plant_ready_ = false;  ///< plant_ initialized with params_/terrain_ (false after a parameter change)

    double time_ = 0.0, start_time_ = 0.0, stop_time_ = 0.0, last_successful_time_ = 0.0;
    bool stop_time_defined_ = false;
    /// Why the last fmi2DoStep discarded (Ok: it did not). Flipped and EndOfTerrain end the run
    /// (fmi2Terminated); from then on the outputs are `final_outputs_`: the last valid state with the
    /// flag of the reason set, even though that state itself is still valid.
    StepStatus stop_reason_ = StepStatus::Ok;
    HerOutputs final_outputs_{};
    bool terminated() const noexcept {
        return stop_reason_ == StepStatus::Flipped || stop_reason_ == StepStatus::EndOfTerrain;
    }
    /// Latches reason and freezes the outputs (no allocation).
    void latch_stop(StepStatus reason) noexcept;
};

}  // namespace her::fmi
