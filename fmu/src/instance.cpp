// The HER instance (see instance.hpp): lifecycle, table-driven variable access and Co-Simulation stepping,
// the same for FMI 2.0 and 3.0. Nothing here allocates on the success path of do_step.
#include "instance.hpp"

#include "start_values.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>
#include <string>
#include <type_traits>
#include <utility>

namespace her::fmi {

Instance::Instance(const char* name, LogSink sink, bool logging_on, std::string resource_dir, bool model_exchange,
                   const Standard& standard)
    : InstanceBase(kTag, name, sink, logging_on, standard.version),
      standard_(standard),
      resource_dir_(std::move(resource_dir)),
      model_exchange_(model_exchange) {
    set_defaults();
}

Instance::~Instance() { free_owned_states(); }

void Instance::set_defaults() {
    params_ = HerParams{};
    terrain_ = TerrainSpec{};
    torque_[0] = torque_[1] = 0.0;
    plant_ready_ = false;
    time_ = start_time_ = stop_time_ = last_successful_time_ = 0.0;
    stop_time_defined_ = false;
    stop_reason_ = StepStatus::Ok;
}

Bindings Instance::bindings(const double* F_hold, const double* der) noexcept {
    // Outputs are only bound (and lazily recomputed by the plant) when the plant is initialized.
    const HerOutputs* out = !plant_ready_ ? &blank_outputs_ : stop_reason_ != StepStatus::Ok ? &final_outputs_
                                                                                              : &plant_.outputs();
    Bindings b{&params_, &terrain_, torque_, out, F_hold ? F_hold : &blank_F_hold_};
    if (der) b.der = der;
    return b;
}

bool Instance::reads_derivatives(const ValueRef vr[], std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i)
        if (derivative_index(vr[i]) >= 0) return true;
    return false;
}

bool Instance::reads_events(const ValueRef vr[], std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i)
        if (vr[i] >= kFirstEventVr && vr[i] < kFirstEventVr + kNumEventIndicators) return true;
    return false;
}

// ---- lifecycle ------------------------------------------------------------------------------------

Status Instance::setup_experiment(double start, bool stop_defined, double stop, const char* fn) {
    if (invalid_number(start, fn, "startTime")) return kError;
    if (stop_defined && !(std::isfinite(stop) && stop >= start)) {
        log(kError, "%s: stopTime = %g must be finite and >= startTime = %g", fn, stop, start);
        return kError;
    }
    start_time_ = start;
    time_ = last_successful_time_ = start;
    stop_time_defined_ = stop_defined;
    stop_time_ = stop_defined ? stop : 0.0;
    return kOK;
}

Status Instance::enter_initialization_mode() {
    phase_ = kInitializationMode;
    return kOK;
}

Status Instance::ensure_plant(const char* fn) {
    if (plant_ready_) return kOK;
    std::string bad = validate(params_);
    if (bad.empty()) bad = validate(terrain_);
    Models models;
    if (bad.empty() && model_exchange_ && (resolve(params_, models), !models.paper()))
        bad = "Model Exchange integrates the paper's model only (wheel.model = \"massless\", motor.model = "
              "\"ideal\"): the inertial wheel and the DC drive run in Co-Simulation";
    if (!bad.empty()) {
        log(kError, "%s: %s", fn, bad.c_str());
        return kError;
    }
    const std::string err = plant_.initialize(params_, terrain_, resource_dir_);
    if (!err.empty()) {
        log(kError, "%s: plant initialization failed: %s", fn, err.c_str());
        return kError;
    }
    plant_.set_torques(torque_[0], torque_[1]);
    plant_ready_ = true;
    log_event("%s: plant initialized at x0 = %g m, F_hold = %g N", fn, params_.x0_m, plant_.holding_force_N());
    return kOK;
}

Status Instance::exit_initialization_mode(const char* fn) {
    const Status s = ensure_plant(fn);
    if (s != kOK) return s;
    time_ = last_successful_time_ = start_time_;
    stop_reason_ = StepStatus::Ok;
    phase_ = model_exchange_ ? kEventMode : kStepComplete;
    return kOK;
}

Status Instance::terminate() {
    phase_ = kTerminated;
    return kOK;
}

Status Instance::reset() {
    set_defaults();
    phase_ = kInstantiated;
    const std::string bad = apply_start_values(*this, resource_dir_);  // the defaults again
    if (!bad.empty()) {
        log(kError, "fmi2Reset: %s", bad.c_str());
        return kError;
    }
    return kOK;
}

// ---- variables ------------------------------------------------------------------------------------

const VarInfo* Instance::readable(ValueRef vr, VarType type, const char* fn) const {
    const bool time = vr == kTimeVr && standard_.version >= 3;
    if (vr >= kNumVariables && !time) {
        log(kError, "%s: unknown value reference %u (this FMU has 0..%u)", fn, vr,
            static_cast<unsigned>(kNumVariables - 1));
        return nullptr;
    }
    const VarInfo& v = time ? kTimeVariable : kVariables[vr];
    if (v.type != type) {
        log(kError, "%s: value reference %u (%s) is a %s, not a %s", fn, vr, v.name,
            standard_.type_names[static_cast<int>(v.type)], standard_.type_names[static_cast<int>(type)]);
        return nullptr;
    }
    return &v;
}

const VarInfo* Instance::settable(ValueRef vr, VarType type, const char* fn) {
    const VarInfo* v = readable(vr, type, fn);
    if (v == nullptr) return nullptr;
    if (v->causality == Causality::parameter) {
        if (!(phase_ & (kInstantiated | kInitializationMode))) {
            log(kError, "%s: parameter %s (variability fixed) can only be set before ExitInitializationMode "
                        "(state is %s)", fn, v->name, phase_name(phase_));
            return nullptr;
        }
        return v;
    }
    if (v->causality == Causality::input) return v;
    log(kError, "%s: %s (causality %s) cannot be set", fn, v->name, str(v->causality));
    return nullptr;
}

Status Instance::no_variables_of_type(const ValueRef vr[], std::size_t n, const char* type_name, const char* fn) {
    if (n == 0) return kOK;
    if (null_pointer(vr, fn, "valueReferences[]")) return kError;
    const bool time = vr[0] == kTimeVr && standard_.version >= 3;
    if (vr[0] >= kNumVariables && !time) {
        log(kError, "%s: unknown value reference %u (this FMU has 0..%u)", fn, vr[0],
            static_cast<unsigned>(kNumVariables - 1));
        return kError;
    }
    const VarInfo& v = time ? kTimeVariable : kVariables[vr[0]];
    log(kError, "%s: value reference %u (%s) is a %s, not a %s (this FMU has no %s variables)", fn, vr[0], v.name,
        standard_.type_names[static_cast<int>(v.type)], type_name, type_name);
    return kError;
}

Status Instance::prepare_read(const ValueRef vr[], std::size_t n, const char* fn) {
    bool needs_plant = false;
    for (std::size_t i = 0; i < n && !needs_plant; ++i)
        needs_plant = vr[i] < kNumVariables && (kVariables[vr[i]].causality == Causality::output ||
                                                kVariables[vr[i]].causality == Causality::local ||
                                                kVariables[vr[i]].causality == Causality::calculatedParameter);
    if (!needs_plant || plant_ready_) return kOK;
    if (phase_ == kInitializationMode) return ensure_plant(fn);
    log(kError, "%s: outputs are not available, the plant was never initialized (state %s)", fn, phase_name(phase_));
    return kError;
}

namespace {

/// Copies the binding of vr into out when its C++ type belongs to FMI type V; false otherwise.
template <VarType V, class Out>
bool read_binding(std::uint32_t vr, Bindings& b, Out& out) {
    return visit_variable(vr, b, [&](auto&& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (V == VarType::Real && std::is_same_v<T, double>) {
            out = x;
            return true;
        } else if constexpr (V == VarType::Integer && (std::is_same_v<T, int> || std::is_same_v<T, TerrainKind>)) {
            out = static_cast<Out>(x);
            return true;
        } else if constexpr (V == VarType::Boolean && std::is_same_v<T, bool>) {
            out = static_cast<Out>(x ? 1 : 0);
            return true;
        } else if constexpr (V == VarType::String && std::is_same_v<T, std::string>) {
            out = x.c_str();
            return true;
        } else {
            return false;
        }
    });
}

}  // namespace

template <VarType V, class Out>
Status Instance::get(const ValueRef vr[], std::size_t n, Out value[], const char* fn) {
    if (n == 0) return kOK;
    if (null_arrays(vr, value, fn)) return kError;
    const Status s = prepare_read(vr, n, fn);
    if (s != kOK) return s;
    const double F_hold = plant_ready_ ? plant_.holding_force_N() : 0.0;
    Eigen::Matrix<double, 6, 1> der = Eigen::Matrix<double, 6, 1>::Zero();
    if (plant_ready_ && reads_derivatives(vr, n)) der = plant_.derivative(plant_.state());
    double events[kNumEventIndicators] = {};
    if (plant_ready_ && reads_events(vr, n)) event_values(events);
    Bindings b = bindings(&F_hold, der.data());
    b.events = events;
    for (std::size_t i = 0; i < n; ++i) {
        if (readable(vr[i], V, fn) == nullptr) return kError;
        if constexpr (V == VarType::Real) {
            if (vr[i] == kTimeVr) {
                value[i] = time_;
                continue;
            }
        }
        if (!read_binding<V>(vr[i], b, value[i])) return error(fn, "internal error: binding type");
    }
    return kOK;
}

template <VarType V, class In>
Status Instance::set(const ValueRef vr[], std::size_t n, const In value[], const char* fn) {
    if (n == 0) return kOK;
    if (null_arrays(vr, value, fn)) return kError;
    Bindings b = bindings(nullptr);
    bool inputs_changed = false;
    for (std::size_t i = 0; i < n; ++i) {
        const VarInfo* v = settable(vr[i], V, fn);
        if (v == nullptr) return kError;
        if constexpr (V == VarType::Real) {
            if (invalid_number(value[i], fn, v->name)) return kError;
        } else if constexpr (V == VarType::String) {
            if (value[i] == nullptr) {
                log(kError, "%s: the value of %s is a null pointer", fn, v->name);
                return kError;
            }
        }
        const TerrainKind kind_before = terrain_.kind;  // the one Integer of the table
        visit_variable(vr[i], b, [&](auto&& x) {
            using T = std::remove_reference_t<decltype(x)>;
            if constexpr (V == VarType::Real && std::is_same_v<T, double>) x = value[i];
            else if constexpr (V == VarType::Integer && std::is_same_v<T, int>) x = value[i];
            else if constexpr (V == VarType::Integer && std::is_same_v<T, TerrainKind>) x = static_cast<TerrainKind>(value[i]);
            else if constexpr (V == VarType::Boolean && std::is_same_v<T, bool>) x = value[i] != 0;
            else if constexpr (V == VarType::String && std::is_same_v<T, std::string>) x = value[i];
            return 0;
        });
        if constexpr (V == VarType::Integer) {
            // Discrete parameters are checked by the plant at once (a bad terrain kind is refused here).
            const std::string bad = validate(terrain_);
            if (!bad.empty()) {
                terrain_.kind = kind_before;
                log(kError, "%s: %s", fn, bad.c_str());
                return kError;
            }
        }
        if (v->causality == Causality::input) {
            inputs_changed = true;
            const int ti = torque_index(vr[i]);
            if (ti >= 0) std::fill(torque_der_[ti], torque_der_[ti] + Plant::kTorqueOrders, 0.0);
        } else {
            plant_ready_ = false;
        }
    }
    if (inputs_changed && plant_ready_) plant_.set_torques(torque_[0], torque_[1]);
    return kOK;
}

// The standards' C types: FMI 2.0 (fmi2Real double, fmi2Integer and fmi2Boolean int) and FMI 3.0 (fmi3Float64
// double, fmi3Int32 int32_t, fmi3Boolean bool), strings const char* in both.
template Status Instance::get<VarType::Real, double>(const ValueRef[], std::size_t, double[], const char*);
template Status Instance::get<VarType::Integer, int>(const ValueRef[], std::size_t, int[], const char*);
template Status Instance::get<VarType::Boolean, int>(const ValueRef[], std::size_t, int[], const char*);
template Status Instance::get<VarType::Boolean, bool>(const ValueRef[], std::size_t, bool[], const char*);
template Status Instance::get<VarType::String, const char*>(const ValueRef[], std::size_t, const char*[],
                                                             const char*);
template Status Instance::set<VarType::Real, double>(const ValueRef[], std::size_t, const double[], const char*);
template Status Instance::set<VarType::Integer, int>(const ValueRef[], std::size_t, const int[], const char*);
template Status Instance::set<VarType::Boolean, int>(const ValueRef[], std::size_t, const int[], const char*);
template Status Instance::set<VarType::Boolean, bool>(const ValueRef[], std::size_t, const bool[], const char*);
template Status Instance::set<VarType::String, const char*>(const ValueRef[], std::size_t, const char* const[],
                                                             const char*);

// ---- co-simulation --------------------------------------------------------------------------------

Status Instance::do_step(double t, double h, const char* fn) {
    if (!(std::isfinite(h) && h > 0.0)) {
        log(kError, "%s: communicationStepSize = %g must be positive and finite", fn, h);
        return kError;
    }
    const double tol = 1e-9 * std::fmax(1.0, std::fabs(time_));
    if (!(std::fabs(t - time_) <= tol)) {
        log(kError, "%s: currentCommunicationPoint = %.17g does not match the FMU time %.17g", fn, t, time_);
        return kError;
    }
    if (stop_time_defined_ && t + h > stop_time_ + 1e-9 * std::fmax(1.0, std::fabs(stop_time_))) {
        log(kError, "%s: the step to %.17g goes beyond stopTime = %.17g", fn, t + h, stop_time_);
        return kError;
    }
    plant_.set_torques(torque_[0], torque_[1]);
    if (!plant_.set_torque_derivatives(torque_der_)) {
        log(kError, "%s: input derivatives need the paper's models (massless wheels, ideal motors)", fn);
        return kError;
    }
    const double t0 = plant_.state().time_s;
    const StepStatus status = plant_.step(h);
    if (status == StepStatus::Ok) {
        time_ = last_successful_time_ = t + h;
        if (event_logging()) log_event("%s: t = %.17g", fn, time_);
        return kOK;
    }
    time_ = last_successful_time_ = t + (plant_.state().time_s - t0);
    phase_ = kStepFailed;
    latch_stop(status);
    if (ends_run(status))
        log(kDiscard, "%s: %s at t = %.17g s; the run ends", fn, describe(status), time_);
    else
        log(kDiscard, "%s: %s after t = %.17g s; restore an FMU state or reduce solver.max_step", fn,
            describe(status), time_);
    return kDiscard;
}

int Instance::torque_index(ValueRef vr) noexcept {
    const VarInfo* v = vr < kNumVariables ? &kVariables[vr] : nullptr;
    if (v == nullptr || v->causality != Causality::input) return -1;
    return std::strcmp(v->name, "T1") == 0 ? 0 : std::strcmp(v->name, "T2") == 0 ? 1 : -1;
}

Status Instance::set_input_derivatives(const ValueRef vr[], std::size_t n, const int order[], const double value[],
                                       const char* fn) {
    for (std::size_t i = 0; i < n; ++i) {
        const int ti = torque_index(vr[i]);
        if (ti < 0) {
            log(kError, "%s: value reference %u is not a Real input (T1, T2)", fn, vr[i]);
            return kError;
        }
        if (order[i] > Plant::kTorqueOrders) {
            log(kError, "%s: order %d of %s is above %d, the highest this FMU interpolates", fn, order[i],
                kVariables[vr[i]].name, Plant::kTorqueOrders);
            return kError;
        }
        if (invalid_number(value[i], fn, kVariables[vr[i]].name)) return kError;
    }
    if (plant_ready_ && !plant_.models().paper()) {
        log(kError, "%s: input derivatives need the paper's models (massless wheels, ideal motors)", fn);
        return kError;
    }
    for (std::size_t i = 0; i < n; ++i) torque_der_[torque_index(vr[i])][order[i] - 1] = value[i];
    return kOK;
}

void Instance::latch_stop(StepStatus reason) noexcept {
    final_outputs_ = plant_.stopped_outputs(reason);
    stop_reason_ = reason;
}

void* instantiate(const char* fn, const Standard& standard, const char* name, const char* token,
                  const char* resource_location, LogSink sink, bool logging_on, bool model_exchange) noexcept {
    const char* who = name ? name : "HER";
    try {
        if (token == nullptr || std::strcmp(token, standard.token) != 0) {
            emit_message(sink, who, kError, "%s: %s %s does not match this FMU's %s", fn, standard.token_name,
                         token ? token : "(null)", standard.token);
            return nullptr;
        }
        std::string dir;
        const std::string bad = standard.version >= 3 ? resource_path(resource_location, dir)
                                                      : resource_directory(resource_location, dir);
        if (!bad.empty()) {
            emit_message(sink, who, kError, "%s: %s", fn, bad.c_str());
            return nullptr;
        }
        auto* in = new Instance(name, sink, logging_on, dir, model_exchange, standard);
        const std::string bad_start = apply_start_values(*in, dir);
        if (!bad_start.empty()) {
            emit_message(sink, who, kError, "%s: %s", fn, bad_start.c_str());
            delete in;
            return nullptr;
        }
        return static_cast<InstanceBase*>(in);
    } catch (const std::bad_alloc&) {
        emit_message(sink, who, kError, "%s: out of memory", fn);
    } catch (...) {
        emit_message(sink, who, kError, "%s: unexpected exception", fn);
    }
    return nullptr;
}

}  // namespace her::fmi
