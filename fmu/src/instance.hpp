// One instance of the HER plant, Co-Simulation or Model Exchange, for either FMI standard: variable access
// through the value-reference table (variables.hpp), the lifecycle, stepping (CS, instance.cpp), continuous
// states and (directional, adjoint) derivatives (ME, model_exchange.cpp) and FMU states (fmu_state.cpp).
// The standards' C APIs (fmi2_functions.cpp, fmi3_functions.cpp) convert their types and call these.
// The physics (plant/) knows nothing of FMI; this class knows nothing of wheels.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>

#include "fmu_base.hpp"
#include "plant/plant.hpp"
#include "plant/terrain.hpp"
#include "variables.hpp"

namespace her::fmi {

using ValueRef = std::uint32_t;

/// What an instance needs to know of its FMI standard: the token and the names in its messages.
struct Standard {
    int version;                ///< 2 or 3
    const char* token;          ///< GUID (2.0) or instantiationToken (3.0); hashed into serialized states
    const char* type_names[4];  ///< spelling of VarType Real, Integer, Boolean, String in this standard
    const char* size_function;  ///< the serialized-state size function (named in messages)
    const char* token_name;     ///< "GUID" (2.0) or "instantiationToken" (3.0), named in messages
};

/// A copy of everything that makes up the instance's FMU state (Get FMU state).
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

/// Serialized FMU state: header, payload, FNV-1a checksum (see fmu_state.cpp); `token` is the
/// standard's GUID/instantiation token (a state of another FMU or standard is refused).
std::size_t serialized_size(const Snapshot& s, const char* token);
void serialize(const Snapshot& s, const char* token, unsigned char* out);  ///< writes serialized_size() bytes
/// Parses `size` bytes into `s`; returns "" or what is wrong with the buffer.
std::string deserialize(const unsigned char* in, std::size_t size, const char* token, Snapshot& s);

/// What an event update reports (FMI 2.0 fmi2EventInfo, FMI 3.0 fmi3UpdateDiscreteStates' outputs).
struct EventUpdate {
    bool discrete_states_need_update = false;
    bool terminate_simulation = false;
    bool nominals_changed = false;
    bool values_changed = false;
    bool next_event_time_defined = false;
    double next_event_time = 0.0;
};

class Instance : public InstanceBase {
public:
    static constexpr std::uint64_t kTag = 0x48455246'4d553230ull;  // "HERFMU20"

    Instance(const char* name, LogSink sink, bool logging_on, std::string resource_dir, bool model_exchange,
             const Standard& standard);
    ~Instance();

    /// The instance behind an importer's handle, or nullptr when it is null or not a live instance.
    static Instance* from(void* c) noexcept {
        return is_instance(c, kTag) ? static_cast<Instance*>(static_cast<InstanceBase*>(c)) : nullptr;
    }

    const Standard& standard() const noexcept { return standard_; }
    /// Instantiated for Model Exchange (otherwise Co-Simulation).
    bool model_exchange() const noexcept { return model_exchange_; }

    // --- lifecycle ---------------------------------------------------------------------------------
    Status setup_experiment(double start, bool stop_defined, double stop, const char* fn);
    Status enter_initialization_mode();
    Status exit_initialization_mode(const char* fn);
    Status terminate();
    Status reset();

    // --- variables ---------------------------------------------------------------------------------
    /// Reads n variables of FMI type V into value[] (Out: the standard's C type for V).
    template <VarType V, class Out>
    Status get(const ValueRef vr[], std::size_t n, Out value[], const char* fn);
    /// Sets n variables of FMI type V; refuses (naming the variable) what cannot be set now.
    template <VarType V, class In>
    Status set(const ValueRef vr[], std::size_t n, const In value[], const char* fn);
    /// A type this FMU has no variables of (FMI 3.0 Float32, Int8, ..., Binary, Clock): n == 0 is OK,
    /// otherwise the first value reference is refused, naming its actual type.
    Status no_variables_of_type(const ValueRef vr[], std::size_t n, const char* type_name, const char* fn);

    // --- co-simulation -----------------------------------------------------------------------------
    Status do_step(double t, double h, const char* fn);
    /// fmi2SetRealInputDerivatives: derivatives of order 1..Plant::kTorqueOrders of T1 and T2 for the next
    /// steps (a value set for T1/T2 resets that input's to zero); orders >= 1 are checked by the caller.
    Status set_input_derivatives(const ValueRef vr[], std::size_t n, const int order[], const double value[],
                                 const char* fn);
    double last_successful_time() const noexcept { return last_successful_time_; }
    /// The run ended (a step or an integrator step stopped it for a reason that ends a run).
    bool terminated() const noexcept { return ends_run(stop_reason_); }

    // --- model exchange (model_exchange.cpp) -------------------------------------------------------
    // The continuous states are HerState::q (x, y, alpha, vx, vy, omega). The warm start of the wheel-position
    // solve is internal: the one of the initialization (or of the last FMU state restored), never changed by
    // SetContinuousStates, so derivatives and outputs are a pure function of (states, inputs).
    Status enter_event_mode();
    Status update_discrete_states(EventUpdate& info);
    Status enter_continuous_time_mode();
    Status completed_integrator_step(bool& enter_event_mode, bool& terminate_simulation, const char* fn);
    Status set_time(double t, const char* fn);
    Status set_continuous_states(const double x[], std::size_t nx, const char* fn);
    Status get_derivatives(double dx[], std::size_t nx, const char* fn);
    Status get_event_indicators(double z[], std::size_t nz, const char* fn);
    Status get_continuous_states(double x[], std::size_t nx, const char* fn);
    Status get_nominals_of_continuous_states(double x_nominal[], std::size_t nx, const char* fn);
    /// Directional derivative (adjoint = false: sensitivity[u] = sum_k J[u][k] seed[k]) or adjoint derivative
    /// (adjoint = true: sensitivity[k] = sum_u seed[u] J[u][k]) of derivatives/Real outputs (unknowns) with respect
    /// to states/inputs (knowns), by central finite differences of the plant: one pair of model evaluations per
    /// known that contributes, step 1e-6 max(1, |value|). Model Exchange instances only.
    Status get_derivative_product(const ValueRef unknown[], std::size_t n_unknown, const ValueRef known[],
                                  std::size_t n_known, const double seed[], double sensitivity[], bool adjoint,
                                  const char* fn);

    // --- FMU state (fmu_state.cpp) -----------------------------------------------------------------
    Status get_fmu_state(void** state, const char* fn);
    Status set_fmu_state(void* state, const char* fn);
    Status free_fmu_state(void** state, const char* fn);
    Status serialized_fmu_state_size(void* state, std::size_t* size, const char* fn);
    Status serialize_fmu_state(void* state, unsigned char out[], std::size_t size, const char* fn);
    Status deserialize_fmu_state(const unsigned char in[], std::size_t size, void** state, const char* fn);

private:
    /// The table's view of this instance; F_hold may be null when no calculated parameter is read.
    Bindings bindings(const double* F_hold, const double* der = nullptr) noexcept;
    /// True when one of vr[0..n) is a state-derivative row (the reader must compute dq/dt).
    static bool reads_derivatives(const ValueRef vr[], std::size_t n) noexcept;
    /// True when one of vr[0..n) is an event-indicator row.
    static bool reads_events(const ValueRef vr[], std::size_t n) noexcept;
    /// The event indicators the FMU reports (the plant's, or 1 each with solver.event_indicators = false).
    void event_values(double z[kNumEventIndicators]) const;
    /// Plant readiness check shared by the ME functions (initializes it in initialization mode).
    Status need_plant(const char* fn);
    /// Initializes the plant if parameters changed since the last initialization (init mode only).
    Status ensure_plant(const char* fn);
    /// Before reading calculated parameters or outputs: the plant must be initialized and see the inputs.
    Status prepare_read(const ValueRef vr[], std::size_t n, const char* fn);
    /// Checks that variable vr may be set now; returns its row or nullptr after logging why not.
    const VarInfo* settable(ValueRef vr, VarType type, const char* fn);
    const VarInfo* readable(ValueRef vr, VarType type, const char* fn) const;
    /// The live state behind a handle (looked up in the library's state table, never dereferenced
    /// first); nullptr after logging why when it is null, foreign or freed.
    Snapshot* snapshot_from(void* state, const char* fn) const;
    /// Frees the FMU states this instance made that the importer did not free (FreeInstance).
    void free_owned_states() noexcept;
    void take(Snapshot& s) const;
    Status restore(const Snapshot& s, const char* fn);
    void set_defaults();
    /// Latches reason and freezes the outputs (no allocation).
    void latch_stop(StepStatus reason) noexcept;

    const Standard& standard_;
    std::string resource_dir_;
    bool model_exchange_ = false;
    HerParams params_;
    TerrainSpec terrain_;
    double torque_[2] = {0.0, 0.0};
    double torque_der_[2][Plant::kTorqueOrders] = {};  ///< set_input_derivatives; applied at do_step
    /// 0 for T1, 1 for T2, -1 for another value reference.
    static int torque_index(ValueRef vr) noexcept;
    Plant plant_;
    const HerOutputs blank_outputs_{};  ///< bound instead of the plant's outputs before initialization
    const double blank_F_hold_ = 0.0;
    bool plant_ready_ = false;  ///< plant_ initialized with params_/terrain_ (false after a parameter change)

    double time_ = 0.0, start_time_ = 0.0, stop_time_ = 0.0, last_successful_time_ = 0.0;
    bool stop_time_defined_ = false;
    /// Why the last DoStep discarded (Ok: it did not). Flipped and EndOfTerrain end the run; from then
    /// on the outputs are `final_outputs_`: the last valid state with the flag of the reason set, even
    /// though that state itself is still valid.
    StepStatus stop_reason_ = StepStatus::Ok;
    HerOutputs final_outputs_{};
};

/// Instantiate (fmi2Instantiate, fmi3Instantiate*) once the interface is known: checks the GUID/instantiation
/// token against `standard`'s and decodes the resource location (FMI 2.0 URI, FMI 3.0 path), then makes the
/// instance. Returns its handle, or nullptr after logging why through `sink` with `fn` and the instance name.
void* instantiate(const char* fn, const Standard& standard, const char* name, const char* token,
                  const char* resource_location, LogSink sink, bool logging_on, bool model_exchange) noexcept;

/// guarded_call() on the instance behind handle `c`.
template <class Body>
Status instance_call(void* c, const char* fn, unsigned legal, Body&& body) noexcept {
    return guarded_call(Instance::from(c), fn, legal, std::forward<Body>(body));
}

/// instance_call() for a function of one interface (`model_exchange`: ME, else CS): an instance of the other
/// interface refuses it with a message that says so (the masks alone let it through in the states both
/// interfaces share: Instantiated, Terminated, Error).
template <class Body>
Status interface_call(bool model_exchange, void* c, const char* fn, unsigned legal, Body&& body) noexcept {
    Instance* in = Instance::from(c);
    if (in == nullptr) return kError;
    if (in->model_exchange() != model_exchange) {
        in->log(kError, model_exchange
                            ? "%s: a Model Exchange function, but this instance was instantiated as Co-Simulation"
                            : "%s: a Co-Simulation function, but this instance was instantiated as Model Exchange",
                fn);
        in->after_call(kError);
        return kError;
    }
    return guarded_call(in, fn, legal, std::forward<Body>(body));
}

}  // namespace her::fmi
