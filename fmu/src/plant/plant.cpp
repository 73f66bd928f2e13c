// HER plant dynamics (MODEL.md "Dynamics", "Suspension kinematics", "Plant semantics"): wheel-position
// solve on the centers curve, suspension and contact forces, chassis accelerations, RK4 stepping.
#include "plant.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace her {
namespace {

constexpr double kHalfPi = 1.5707963267948966192313;
constexpr double kInf = HUGE_VAL;

bool positive(double v) { return v > 0.0 && std::isfinite(v); }

}  // namespace

std::string validate(const HerParams& p) {
    struct Item { const char* name; double v; };
    const Item must_be_positive[] = {
        {"m", p.mass_kg}, {"I", p.inertia_kgm2}, {"r", p.wheel_radius_m}, {"h1", p.h1_m}, {"h2", p.h2_m},
        {"K", p.stiffness_N_per_m}, {"g", p.gravity_m_per_s2}, {"solver.max_step", p.max_substep_s}};
    for (const auto& it : must_be_positive)
        if (!positive(it.v)) return std::string("parameter ") + it.name + " must be positive and finite";
    const Item non_negative[] = {{"L1", p.L1_m}, {"L2", p.L2_m}, {"c", p.damping_Ns_per_m},
                                 {"Fsat1", p.Fsat1_N}, {"Fsat2", p.Fsat2_N}, {"mu", p.mu}};
    for (const auto& it : non_negative)
        if (!(it.v >= 0.0 && std::isfinite(it.v))) return std::string("parameter ") + it.name + " must be >= 0 and finite";
    if (!(p.L1_m + p.L2_m > 0.0)) return "parameters L1 + L2 must be positive (wheelbase)";
    if (!std::isfinite(p.x0_m)) return "parameter x0 must be finite";
    const DcMotor& mo = p.motor;
    const Item positive_ext[] = {
        {"wheel.J1", p.J1_kgm2}, {"wheel.J2", p.J2_kgm2}, {"friction.v_window", p.v_window_m_per_s},
        {"friction.v_stribeck", p.v_stribeck_m_per_s}, {"friction.c1", p.burckhardt_c1},
        {"friction.c2", p.burckhardt_c2}, {"friction.janosi_K", p.janosi_K}, {"friction.slip_eps", p.slip_eps_m_per_s},
        {"motor.R", mo.R}, {"motor.k_t", mo.k_t}, {"motor.gear", mo.gear}, {"motor.efficiency", mo.efficiency},
        {"motor.V_supply", mo.V_supply}, {"motor.i_max", mo.i_max}, {"motor.bandwidth", mo.bandwidth}};
    for (const auto& it : positive_ext)
        if (!positive(it.v)) return std::string("parameter ") + it.name + " must be positive and finite";
    const Item non_negative_ext[] = {{"friction.mu_k", p.mu_k}, {"friction.c3", p.burckhardt_c3}, {"motor.L", mo.L}};
    for (const auto& it : non_negative_ext)
        if (!(it.v >= 0.0 && std::isfinite(it.v))) return std::string("parameter ") + it.name + " must be >= 0 and finite";
    if (mo.efficiency > 1.0) return "parameter motor.efficiency must be <= 1";
    Models m;
    return resolve(p, m);
}

std::string resolve(const HerParams& p, Models& m) {
    if (p.wheel_model == "massless") m.wheel = WheelModel::Massless;
    else if (p.wheel_model == "inertial") m.wheel = WheelModel::Inertial;
    else return "parameter wheel.model must be \"massless\" or \"inertial\", not \"" + p.wheel_model + "\"";
    if (p.motor_model == "ideal") m.motor = MotorModel::Ideal;
    else if (p.motor_model == "dc") m.motor = MotorModel::Dc;
    else return "parameter motor.model must be \"ideal\" or \"dc\", not \"" + p.motor_model + "\"";
    FrictionLaw& f = m.friction;
    if (p.friction_model == "coulomb") f.model = FrictionModel::Coulomb;
    else if (p.friction_model == "burckhardt") f.model = FrictionModel::Burckhardt;
    else if (p.friction_model == "janosi") f.model = FrictionModel::Janosi;
    else
        return "parameter friction.model must be \"coulomb\", \"burckhardt\" or \"janosi\", not \"" +
               p.friction_model + "\"";
    if (m.wheel == WheelModel::Inertial) {
        if (f.model == FrictionModel::Coulomb && p.mu_k > p.mu)
            return "parameter friction.mu_k (" + std::to_string(p.mu_k) + ") must not exceed the static mu (" +
                   std::to_string(p.mu) + ")";
        if (p.ideal_grip) return "parameter ideal_grip applies to the massless wheel only (wheel.model = \"massless\")";
    }
    f.mu_k_ratio = p.mu > 0.0 ? p.mu_k / p.mu : 1.0;
    f.v_window = p.v_window_m_per_s;
    f.v_stribeck = p.v_stribeck_m_per_s;
    f.c1 = p.burckhardt_c1;
    f.c2 = p.burckhardt_c2;
    f.c3 = p.burckhardt_c3;
    f.burckhardt_slip = burckhardt_peak_slip(f.c1, f.c2, f.c3);
    f.burckhardt_peak = burckhardt(f.c1, f.c2, f.c3, f.burckhardt_slip);
    if (f.model == FrictionModel::Burckhardt && !(f.burckhardt_peak > 0.0))
        return "parameters friction.c1, c2, c3 give a Burckhardt curve without a positive peak on [0, 1]";
    f.slip_K = p.janosi_K;
    f.eps = p.slip_eps_m_per_s;
    return "";
}

const char* describe(StepStatus s) noexcept {
    switch (s) {
        case StepStatus::Ok: return "the step completed";
        case StepStatus::Flipped: return "the robot flipped over (|alpha| > 90 deg)";
        case StepStatus::EndOfTerrain: return "a wheel reached the end of the terrain";
        case StepStatus::Diverged: return "the plant state diverged (not finite)";
    }
    return "unknown step status";
}

bool ends_run(StepStatus s) noexcept { return s == StepStatus::Flipped || s == StepStatus::EndOfTerrain; }

StepStatus Plant::stop_condition() const {
    const HerOutputs& o = outputs();
    if (o.flipped) return StepStatus::Flipped;
    if (o.end_of_terrain) return StepStatus::EndOfTerrain;
    return StepStatus::Ok;
}

HerOutputs Plant::stopped_outputs(StepStatus reason) const {
    HerOutputs o = outputs();
    if (reason == StepStatus::Flipped) o.flipped = true;
    if (reason == StepStatus::EndOfTerrain) o.end_of_terrain = true;
    return o;
}

std::string Plant::initialize(const HerParams& params, const TerrainSpec& terrain, const std::string& resource_dir) {
    std::string bad = validate(params);
    if (bad.empty()) bad = validate(terrain);
    if (!bad.empty()) return bad;
    p_ = params;
    resolve(p_, models_);
    const std::string terr = terrain_.build(terrain, p_.wheel_radius_m, resource_dir);
    if (!terr.empty()) return terr;
    T_Nm_[0] = T_Nm_[1] = 0.0;
    state_ = HerState{};
    geo_ok_ = eval_ok_ = false;  // the caches belong to the previous parameters and terrain
    const std::string eq = solve_equilibrium();
    if (eq.empty() && !models_.paper()) initial_drive_state(state_);
    return eq;
}

void Plant::set_torques(double T1, double T2) {
    T_Nm_[0] = T1;
    T_Nm_[1] = T2;
    dirty_ = true;
}

bool Plant::set_torque_derivatives(const double d[2][kTorqueOrders]) {
    bool ramp = false;
    for (int i = 0; i < 2; ++i)
        for (int k = 0; k < kTorqueOrders; ++k) ramp = ramp || d[i][k] != 0.0;
    if (ramp && !models_.paper()) return false;
    std::memcpy(dT_, d, sizeof dT_);
    ramp_ = ramp;
    return true;
}

void Plant::torques_at(const double base[2], double tau) {
    for (int i = 0; i < 2; ++i) {
        double T = base[i], term = 1.0;
        for (int k = 0; k < kTorqueOrders; ++k) {
            term *= tau / (k + 1);  // tau^(k+1) / (k+1)!
            T += dT_[i][k] * term;
        }
        T_Nm_[i] = T;
    }
}

void Plant::set_state(const HerState& s) {
    state_ = s;
    dirty_ = true;
}

const HerOutputs& Plant::outputs() const {
    if (dirty_) refresh_outputs();
    return out_;
}

void Plant::geometry(const HerState& s, Geometry& g) const {
    std::memcpy(g.key, s.q.data(), 6 * sizeof(double));
    std::memcpy(g.key + 6, s.d_guess_m, 2 * sizeof(double));
    g.d_guess_m[0] = s.d_guess_m[0];
    g.d_guess_m[1] = s.d_guess_m[1];
    const double xc = s.q[0], yc = s.q[1], al = s.q[2], vx = s.q[3], vy = s.q[4], om = s.q[5];
    const double ca = std::cos(al), sa = std::sin(al);
    g.ca = ca;
    g.sa = sa;
    const double sarr[2] = {-p_.L1_m, p_.L2_m};
    const double harr[2] = {p_.h1_m, p_.h2_m};
    g.valid = true;
    g.damper_W = 0.0;
    for (int i = 0; i < 2; ++i) {
        WheelGeometry& wg = g.wheel[i];
        WheelOutputs& w = wg.w;
        const double si = sarr[i], hi = harr[i];
        wg = WheelGeometry{};
        // psi(d) = height of the wheel centre above the centers curve when it sits at distance d along -n.
        // The last look-up is kept: the solve usually ends where it looked last, at the wheel centre.
        double x_last = kInf, g_last = 0.0, dg_last = 0.0;
        auto psi = [&](double d, double& value, double& slope) {
            double gg = 0.0, dg = 0.0;
            const double x = xc + si * ca + d * sa;
            if (!terrain_.centers(x, gg, dg)) return false;
            x_last = x;
            g_last = gg;
            dg_last = dg;
            value = yc + si * sa - d * ca - gg;
            slope = -ca - dg * sa;
            return true;
        };
        double f = 0.0, fp = 0.0;
        if (!psi(hi, f, fp)) { g.valid = false; continue; }
        wg.depth = -f;
        double d = hi;
        if (f < 0.0) {
            // Bracketed Newton: psi(lo) > 0 > psi(hi); psi is decreasing while |delta| < 90 deg.
            double a = -kInf, b = hi;
            d = std::min(s.d_guess_m[i] > 0.0 ? s.d_guess_m[i] : hi, hi);
            bool ok = false;
            const double tol = 1e-12 * std::max(1.0, std::fabs(yc));
            for (int it = 0; it < 60; ++it) {
                if (!psi(d, f, fp)) break;
                if (f > 0.0) a = d; else b = d;
                if (std::fabs(f) < tol) { ok = true; break; }
                double next = (fp < -1e-9) ? d - f / fp : kInf;
                const double lo = std::isfinite(a) ? a : b - 0.5;
                if (!(next > lo && next < b)) next = std::isfinite(a) ? 0.5 * (a + b) : std::max(d - 0.05, lo);
                next = std::clamp(next, d - 0.05, d + 0.05);
                if (std::fabs(next - d) < 1e-14) { ok = true; break; }
                d = next;
            }
            ok = ok || std::fabs(f) < 1e3 * tol;
            if (!ok) { g.valid = false; continue; }
            g.d_guess_m[i] = d;
        }
        const double xw = xc + si * ca + d * sa, yw = yc + si * sa - d * ca;
        w.x_m = xw;
        w.y_m = yw;
        wg.d = d;
        if (d >= hi) {  // hanging free: no deflection, no force
            wg.hanging = true;
        } else {
            double gg = g_last, dg = dg_last;
            if (std::memcmp(&xw, &x_last, sizeof xw) != 0) terrain_.centers(xw, gg, dg);
            const double gam = std::atan(dg), cg = std::cos(gam), sg = std::sin(gam);
            const double del = gam - al, cd = std::cos(del), sd = std::sin(del);
            w.contact = true;
            w.xi_m = d - hi;
            w.gamma_rad = gam;
            wg.cd = cd;
            wg.sd = sd;
            wg.cg = cg;
            wg.sg = sg;
        }
        velocity_part(g, i, vx, vy, om);
        // The extended models' implicit stages may load a wheel the state's velocities leave unloaded.
        if (w.contact && !wg.mu_known && !models_.paper()) {
            wg.mu = terrain_.friction(xw + p_.wheel_radius_m * wg.sg, p_.mu);
            wg.mu_known = true;
        }
    }
}


void Plant::forces(const Geometry& g, Eval& e, const double* F_hold) const {
    const double vx = g.key[3], vy = g.key[4], om = g.key[5], ca = g.ca, sa = g.sa;
    const double sarr[2] = {-p_.L1_m, p_.L2_m};
    const double Fsat[2] = {p_.Fsat1_N, p_.Fsat2_N};
    const double r = p_.wheel_radius_m;
    double Fx = 0.0, Fy = 0.0, M = 0.0;
    e.valid = g.valid;
    e.power_W = e.power_cmd_W = 0.0;
    e.damper_W = g.damper_W;
    for (int i = 0; i < 2; ++i) {
        const WheelGeometry& wg = g.wheel[i];
        WheelOutputs& w = e.w[i];
        w = wg.w;
        w.F_cmd_N = F_hold ? *F_hold : std::clamp(T_Nm_[i] / r, -Fsat[i], Fsat[i]);
        if (!w.contact) continue;  // off the terrain or hanging free: no force
        const double si = sarr[i], d = wg.d, Fs = w.Fs_N, cd = wg.cd, sd = wg.sd;
        double F = 0.0;
        if (Fs > 0.0) {
            F = w.F_cmd_N;
            if (wg.limited && !F_hold) {
                const double Fc = std::clamp(F, wg.loF, wg.hiF);
                // Slipping: the limit takes more than rounding off the command (a command placed exactly on
                // the bound, as DRTC does, grips).
                w.slip = std::fabs(Fc - F) > 1e-9 * (1.0 + std::fabs(F));
                F = Fc;
            }
        }
        const double N = (Fs - F * sd) / cd;  // (7)
        const double A = F / cd - Fs * (sd / cd);  // (6)
        w.F_N = F;
        w.N_N = N;
        Fx += A * ca - Fs * sa;
        Fy += A * sa + Fs * ca;
        M += si * Fs + d * A + (p_.motor_reaction_torque ? r * F : 0.0);
        e.power_W += std::fabs(F * w.V_m_per_s);
        e.power_cmd_W += std::fabs(w.F_cmd_N * w.V_m_per_s);
    }
    const double ax = Fx / p_.mass_kg, ay = Fy / p_.mass_kg - p_.gravity_m_per_s2;
    e.qdot << vx, vy, om, ax, ay, M / p_.inertia_kgm2;
    e.a_L = ax * ca + ay * sa;
}

void Plant::evaluate(HerState& s, Eval& e, const double* F_hold) const {
    Geometry g;
    geometry(s, g);
    s.d_guess_m[0] = g.d_guess_m[0];
    s.d_guess_m[1] = g.d_guess_m[1];
    forces(g, e, F_hold);
}

const Plant::Geometry& Plant::cached_geometry(const HerState& s) const {
    if (!geo_ok_ || std::memcmp(geo_.key, s.q.data(), 6 * sizeof(double)) != 0 ||
        std::memcmp(geo_.key + 6, s.d_guess_m, 2 * sizeof(double)) != 0) {
        geometry(s, geo_);
        geo_ok_ = true;
        eval_ok_ = false;
    }
    return geo_;
}

const Plant::Eval& Plant::cached_evaluation(const HerState& s) const {
    const Geometry& g = cached_geometry(s);
    if (models_.paper()) {
        if (!eval_ok_ || std::memcmp(eval_T_, T_Nm_, sizeof(T_Nm_)) != 0) {
            forces(g, eval_, nullptr);
            std::memcpy(eval_T_, T_Nm_, sizeof(T_Nm_));
            eval_ok_ = true;
        }
    } else if (!eval_ok_ || std::memcmp(eval_T_, T_Nm_, sizeof(T_Nm_)) != 0 ||
               std::memcmp(eval_z_, s.z.data(), sizeof(eval_z_)) != 0) {
        forces_extended(g, s.z, eval_);
        std::memcpy(eval_T_, T_Nm_, sizeof(T_Nm_));
        std::memcpy(eval_z_, s.z.data(), sizeof(eval_z_));
        eval_ok_ = true;
    }
    return eval_;
}

void Plant::refresh_outputs() const {
    // Reading outputs must not change the warm starts, hence the trajectory: the cache keeps its own.
    const HerState& s = state_;
    const Eval& e = cached_evaluation(s);
    const Geometry& g = cached_geometry(s);  // the one e was computed from: cos, sin of alpha
    HerOutputs& o = out_;
    o.xc_m = s.q[0];
    o.yc_m = s.q[1];
    o.alpha_rad = s.q[2];
    o.vxc_m_per_s = s.q[3];
    o.vyc_m_per_s = s.q[4];
    o.omega_rad_per_s = s.q[5];
    o.V_L_m_per_s = s.q[3] * g.ca + s.q[4] * g.sa;
    o.a_L_m_per_s2 = e.a_L;
    o.wheel[0] = e.w[0];
    o.wheel[1] = e.w[1];
    o.power_W = e.power_W;
    o.power_cmd_W = e.power_cmd_W;
    o.energy_J = s.energy_J;
    o.damper_J = s.damper_J;
    double spring = 0.0;
    for (const auto& w : e.w) spring += 0.5 * p_.stiffness_N_per_m * w.xi_m * w.xi_m;
    o.mech_energy_J = 0.5 * p_.mass_kg * (s.q[3] * s.q[3] + s.q[4] * s.q[4]) +
                      0.5 * p_.inertia_kgm2 * s.q[5] * s.q[5] + p_.mass_kg * p_.gravity_m_per_s2 * s.q[1] + spring;
    o.flipped = std::fabs(s.q[2]) > kHalfPi;
    o.end_of_terrain = !e.valid;
    const double r = p_.wheel_radius_m, J[2] = {p_.J1_kgm2, p_.J2_kgm2};
    o.power_shaft_W = o.power_el_W = o.power_joule_W = o.spin_energy_J = o.magnetic_energy_J = 0.0;
    for (int i = 0; i < 2; ++i) {
        const WheelOutputs& w = o.wheel[i];
        DriveOutputs& d = o.drive[i];
        if (models_.paper()) {  // massless wheel, ideal motor: it rolls, and the shaft passes r F
            d = DriveOutputs{};
            d.omega_rad_per_s = w.V_m_per_s / r;
            d.T_Nm = r * w.F_N;
            d.P_mech_W = d.P_el_W = w.F_N * w.V_m_per_s;
        } else {
            d = e.d[i];
        }
        o.power_shaft_W += std::fabs(d.P_mech_W);
        o.power_el_W += d.P_el_W;
        o.power_joule_W += d.P_joule_W;
        if (models_.wheel == WheelModel::Inertial) o.spin_energy_J += 0.5 * J[i] * d.omega_rad_per_s * d.omega_rad_per_s;
        if (models_.motor == MotorModel::Dc) o.magnetic_energy_J += 0.5 * p_.motor.L * d.i_A * d.i_A;
    }
    o.shaft_J = models_.paper() ? s.energy_J : s.shaft_J;  // the paper's: sum |F V| = sum |T w| exactly
    o.electric_J = s.electric_J;
    o.joule_J = s.joule_J;
    o.friction_J = s.friction_J;
    o.gear_J = s.gear_J;
    dirty_ = false;
}

Eigen::Matrix<double, 6, 1> Plant::derivative(const HerState& s) const { return cached_evaluation(s).qdot; }

StepStatus Plant::step(double h) {
    if (!models_.paper()) return step_extended(h);
    if (p_.locate_events) return step_locating(h);
    const double n_real = std::ceil(h / p_.max_substep_s - 1e-9);
    const int n = std::max(1, static_cast<int>(std::min(n_real, 1e9)));
    const double dt = h / n;
    const double t0 = state_.time_s;
    // The first stage at the current state and torques is the evaluation the outputs were read from.
    const Eval* first = &cached_evaluation(state_);
    double guess[2] = {geo_.d_guess_m[0], geo_.d_guess_m[1]};
    // With torque derivatives each stage sees the torques at its time; the inputs' values come back after.
    const double base[2] = {T_Nm_[0], T_Nm_[1]};
    struct Restore {
        double* T;
        const double* base;
        ~Restore() { T[0] = base[0], T[1] = base[1]; }
    } restore{T_Nm_, base};
    for (int k = 0; k < n; ++k) {
        HerState s = state_;
        s.d_guess_m[0] = guess[0];
        s.d_guess_m[1] = guess[1];
        if (!rk4_substep(s, *first, dt, base, (k + 0.5) * dt, (k + 1) * dt)) {
            dirty_ = true;
            return StepStatus::EndOfTerrain;
        }
        s.time_s = t0 + (k + 1) * dt;
        // The geometry at the new state checks it; it is also that of the outputs (only the torques may
        // change before they are read) and, with the torques, the next sub-step's first stage.
        const Geometry& g = cached_geometry(s);
        guess[0] = g.d_guess_m[0];
        guess[1] = g.d_guess_m[1];
        if (!s.q.allFinite()) { dirty_ = true; return StepStatus::Diverged; }
        if (!g.valid) { dirty_ = true; return StepStatus::EndOfTerrain; }
        if (std::fabs(s.q[2]) > kHalfPi) { dirty_ = true; return StepStatus::Flipped; }
        state_ = s;
        if (k + 1 < n) first = &cached_evaluation(s);
    }
    state_.time_s = t0 + h;
    dirty_ = true;
    return StepStatus::Ok;
}

bool Plant::rk4_substep(HerState& s, const Eval& e1, double dt, const double base[2], double tau_mid,
                        double tau_end) {
    // In place and with the plant's scratch evaluations: the paper's step pays no copies for this split.
    Eval &e2 = scratch_[0], &e3 = scratch_[1], &e4 = scratch_[2];
    HerState& si = scratch_state_;
    si = s;
    si.q = s.q + 0.5 * dt * e1.qdot;
    if (ramp_) torques_at(base, tau_mid);
    evaluate(si, e2, nullptr);
    si.q = s.q + 0.5 * dt * e2.qdot;
    evaluate(si, e3, nullptr);
    si.q = s.q + dt * e3.qdot;
    if (ramp_) torques_at(base, tau_end);
    evaluate(si, e4, nullptr);
    if (!(e1.valid && e2.valid && e3.valid && e4.valid)) return false;
    s.q += dt / 6.0 * (e1.qdot + 2.0 * e2.qdot + 2.0 * e3.qdot + e4.qdot);
    s.energy_J += dt / 6.0 * (e1.power_W + 2.0 * e2.power_W + 2.0 * e3.power_W + e4.power_W);
    s.energy_cmd_J += dt / 6.0 * (e1.power_cmd_W + 2.0 * e2.power_cmd_W + 2.0 * e3.power_cmd_W + e4.power_cmd_W);
    s.damper_J += dt / 6.0 * (e1.damper_W + 2.0 * e2.damper_W + 2.0 * e3.damper_W + e4.damper_W);
    s.d_guess_m[0] = si.d_guess_m[0];
    s.d_guess_m[1] = si.d_guess_m[1];
    return true;
}

void Plant::event_indicators(const HerState& s, double z[kNumEventIndicators]) const {
    const Eval& e = cached_evaluation(s);
    const Geometry& g = cached_geometry(s);
    const double Fsat[2] = {p_.Fsat1_N, p_.Fsat2_N}, r = p_.wheel_radius_m, big = 1e9;
    for (int i = 0; i < 2; ++i) {
        const WheelGeometry& wg = g.wheel[i];
        const double F_cmd = e.w[i].F_cmd_N, T_over_r = T_Nm_[i] / r;
        z[6 * i + 0] = wg.depth;
        z[6 * i + 1] = wg.w.contact ? wg.Fs_raw : -1.0;
        z[6 * i + 2] = wg.limited ? std::min(wg.hiF - F_cmd, big) : big;
        z[6 * i + 3] = wg.limited ? std::min(F_cmd - wg.loF, big) : big;
        z[6 * i + 4] = Fsat[i] - T_over_r;
        z[6 * i + 5] = T_over_r + Fsat[i];
    }
    z[12] = kHalfPi - std::fabs(s.q[2]);
}

StepStatus Plant::step_locating(double h) {
    // Every indicator is located, but one that starts a sub-step at zero (within kGraze): a command placed
    // on its bound, as DRTC places it on the friction bound, is not a switch inside the sub-step.
    constexpr double kTimeTol_s = 1e-10, kGraze = 1e-9;
    const double n_real = std::ceil(h / p_.max_substep_s - 1e-9);
    const int n = std::max(1, static_cast<int>(std::min(n_real, 1e9)));
    const double dt_nom = h / n, t0 = state_.time_s, t_end = t0 + h;
    const double base[2] = {T_Nm_[0], T_Nm_[1]};  // torque derivatives: each stage at its time, as in step()
    struct Restore {
        double* T;
        const double* base;
        ~Restore() { T[0] = base[0], T[1] = base[1]; }
    } restore{T_Nm_, base};
    double t = t0;
    // A sub-step of length d from the accepted state at t.
    auto substep = [&](const HerState& from, const Eval& e1, double d, HerState& to) {
        to = from;
        return rk4_substep(to, e1, d, base, t - t0 + 0.5 * d, t - t0 + d);
    };
    for (int guard = 0; guard < 100 * n + 1000 && t_end - t > kTimeTol_s; ++guard) {
        const double dt = std::min(dt_nom, t_end - t);
        const Eval e1 = cached_evaluation(state_);  // a copy: trial sub-steps reuse the cache
        HerState s = state_;
        s.d_guess_m[0] = geo_.d_guess_m[0];
        s.d_guess_m[1] = geo_.d_guess_m[1];
        double z0[kNumEventIndicators], z1[kNumEventIndicators];
        event_indicators(state_, z0);
        HerState out;
        if (!substep(s, e1, dt, out)) { dirty_ = true; return StepStatus::EndOfTerrain; }
        event_indicators(out, z1);
        double taken = dt;
        for (int j = 0; j < kNumEventIndicators; ++j) {
            if (std::fabs(z0[j]) <= kGraze || (z0[j] > 0.0) == (z1[j] > 0.0)) continue;
            // Illinois regula falsi on theta in (0, taken / dt]: the crossing of indicator j.
            double lo = 0.0, hi = taken / dt, flo = z0[j], fhi = 0.0;
            HerState trial;
            if (!substep(s, e1, hi * dt, trial)) continue;
            double zt[kNumEventIndicators];
            event_indicators(trial, zt);
            fhi = zt[j];
            if ((flo > 0.0) == (fhi > 0.0)) continue;  // an earlier crossing already ends before this one
            int side = 0;
            for (int it = 0; it < 60 && (hi - lo) * dt > kTimeTol_s; ++it) {
                double th = (lo * fhi - hi * flo) / (fhi - flo);
                if (!(th > lo && th < hi)) th = 0.5 * (lo + hi);
                if (!substep(s, e1, th * dt, trial)) break;
                event_indicators(trial, zt);
                if ((zt[j] > 0.0) == (flo > 0.0)) {
                    lo = th;
                    flo = zt[j];
                    if (side == -1) fhi *= 0.5;
                    side = -1;
                } else {
                    hi = th;
                    fhi = zt[j];
                    if (side == 1) flo *= 0.5;
                    side = 1;
                }
            }
            taken = hi * dt;  // just past the switch: the next sub-step starts on its other side
        }
        if (taken < dt && !substep(s, e1, taken, out)) { dirty_ = true; return StepStatus::EndOfTerrain; }
        const Geometry& g = cached_geometry(out);
        if (!out.q.allFinite()) { dirty_ = true; return StepStatus::Diverged; }
        if (!g.valid) { dirty_ = true; return StepStatus::EndOfTerrain; }
        if (std::fabs(out.q[2]) > kHalfPi) { dirty_ = true; return StepStatus::Flipped; }
        t += taken;
        out.time_s = t;
        state_ = out;
    }
    state_.time_s = t_end;
    dirty_ = true;
    return StepStatus::Ok;
}

std::string Plant::solve_equilibrium() {
    // Unknowns u = (yc, alpha, F): zero net force and moment at rest with F1 = F2 = F.
    const double x0 = p_.x0_m;
    double g1 = 0.0, g2 = 0.0, dg = 0.0;
    if (!terrain_.centers(x0 - p_.L1_m, g1, dg) || !terrain_.centers(x0 + p_.L2_m, g2, dg))
        return "x0 = " + std::to_string(x0) + " m puts a wheel outside the terrain [" + std::to_string(terrain_.x_lo()) +
               ", " + std::to_string(terrain_.x_hi()) + "] m";
    // Geometric start: the legs at their static length h_i - sag put both wheel centres on the centers curve,
    // at the abscissae where the tilted legs meet it (a fixed point in alpha; on rough ground the legs' tilt
    // moves the contacts by d sin(alpha), enough to matter where the terrain is steep).
    const double sag = p_.mass_kg * p_.gravity_m_per_s2 / (2.0 * p_.stiffness_N_per_m);
    const double d1 = p_.h1_m - sag, d2 = p_.h2_m - sag, base = p_.L1_m + p_.L2_m;
    double a0 = std::atan2(g2 - g1, base);
    for (int it = 0; it < 50; ++it) {
        const double ca = std::cos(a0), sa = std::sin(a0);
        double q1 = 0.0, q2 = 0.0;
        if (!terrain_.centers(x0 - p_.L1_m * ca + d1 * sa, q1, dg) || !terrain_.centers(x0 + p_.L2_m * ca + d2 * sa, q2, dg))
            break;
        // (L1 + L2) sin(a) + (d1 - d2) cos(a) = q2 - q1
        const double rho = std::hypot(base, d1 - d2), phi = std::atan2(d1 - d2, base);
        const double a_new = std::asin(std::clamp((q2 - q1) / rho, -0.99, 0.99)) - phi;
        g1 = q1;
        g2 = q2;
        const bool done = std::fabs(a_new - a0) < 1e-12;
        a0 = a_new;
        if (done) break;
    }
    const double yc0 = g1 + p_.L1_m * std::sin(a0) + d1 * std::cos(a0);
    Eigen::Vector3d u(yc0, a0, 0.5 * p_.mass_kg * p_.gravity_m_per_s2 * std::sin(a0));
    auto residual = [&](const Eigen::Vector3d& v, bool& ok) {
        HerState s;
        s.q << x0, v[0], v[1], 0.0, 0.0, 0.0;
        s.d_guess_m[0] = p_.h1_m;
        s.d_guess_m[1] = p_.h2_m;
        Eval e;
        const double F = v[2];
        evaluate(s, e, &F);
        ok = e.valid;
        return Eigen::Vector3d(e.qdot[3], e.qdot[4], e.qdot[5]);
    };
    bool ok = true;
    Eigen::Vector3d res = residual(u, ok);
    for (int it = 0; it < 100 && ok; ++it) {
        if (res.norm() < 1e-11) break;
        Eigen::Matrix3d J;
        for (int j = 0; j < 3; ++j) {
            Eigen::Vector3d up = u, um = u;
            const double step = j == 2 ? 1e-4 : 1e-7;
            up[j] += step;
            um[j] -= step;
            bool o1 = true, o2 = true;
            J.col(j) = (residual(up, o1) - residual(um, o2)) / (2.0 * step);
            ok = ok && o1 && o2;
        }
        Eigen::Vector3d du = J.colPivHouseholderQr().solve(-res);
        const double lim = std::max(1.0, du.head<2>().norm() / 0.05);
        du /= lim;
        // Backtracking: accept the first of du, du/2, ... that lowers the residual (and keeps a valid state),
        // so that a poor step cannot carry the robot into the air, where the residual is flat (-g).
        bool improved = false;
        for (int half = 0; half < 30 && ok; ++half, du *= 0.5) {
            bool ok_try = true;
            const Eigen::Vector3d r_try = residual(u + du, ok_try);
            if (ok_try && r_try.norm() < res.norm()) {
                u += du;
                res = r_try;
                improved = true;
                break;
            }
        }
        if (!improved) break;
    }
    if (!ok || !(res.norm() < 1e-6))
        return "no static equilibrium found at x0 = " + std::to_string(x0) + " m (residual " +
               std::to_string(res.norm()) + ")";
    state_.q << x0, u[0], u[1], 0.0, 0.0, 0.0;
    state_.time_s = 0.0;
    HerState s = state_;
    Eval e;
    const double F = u[2];
    evaluate(s, e, &F);
    state_.d_guess_m[0] = s.d_guess_m[0];
    state_.d_guess_m[1] = s.d_guess_m[1];
    if (!e.w[0].contact || !e.w[1].contact) return "static equilibrium at x0 needs both wheels on the ground";
    F_hold_N_ = u[2];
    dirty_ = true;
    return "";
}

}  // namespace her
