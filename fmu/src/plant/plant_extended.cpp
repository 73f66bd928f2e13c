// The plant beyond the paper (docs/model.md): inertial wheels with a slip friction law and DC motor drives,
// their forces on the chassis and their linearly implicit integration (ROS2 with the drive block's Jacobian).
// The paper's model (massless wheels, ideal motors) never comes here: Plant::step keeps its RK4 for it.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "plant.hpp"

namespace her {
namespace {

constexpr double kHalfPi = 1.5707963267948966192313;
/// ROS2 (Verwer, Spee, Blom, Hundsdorfer 1999): gamma = 1 + 1/sqrt(2), L-stable, order 2 for any W.
constexpr double kGamma = 1.7071067811865475244008;
/// Smallest denominator cos(delta) + mu sin(delta) of N = Fs / (...): a wheel wedged against a wall.
constexpr double kMinNormalDenominator = 1e-3;

}  // namespace

Plant::WheelDrive Plant::drive_wheel(const WheelGeometry& wg, int i, double w, double current) const {
    WheelDrive d;
    const double r = p_.wheel_radius_m, Fsat = i == 0 ? p_.Fsat1_N : p_.Fsat2_N;
    const double J = i == 0 ? p_.J1_kgm2 : p_.J2_kgm2;
    const bool inertial = models_.wheel == WheelModel::Inertial;
    const double V = wg.w.V_m_per_s;
    d.w = inertial ? w : V / r;  // a massless wheel rolls (its spin is not a state)
    if (models_.motor == MotorModel::Dc) {
        d.motor = dc_motor(p_.motor, current, d.w, T_Nm_[i]);
        d.T = d.motor.torque;
        d.i_dot = d.motor.di_dt;
    } else {
        d.T = std::clamp(T_Nm_[i], -Fsat * r, Fsat * r);
    }
    d.F_cmd = d.T / r;
    const double Fs = wg.w.Fs_N;
    const bool loaded = wg.w.contact && Fs > 0.0;
    if (inertial) {
        if (loaded) {
            d.v_slip = r * d.w - V;
            d.lambda = slip_ratio(r * d.w, V, models_.friction.eps);
            const double c = friction_coefficient(models_.friction, wg.w.mu, r * d.w, V);
            d.N = Fs / std::max(wg.cd + c * wg.sd, kMinNormalDenominator);
            d.F = c * d.N;
            // Past the grip zone (docs/model.md): Coulomb beyond 3 windows (tanh > 0.995), Burckhardt beyond its
            // peak slip, Janosi-Hanamoto beyond 3 K (95 % of mu).
            const FrictionLaw& law = models_.friction;
            d.slip = law.model == FrictionModel::Coulomb      ? std::fabs(d.v_slip) > 3.0 * law.v_window
                     : law.model == FrictionModel::Burckhardt ? std::fabs(d.lambda) > law.burckhardt_slip
                                                              : std::fabs(d.lambda) > 3.0 * law.slip_K;
        }
        d.w_dot = (d.T - r * d.F) / J;
    } else if (loaded) {  // massless wheel on a DC drive: the paper's friction clip of the drive's force
        d.F = d.F_cmd;
        if (wg.limited) {
            const double Fc = std::clamp(d.F, wg.loF, wg.hiF);
            d.slip = std::fabs(Fc - d.F) > 1e-9 * (1.0 + std::fabs(d.F));
            d.F = Fc;
        }
        d.N = (Fs - d.F * wg.sd) / wg.cd;
    }
    return d;
}

void Plant::forces_extended(const Geometry& g, const Eigen::Matrix<double, 4, 1>& z, Eval& e) const {
    const double vx = g.key[3], vy = g.key[4], om = g.key[5], ca = g.ca, sa = g.sa;
    const double sarr[2] = {-p_.L1_m, p_.L2_m};
    double Fx = 0.0, Fy = 0.0, M = 0.0;
    e.valid = g.valid;
    e.power_W = e.power_cmd_W = 0.0;
    e.damper_W = g.damper_W;
    e.zdot.setZero();
    std::fill(std::begin(e.aux), std::end(e.aux), 0.0);
    for (int i = 0; i < 2; ++i) {
        const WheelGeometry& wg = g.wheel[i];
        WheelOutputs& w = e.w[i];
        w = wg.w;
        const WheelDrive d = drive_wheel(wg, i, z[i], z[2 + i]);
        w.F_cmd_N = d.F_cmd;
        w.F_N = d.F;
        w.N_N = d.N;
        w.slip = d.slip;
        w.omega_rad_per_s = d.w;
        w.slip_ratio = d.lambda;
        w.v_slip_m_per_s = d.v_slip;
        w.T_Nm = d.T;
        w.P_mech_W = d.T * d.w;
        w.i_A = d.motor.i;
        w.V_V = d.motor.V;
        w.P_el_W = models_.motor == MotorModel::Dc ? d.motor.P_el : w.P_mech_W;
        w.P_joule_W = d.motor.P_joule;
        if (models_.wheel == WheelModel::Inertial) e.zdot[i] = d.w_dot;
        if (models_.motor == MotorModel::Dc && p_.motor.L > 0.0) e.zdot[2 + i] = d.i_dot;
        e.aux[0] += std::fabs(w.P_mech_W);
        e.aux[1] += w.P_el_W;
        e.aux[2] += w.P_joule_W;
        // Slip dissipation: inertial, F (r w - V); massless, the drive's work the clip takes (F_cmd - F) V.
        e.aux[3] += models_.wheel == WheelModel::Inertial ? d.F * d.v_slip : (d.F_cmd - d.F) * w.V_m_per_s;
        e.aux[4] += d.motor.P_gear;
        e.power_cmd_W += std::fabs(d.F_cmd * w.V_m_per_s);
        if (!w.contact) continue;
        const double Fs = w.Fs_N, cd = wg.cd, sd = wg.sd;
        const double A = d.F / cd - Fs * (sd / cd);  // (6)
        Fx += A * ca - Fs * sa;
        Fy += A * sa + Fs * ca;
        M += sarr[i] * Fs + wg.d * A + (p_.motor_reaction_torque ? d.T : 0.0);
        e.power_W += std::fabs(d.F * w.V_m_per_s);
    }
    const double ax = Fx / p_.mass_kg, ay = Fy / p_.mass_kg - p_.gravity_m_per_s2;
    e.qdot << vx, vy, om, ax, ay, M / p_.inertia_kgm2;
    e.a_L = ax * ca + ay * sa;
}

std::string Plant::initial_drive_state(HerState& s) const {
    // At rest the wheels hold F_hold: the inertial wheel creeps at the spin slip whose friction is F_hold
    // (bisection: the law is monotonic from 0 to its peak), and the DC drive carries the holding torque.
    const Geometry& g = cached_geometry(s);
    const double r = p_.wheel_radius_m;
    for (int i = 0; i < 2; ++i) {
        const WheelGeometry& wg = g.wheel[i];
        double w = 0.0;
        if (models_.wheel == WheelModel::Inertial && wg.w.Fs_N > 0.0) {
            auto force = [&](double v) {
                const double c = friction_coefficient(models_.friction, wg.w.mu, v, 0.0);
                return c * wg.w.Fs_N / std::max(wg.cd + c * wg.sd, kMinNormalDenominator);
            };
            // The first crossing of F_hold from below: expand from a creep of 1e-7 eps, then bisect.
            const double target = std::fabs(F_hold_N_);
            double hi = 1e-7 * models_.friction.eps;
            for (int k = 0; k < 80 && force(hi) < target; ++k) hi *= 1.5;
            if (force(hi) < target)
                return "the inertial wheels cannot hold the robot at rest at x0 (holding force " +
                       std::to_string(target) + " N exceeds the friction law's peak)";
            double lo = hi / 1.5;
            for (int k = 0; k < 200 && hi - lo > 1e-15 * (1.0 + hi); ++k) {
                const double mid = 0.5 * (lo + hi);
                (force(mid) < target ? lo : hi) = mid;
            }
            w = std::copysign(0.5 * (lo + hi), F_hold_N_) / r;
        }
        s.z[i] = models_.wheel == WheelModel::Inertial ? w : 0.0;
        if (models_.motor == MotorModel::Dc && p_.motor.L > 0.0) {
            const DcMotor& m = p_.motor;
            const double wm = models_.wheel == WheelModel::Inertial ? w : 0.0;
            double cur = r * F_hold_N_ / (m.gear * m.k_t);
            for (int k = 0; k < 20; ++k) {  // torque(cur) = r F_hold: the efficiency blend depends on cur
                const MotorState ms = dc_motor(m, cur, wm, 0.0);
                if (ms.torque == 0.0) break;
                cur *= r * F_hold_N_ / ms.torque;
            }
            s.z[2 + i] = cur;
        }
    }
    dirty_ = true;
    eval_ok_ = false;
    return "";
}

StepStatus Plant::step_extended(double h) {
    const double n_real = std::ceil(h / p_.max_substep_s - 1e-9);
    const int n = std::max(1, static_cast<int>(std::min(n_real, 1e9)));
    const double dt = h / n, t0 = state_.time_s;
    const bool inertial = models_.wheel == WheelModel::Inertial;
    const bool current_state = models_.motor == MotorModel::Dc && p_.motor.L > 0.0;
    Eval e2;
    for (int k = 0; k < n; ++k) {
        const Eval& e1 = cached_evaluation(state_);
        const Geometry& g = cached_geometry(state_);
        HerState s = state_;
        s.d_guess_m[0] = g.d_guess_m[0];
        s.d_guess_m[1] = g.d_guess_m[1];
        // W = I - gamma dt J on the drive block: per wheel the 2x2 Jacobian of (w_dot, i_dot) in (w, i) at the
        // frozen geometry, by forward differences (the chassis block of W is the identity).
        Eigen::Matrix2d Winv[2];
        for (int i = 0; i < 2; ++i) {
            const WheelGeometry& wg = g.wheel[i];
            const double w = s.z[i], c = s.z[2 + i];
            const WheelDrive d0 = drive_wheel(wg, i, w, c);
            Eigen::Matrix2d Jd = Eigen::Matrix2d::Zero();
            if (inertial) {
                const double dw = 1e-7 * std::max(1.0, std::fabs(w));
                const WheelDrive d1 = drive_wheel(wg, i, w + dw, c);
                Jd(0, 0) = (d1.w_dot - d0.w_dot) / dw;
                Jd(1, 0) = (d1.i_dot - d0.i_dot) / dw;
            }
            if (current_state) {
                const double dc = 1e-7 * std::max(1.0, std::fabs(c));
                const WheelDrive d1 = drive_wheel(wg, i, w, c + dc);
                Jd(0, 1) = inertial ? (d1.w_dot - d0.w_dot) / dc : 0.0;
                Jd(1, 1) = (d1.i_dot - d0.i_dot) / dc;
            }
            Winv[i] = (Eigen::Matrix2d::Identity() - kGamma * dt * Jd).inverse();
        }
        auto solve = [&](const Eigen::Matrix<double, 4, 1>& rhs) {
            Eigen::Matrix<double, 4, 1> x;
            for (int i = 0; i < 2; ++i) {
                const Eigen::Vector2d v = Winv[i] * Eigen::Vector2d(rhs[i], rhs[2 + i]);
                x[i] = v[0];
                x[2 + i] = v[1];
            }
            return x;
        };
        const Eigen::Matrix<double, 6, 1> kq1 = e1.qdot;
        const Eigen::Matrix<double, 4, 1> kz1 = solve(e1.zdot);
        double aux1[5];
        std::copy(std::begin(e1.aux), std::end(e1.aux), aux1);
        const double p1 = e1.power_W, pc1 = e1.power_cmd_W, dmp1 = e1.damper_W;
        const bool valid1 = e1.valid;
        HerState si = s;
        si.q = s.q + dt * kq1;
        si.z = s.z + dt * kz1;
        Geometry gi;
        geometry(si, gi);
        si.d_guess_m[0] = gi.d_guess_m[0];
        si.d_guess_m[1] = gi.d_guess_m[1];
        forces_extended(gi, si.z, e2);
        if (!(valid1 && e2.valid)) { dirty_ = true; return StepStatus::EndOfTerrain; }
        const Eigen::Matrix<double, 6, 1> kq2 = e2.qdot - 2.0 * kq1;
        const Eigen::Matrix<double, 4, 1> kz2 = solve(e2.zdot - 2.0 * kz1);
        s.q += dt * (1.5 * kq1 + 0.5 * kq2);
        s.z += dt * (1.5 * kz1 + 0.5 * kz2);
        // The quadratures are the chassis-like (non-stiff) components: the trapezoidal rule of the two stages.
        s.energy_J += 0.5 * dt * (p1 + e2.power_W);
        s.energy_cmd_J += 0.5 * dt * (pc1 + e2.power_cmd_W);
        s.damper_J += 0.5 * dt * (dmp1 + e2.damper_W);
        double* acc[5] = {&s.shaft_J, &s.electric_J, &s.joule_J, &s.friction_J, &s.gear_J};
        for (int j = 0; j < 5; ++j) *acc[j] += 0.5 * dt * (aux1[j] + e2.aux[j]);
        s.d_guess_m[0] = si.d_guess_m[0];
        s.d_guess_m[1] = si.d_guess_m[1];
        s.time_s = t0 + (k + 1) * dt;
        // The geometry at the new state checks it and is the next sub-step's (and the outputs') own.
        const Geometry& gn = cached_geometry(s);
        if (!(s.q.allFinite() && s.z.allFinite())) { dirty_ = true; return StepStatus::Diverged; }
        if (!gn.valid) { dirty_ = true; return StepStatus::EndOfTerrain; }
        if (std::fabs(s.q[2]) > kHalfPi) { dirty_ = true; return StepStatus::Flipped; }
        state_ = s;
    }
    state_.time_s = t0 + h;
    dirty_ = true;
    return StepStatus::Ok;
}

}  // namespace her
