// The Model Exchange face of the HER instance (see instance.hpp), the same for FMI 2.0 and 3.0: event and
// continuous-time modes, continuous states, derivatives and directional/adjoint derivatives.
#include <algorithm>
#include <cmath>
#include <type_traits>
#include <vector>

#include "instance.hpp"

namespace her::fmi {

Status Instance::need_plant(const char* fn) {
    if (plant_ready_) return kOK;
    if (phase_ == kInitializationMode) return ensure_plant(fn);
    log(kError, "%s: the plant was never initialized (state %s)", fn, phase_name(phase_));
    return kError;
}

Status Instance::enter_event_mode() {
    phase_ = kEventMode;
    return kOK;
}

Status Instance::update_discrete_states(EventUpdate& info) {
    // No discrete states and no time events: the event indicators only make the importer's integrator stop
    // and restart at each switch (contact, suspension force, friction and motor limits); nothing jumps.
    info = EventUpdate{};
    info.terminate_simulation = terminated();
    return kOK;
}

Status Instance::enter_continuous_time_mode() {
    phase_ = kContinuousTimeMode;
    return kOK;
}

Status Instance::completed_integrator_step(bool& enter_event_mode, bool& terminate_simulation, const char* fn) {
    enter_event_mode = false;
    terminate_simulation = false;
    if (terminated()) {
        terminate_simulation = true;
        return kOK;
    }
    if (!plant_.state().q.allFinite()) {
        log(kDiscard, "%s: the plant state is not finite at t = %.17g s", fn, time_);
        terminate_simulation = true;
        return kDiscard;
    }
    const StepStatus reason = plant_.stop_condition();
    if (reason == StepStatus::Ok) return kOK;
    last_successful_time_ = time_;
    latch_stop(reason);
    terminate_simulation = true;
    log(kWarning, "%s: %s at t = %.17g s; terminateSimulation", fn, describe(reason), time_);
    return kOK;
}

Status Instance::set_time(double t, const char* fn) {
    if (invalid_number(t, fn, "time")) return kError;
    time_ = t;
    if (plant_ready_) {
        HerState s = plant_.state();
        s.time_s = t;
        plant_.set_state(s);
    }
    return kOK;
}

Status Instance::set_continuous_states(const double x[], std::size_t nx, const char* fn) {
    if (wrong_size(nx, kNumStates, fn, "nx", "continuous states") || null_pointer(x, fn, "x[]")) return kError;
    for (std::size_t i = 0; i < nx; ++i)
        if (invalid_number(x[i], fn, kVariables[kStateVr[i]].name)) return kError;
    HerState s = plant_.state();  // keeps the internal warm start of the wheel-position solve
    for (std::size_t i = 0; i < nx; ++i) s.q[static_cast<Eigen::Index>(i)] = x[i];
    plant_.set_state(s);
    return kOK;
}

Status Instance::get_derivatives(double dx[], std::size_t nx, const char* fn) {
    if (wrong_size(nx, kNumStates, fn, "nx", "continuous states") || null_pointer(dx, fn, "derivatives[]"))
        return kError;
    const Status st = need_plant(fn);  // legal in the Error state, reachable before (or after a reset of) the initialization
    if (st != kOK) return st;
    const Eigen::Matrix<double, 6, 1> d = plant_.derivative(plant_.state());
    for (std::size_t i = 0; i < nx; ++i) dx[i] = d[static_cast<Eigen::Index>(i)];
    if (!terminated() && plant_.stop_condition() == StepStatus::EndOfTerrain) {
        log(kDiscard, "%s: a wheel is outside the terrain at t = %.17g s", fn, time_);
        return kDiscard;
    }
    if (!d.allFinite()) {
        log(kDiscard, "%s: the derivatives are not finite at t = %.17g s", fn, time_);
        return kDiscard;
    }
    return kOK;
}

void Instance::event_values(double z[kNumEventIndicators]) const {
    if (!params_.event_indicators) {
        std::fill(z, z + kNumEventIndicators, 1.0);
        return;
    }
    plant_.event_indicators(plant_.state(), z);
}

Status Instance::get_event_indicators(double z[], std::size_t nz, const char* fn) {
    if (wrong_size(nz, kNumEventIndicators, fn, "ni", "event indicators")) return kError;
    if (nz == 0) return kOK;
    if (null_pointer(z, fn, "eventIndicators[]")) return kError;
    const Status st = need_plant(fn);
    if (st != kOK) return st;
    event_values(z);
    return kOK;
}

Status Instance::get_continuous_states(double x[], std::size_t nx, const char* fn) {
    if (wrong_size(nx, kNumStates, fn, "nx", "continuous states") || null_pointer(x, fn, "x[]")) return kError;
    const Status st = need_plant(fn);
    if (st != kOK) return st;
    for (std::size_t i = 0; i < nx; ++i) x[i] = plant_.state().q[static_cast<Eigen::Index>(i)];
    return kOK;
}

Status Instance::get_nominals_of_continuous_states(double x_nominal[], std::size_t nx, const char* fn) {
    if (wrong_size(nx, kNumStates, fn, "nx", "continuous states") || null_pointer(x_nominal, fn, "x_nominal[]"))
        return kError;
    for (std::size_t i = 0; i < nx; ++i) x_nominal[i] = 1.0;
    return kOK;
}

Status Instance::get_derivative_product(const ValueRef unknown[], std::size_t n_unknown, const ValueRef known[],
                                        std::size_t n_known, const double seed[], double sensitivity[],
                                        bool adjoint, const char* fn) {
    if (!model_exchange_)
        return error(fn, "directional derivatives are provided by Model Exchange instances only "
                         "(CoSimulation providesDirectionalDerivative=false)");
    const std::size_t n_seed = adjoint ? n_unknown : n_known;
    const std::size_t n_out = adjoint ? n_known : n_unknown;
    if (n_out == 0) return kOK;
    if (null_pointer(sensitivity, fn, adjoint ? "sensitivity[]" : "dvUnknown[]")) return kError;
    if (n_unknown > 0 && null_pointer(unknown, fn, "vUnknown_ref[]")) return kError;
    if (n_known > 0 && null_pointer(known, fn, "vKnown_ref[]")) return kError;
    if (n_seed > 0 && null_pointer(seed, fn, adjoint ? "seed[]" : "dvKnown[]")) return kError;
    // Knowns: states (index 0..5 of p) and the inputs (index 6, 7: the torques T1, T2).
    constexpr std::uint32_t kT1 = 27, kT2 = 28;
    static_assert(kVariables[kT1].causality == Causality::input && kVariables[kT2].causality == Causality::input,
                  "T1, T2 rows moved: update get_derivative_product");
    int where[2 * kNumStates + 2];
    const std::size_t nk = std::min<std::size_t>(n_known, sizeof where / sizeof where[0]);
    if (n_known > nk) return error(fn, "too many knowns (a state or input may appear once)");
    for (std::size_t k = 0; k < n_known; ++k) {
        const int i = state_index(known[k]);
        where[k] = i >= 0 ? i : known[k] == kT1 ? 6 : known[k] == kT2 ? 7 : -1;
        if (where[k] < 0) {
            log(kError, "%s: known value reference %u (%s) is neither a continuous state nor an input", fn,
                known[k], known[k] < kNumVariables ? kVariables[known[k]].name : "unknown");
            return kError;
        }
    }
    for (std::size_t k = 0; k < n_seed; ++k) {
        if (!std::isfinite(seed[k])) {
            log(kError, "%s: %s[%zu] = %g is not finite", fn, adjoint ? "seed" : "dvKnown", k, seed[k]);
            return kError;
        }
    }
    for (std::size_t u = 0; u < n_unknown; ++u) {
        const ValueRef vr = unknown[u];
        const bool ok = vr < kNumVariables && kVariables[vr].type == VarType::Real &&
                        (kVariables[vr].causality == Causality::output || derivative_index(vr) >= 0);
        if (!ok) {
            log(kError, "%s: unknown value reference %u (%s) is neither a state derivative nor a Real output", fn,
                vr, vr < kNumVariables ? kVariables[vr].name : "unknown");
            return kError;
        }
    }
    const Status st = need_plant(fn);
    if (st != kOK) return st;

    const HerState saved = plant_.state();
    double p0[kNumStates + 2];
    for (std::size_t i = 0; i < kNumStates; ++i) p0[i] = saved.q[static_cast<Eigen::Index>(i)];
    p0[6] = torque_[0];
    p0[7] = torque_[1];
    std::vector<double> plus(n_unknown), minus(n_unknown);
    // Evaluates every unknown at the plant state/inputs p (the warm start stays the saved one).
    auto evaluate = [&](const double* p, std::vector<double>& out) {
        HerState s = saved;
        for (std::size_t i = 0; i < kNumStates; ++i) s.q[static_cast<Eigen::Index>(i)] = p[i];
        plant_.set_state(s);
        plant_.set_torques(p[6], p[7]);
        const Eigen::Matrix<double, 6, 1> der = plant_.derivative(plant_.state());
        const double F_hold = plant_.holding_force_N();
        Bindings b{&params_, &terrain_, torque_, &plant_.outputs(), &F_hold, der.data()};
        for (std::size_t u = 0; u < n_unknown; ++u) {
            visit_variable(unknown[u], b, [&](auto&& x) {
                if constexpr (std::is_same_v<std::decay_t<decltype(x)>, double>) out[u] = x;
                return 0;
            });
        }
    };
    for (std::size_t i = 0; i < n_out; ++i) sensitivity[i] = 0.0;
    bool any_seed = false;
    for (std::size_t u = 0; adjoint && u < n_unknown; ++u) any_seed = any_seed || seed[u] != 0.0;
    for (std::size_t k = 0; k < n_known; ++k) {
        if (adjoint ? !any_seed : seed[k] == 0.0) continue;  // a column that does not contribute
        const int j = where[k];
        const double step = 1e-6 * std::fmax(1.0, std::fabs(p0[j]));
        double p[kNumStates + 2];
        std::copy(p0, p0 + kNumStates + 2, p);
        p[j] = p0[j] + step;
        evaluate(p, plus);
        p[j] = p0[j] - step;
        evaluate(p, minus);
        const double width = (p0[j] + step) - (p0[j] - step);
        if (adjoint) {
            for (std::size_t u = 0; u < n_unknown; ++u) sensitivity[k] += seed[u] / width * (plus[u] - minus[u]);
        } else {
            const double scale = seed[k] / width;
            for (std::size_t u = 0; u < n_unknown; ++u) sensitivity[u] += scale * (plus[u] - minus[u]);
        }
    }
    plant_.set_state(saved);
    plant_.set_torques(torque_[0], torque_[1]);
    for (std::size_t i = 0; i < n_out; ++i) {
        if (!std::isfinite(sensitivity[i])) {
            if (adjoint)
                log(kDiscard, "%s: the adjoint derivative with respect to %s is not finite at t = %.17g s", fn,
                    kVariables[known[i]].name, time_);
            else
                log(kDiscard, "%s: the derivative of %s is not finite at t = %.17g s", fn, kVariables[unknown[i]].name,
                    time_);
            return kDiscard;
        }
    }
    return kOK;
}

}  // namespace her::fmi
