// The plant beyond the paper (docs/model.md): inertial wheels with a slip friction law and DC motor drives,
// their forces on the chassis and their integration (IMEX: chassis explicit, drive states implicit).
// The paper's model (massless wheels, ideal motors) never comes here: Plant::step keeps its RK4 for it.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "plant.hpp"

namespace her {
namespace {

constexpr double kHalfPi = 1.5707963267948966192313;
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
            const double c = friction_coefficient(models_.friction, wg.mu, r * d.w, V);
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
    std::fill(std::begin(e.traction_v), std::end(e.traction_v), 0.0);
    const bool inertial = models_.wheel == WheelModel::Inertial;
    for (int i = 0; i < 2; ++i) {
        const WheelGeometry& wg = g.wheel[i];
        WheelOutputs& w = e.w[i];
        w = wg.w;
        const WheelDrive d = drive_wheel(wg, i, z[i], z[2 + i]);
        w.F_cmd_N = d.F_cmd;
        w.F_N = d.F;
        w.N_N = d.N;
        w.slip = d.slip;
        DriveOutputs& out = e.d[i];
        out.omega_rad_per_s = d.w;
        out.slip_ratio = d.lambda;
        out.v_slip_m_per_s = d.v_slip;
        out.T_Nm = d.T;
        out.P_mech_W = d.T * d.w;
        out.i_A = d.motor.i;
        out.V_V = d.motor.V;
        out.P_el_W = models_.motor == MotorModel::Dc ? d.motor.P_el : out.P_mech_W;
        out.P_joule_W = d.motor.P_joule;
        if (models_.wheel == WheelModel::Inertial) e.zdot[i] = d.w_dot;
        if (models_.motor == MotorModel::Dc && p_.motor.L > 0.0) e.zdot[2 + i] = d.i_dot;
        e.aux[0] += std::fabs(out.P_mech_W);
        e.aux[1] += out.P_el_W;
        e.aux[2] += out.P_joule_W;
        // Slip dissipation: inertial, F (r w - V); massless, the drive's work the clip takes (F_cmd - F) V.
        e.aux[3] += models_.wheel == WheelModel::Inertial ? d.F * d.v_slip : (d.F_cmd - d.F) * w.V_m_per_s;
        e.aux[4] += d.motor.P_gear;
        e.power_cmd_W += std::fabs(d.F_cmd * w.V_m_per_s);
        if (!w.contact) continue;
        const double Fs = w.Fs_N, cd = wg.cd, sd = wg.sd;
        const double A = d.F / cd - Fs * (sd / cd);  // (6)
        if (inertial) {  // the traction's part of the velocity rates: B_k F_k
            e.traction_v[0] += d.F / cd * ca / p_.mass_kg;
            e.traction_v[1] += d.F / cd * sa / p_.mass_kg;
            e.traction_v[2] += wg.d * (d.F / cd) / p_.inertia_kgm2;
        }
        Fx += A * ca - Fs * sa;
        Fy += A * sa + Fs * ca;
        M += sarr[i] * Fs + wg.d * A + (p_.motor_reaction_torque ? d.T : 0.0);
        e.power_W += std::fabs(d.F * w.V_m_per_s);
    }
    const double ax = Fx / p_.mass_kg, ay = Fy / p_.mass_kg - p_.gravity_m_per_s2;
    e.qdot << vx, vy, om, ax, ay, M / p_.inertia_kgm2;
    e.a_L = ax * ca + ay * sa;
}

void Plant::initial_drive_state(HerState& s) const {
    // At rest the wheels hold F_hold: the inertial wheel creeps at the spin slip whose friction is F_hold
    // (bisection: the law is monotonic from 0 to its peak), and the DC drive carries the holding torque.
    const Geometry& g = cached_geometry(s);
    const double r = p_.wheel_radius_m;
    for (int i = 0; i < 2; ++i) {
        const WheelGeometry& wg = g.wheel[i];
        double w = 0.0;
        if (models_.wheel == WheelModel::Inertial && wg.w.Fs_N > 0.0) {
            auto force = [&](double v) {
                const double c = friction_coefficient(models_.friction, wg.mu, v, 0.0);
                return c * wg.w.Fs_N / std::max(wg.cd + c * wg.sd, kMinNormalDenominator);
            };
            // The first crossing of F_hold from below: expand from a creep of 1e-7 eps, then bisect. Where
            // friction cannot hold the robot (F_hold above the law's peak: the massless wheel slips from
            // t = 0 too), the wheel starts at the slip of the largest force found.
            const double target = std::fabs(F_hold_N_);
            double hi = 1e-7 * models_.friction.eps, best_v = hi, best_F = -1.0;
            for (int k = 0; k < 80; ++k, hi *= 1.5) {
                const double Fv = force(hi);
                if (Fv > best_F) { best_F = Fv; best_v = hi; }
                if (Fv >= target) break;
            }
            double lo = hi / 1.5;
            if (force(hi) < target) lo = hi = best_v;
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
}

bool Plant::implicit_drive(const Geometry& g, const Eigen::Matrix<double, 4, 1>& rhs, double a,
                           Eigen::Matrix<double, 4, 1>& z) const {
    // Per wheel: z = rhs + a G(z) at the stage's frozen chassis state, where G = (w_dot, i_dot). The current
    // has a closed form for each w (dc_implicit_current); the spin's residual
    //   phi(w) = w - rhs_w - a (T(w, i(w)) - r F(w)) / J
    // increases with w for monotonic friction laws (F grows with slip, T falls with speed), so a bracketed
    // Newton iteration (bisection whenever Newton leaves the bracket) finds its root.
    const bool inertial = models_.wheel == WheelModel::Inertial;
    const bool current_state = models_.motor == MotorModel::Dc && p_.motor.L > 0.0;
    for (int i = 0; i < 2; ++i) {
        const WheelGeometry& wg = g.wheel[i];
        auto current = [&](double w) {
            if (!current_state) return 0.0;
            const double w_drive = inertial ? w : wg.w.V_m_per_s / p_.wheel_radius_m;
            return dc_implicit_current(p_.motor, rhs[2 + i], a, w_drive, T_Nm_[i]);
        };
        if (!inertial) {
            z[i] = 0.0;
            z[2 + i] = current(0.0);
            continue;
        }
        auto phi = [&](double w) { return w - rhs[i] - a * drive_wheel(wg, i, w, current(w)).w_dot; };
        double w = z[i];
        double f = phi(w);
        if (f == 0.0) {
            z[2 + i] = current(w);
            continue;
        }
        // Bracket: step away from w against the sign of phi, doubling, until phi changes sign.
        double lo = w, hi = w, flo = f, fhi = f;
        double step = 1e-3 * std::max(1.0, std::fabs(w)) * (f > 0.0 ? -1.0 : 1.0);
        bool bracketed = false;
        for (int k = 0; k < 200 && !bracketed; ++k, step *= 2.0) {
            const double x = w + step, fx = phi(x);
            if (!std::isfinite(fx)) return false;
            if ((fx > 0.0) != (f > 0.0)) {
                if (step > 0.0) { hi = x; fhi = fx; } else { lo = x; flo = fx; }
                bracketed = true;
            } else if (step > 0.0) {
                lo = x; flo = fx;
            } else {
                hi = x; fhi = fx;
            }
        }
        if (!bracketed) return false;
        if (flo > 0.0) { std::swap(lo, hi); std::swap(flo, fhi); }  // phi(lo) < 0 < phi(hi)
        w = 0.5 * (lo + hi);
        for (int k = 0; k < 200; ++k) {
            f = phi(w);
            if (f == 0.0) break;
            (f < 0.0 ? lo : hi) = w;
            const double dw = 1e-8 * std::max(1.0, std::fabs(w));
            const double slope = (phi(w + dw) - f) / dw;
            double next = slope > 0.0 ? w - f / slope : 0.5 * (lo + hi);
            if (!((next > std::min(lo, hi)) && (next < std::max(lo, hi)))) next = 0.5 * (lo + hi);
            const bool done = std::fabs(next - w) <= 1e-14 * (1.0 + std::fabs(w)) ||
                              std::fabs(hi - lo) <= 1e-14 * (1.0 + std::fabs(w));
            w = next;
            if (done) break;
        }
        z[i] = w;
        z[2 + i] = current(w);
    }
    return true;
}

void Plant::set_velocities(Geometry& g, const double v[3]) const {
    std::memcpy(g.key + 3, v, 3 * sizeof(double));
    g.damper_W = 0.0;
    for (int i = 0; i < 2; ++i) velocity_part(g, i, v[0], v[1], v[2]);
}

bool Plant::implicit_traction(const Geometry& g, const double rhs_v[3], const Eigen::Matrix<double, 4, 1>& rhs_z,
                              double a, double v[3], Eigen::Matrix<double, 4, 1>& z) const {
    // The stiff loop: a wheel's traction F_k follows its slip r w_k - V_k steeply (mu N / v_window for the
    // Coulomb law), and V_k moves with the chassis velocities that F_k accelerates. Both sides are implicit
    // here: unknowns x = (vx, vy, omega, w1, w2), residual R = x - rhs - a f_I(x), Newton-chord iterations
    // with the chain-rule Jacobian (the friction law's partials by forward differences).
    const double r = p_.wheel_radius_m, K = p_.stiffness_N_per_m, c = p_.damping_Ns_per_m;
    const double ca = g.ca, sa = g.sa, sarr[2] = {-p_.L1_m, p_.L2_m}, J[2] = {p_.J1_kgm2, p_.J2_kgm2};
    const bool current_state = models_.motor == MotorModel::Dc && p_.motor.L > 0.0;
    // Linear maps of (vx, vy, omega) to each wheel's xi_dot (20) and centre speed V, and B_k = dv_dot/dF_k.
    Eigen::Matrix<double, 2, 3> cXi = Eigen::Matrix<double, 2, 3>::Zero(), cV = cXi, B = cXi;
    bool contact[2];
    for (int k = 0; k < 2; ++k) {
        const WheelGeometry& wg = g.wheel[k];
        contact[k] = wg.w.contact;
        if (!contact[k]) continue;
        const double si = sarr[k], d = wg.d, cg = wg.cg, sg = wg.sg, cd = wg.cd;
        cXi.row(k) << -sg / cd, cg / cd, (cg * (si * ca + d * sa) - sg * (d * ca - si * sa)) / cd;
        cV.row(k) << cg, sg, cg * (d * ca - si * sa) + sg * (si * ca + d * sa);
        cV.row(k) += (cg * sa - sg * ca) * cXi.row(k);
        B.row(k) << ca / (cd * p_.mass_kg), sa / (cd * p_.mass_kg), d / (cd * p_.inertia_kgm2);
    }
    auto current = [&](int k, double w) {
        return current_state ? dc_implicit_current(p_.motor, rhs_z[2 + k], a, w, T_Nm_[k]) : 0.0;
    };
    auto torque = [&](int k, double w) {
        if (models_.motor == MotorModel::Dc) return dc_motor(p_.motor, current(k, w), w, T_Nm_[k]).torque;
        const double lim = (k == 0 ? p_.Fsat1_N : p_.Fsat2_N) * r;
        return std::clamp(T_Nm_[k], -lim, lim);
    };
    // Traction of wheel k at spin w, centre speed V and suspension force Fs.
    auto traction = [&](int k, double w, double V, double Fs) {
        if (!(Fs > 0.0)) return 0.0;
        const WheelGeometry& wg = g.wheel[k];
        const double cf = friction_coefficient(models_.friction, wg.mu, r * w, V);
        return cf * Fs / std::max(wg.cd + cf * wg.sd, kMinNormalDenominator);
    };
    using Vec5 = Eigen::Matrix<double, 5, 1>;
    auto unpack_v = [](const Vec5& x) { return Eigen::Vector3d(x[0], x[1], x[2]); };
    // f_I(x): the traction part of the velocity rates and the spin rates; with their Jacobian when asked.
    auto f_implicit = [&](const Vec5& x, Eigen::Matrix<double, 5, 5>* jac) {
        Vec5 f = Vec5::Zero();
        if (jac) jac->setZero();
        const Eigen::Vector3d vel = unpack_v(x);
        for (int k = 0; k < 2; ++k) {
            const double w = x[3 + k];
            double F = 0.0, dF_dw = 0.0;
            Eigen::RowVector3d dF_dv = Eigen::RowVector3d::Zero();
            if (contact[k]) {
                const double V = cV.row(k).dot(vel), xid = cXi.row(k).dot(vel);
                const double Fs = -K * g.wheel[k].w.xi_m - c * xid;
                F = traction(k, w, V, Fs);
                if (jac && Fs > 0.0) {
                    const double hw = 1e-7 * std::max(1.0, std::fabs(w)), hV = 1e-7 * std::max(1.0, std::fabs(V));
                    const double hF = 1e-7 * std::max(1.0, Fs);
                    dF_dw = (traction(k, w + hw, V, Fs) - F) / hw;
                    const double dF_dV = (traction(k, w, V + hV, Fs) - F) / hV;
                    const double dF_dFs = (traction(k, w, V, Fs + hF) - F) / hF;
                    dF_dv = dF_dV * cV.row(k) - dF_dFs * c * cXi.row(k);
                }
            }
            const double T = torque(k, w);
            f.head<3>() += B.row(k).transpose() * F;
            f[3 + k] = (T - r * F) / J[k];
            if (jac) {
                const double hw = 1e-7 * std::max(1.0, std::fabs(w));
                const double dT_dw = (torque(k, w + hw) - T) / hw;
                jac->block<3, 3>(0, 0) += B.row(k).transpose() * dF_dv;
                jac->block<3, 1>(0, 3 + k) += B.row(k).transpose() * dF_dw;
                jac->block<1, 3>(3 + k, 0) = -r * dF_dv / J[k];
                (*jac)(3 + k, 3 + k) = (dT_dw - r * dF_dw) / J[k];
            }
        }
        return f;
    };
    const Vec5 rhs(rhs_v[0], rhs_v[1], rhs_v[2], rhs_z[0], rhs_z[1]);
    Vec5 x(v[0], v[1], v[2], z[0], z[1]);
    auto residual = [&](const Vec5& y) { return Vec5(y - rhs - a * f_implicit(y, nullptr)); };
    Vec5 R = residual(x);
    // Chord iterations first: the Jacobian of the start while the residual at least halves per step (the
    // usual case, two or three steps); where it does not, full Newton steps from there, each with backtracking
    // on the residual's max-norm (for a step across a friction law's knee).
    auto norm = [](const Vec5& y) { return y.cwiseAbs().maxCoeff(); };
    auto newton_matrix = [&](const Vec5& y) {
        Eigen::Matrix<double, 5, 5> Jf;
        f_implicit(y, &Jf);
        return Eigen::PartialPivLU<Eigen::Matrix<double, 5, 5>>(Eigen::Matrix<double, 5, 5>::Identity() - a * Jf);
    };
    bool converged = false;
    const Eigen::PartialPivLU<Eigen::Matrix<double, 5, 5>> chord = newton_matrix(x);
    for (int it = 0; it < 8 && !converged; ++it) {
        const Vec5 dx = chord.solve(R);
        const Vec5 x_new = x - dx, R_new = residual(x_new);
        if (!dx.allFinite() || !(norm(R_new) < 0.5 * norm(R))) break;
        const double scale = 1e-13 * (1.0 + norm(x));
        converged = norm(dx) <= scale || norm(R_new) <= scale;
        x = x_new;
        R = R_new;
    }
    for (int it = 0; it < 60 && !converged; ++it) {
        const Vec5 dx = newton_matrix(x).solve(R);
        if (!dx.allFinite()) return false;
        double lam = 1.0;
        Vec5 x_new = x - dx, R_new = residual(x_new);
        for (int half = 0; half < 40 && !(norm(R_new) < norm(R)); ++half) {
            lam *= 0.5;
            x_new = x - lam * dx;
            R_new = residual(x_new);
        }
        const double scale = 1e-13 * (1.0 + norm(x));
        converged = norm(lam * dx) <= scale || norm(R_new) <= scale;
        x = x_new;
        R = R_new;
    }
    if (!converged || !x.allFinite()) return false;
    v[0] = x[0];
    v[1] = x[1];
    v[2] = x[2];
    z[0] = x[3];
    z[1] = x[4];
    z[2] = current(0, x[3]);
    z[3] = current(1, x[4]);
    return true;
}

StepStatus Plant::step_extended(double h) {
    // An additive IMEX Runge-Kutta step, ARS(2,2,2) (Ascher, Ruuth, Spiteri 1997): explicit for the
    // positions, gravity and suspension; implicit (L-stable, stiffly accurate SDIRK, g = 1 - 1/sqrt 2) for
    // the drive states and, with inertial wheels, the traction forces' part of the chassis velocity rates,
    // whose slip loop is stiff. Order 2. The last stage is the new state, whose evaluation is the next
    // step's first stage.
    const double n_real = std::ceil(h / p_.max_substep_s - 1e-9);
    const int n = std::max(1, static_cast<int>(std::min(n_real, 1e9)));
    const double dt = h / n, t0 = state_.time_s;
    constexpr double g = 0.29289321881345247560;  // 1 - 1/sqrt(2)
    constexpr double dl = -0.70710678118654752440;  // 1 - 1/(2 g)
    const bool inertial = models_.wheel == WheelModel::Inertial;
    Geometry g2, g3;
    Eval e2, e3;
    // The explicit and implicit parts of an evaluation's velocity rates.
    auto split = [&](const Eval& e, double E[3], double I[3]) {
        for (int j = 0; j < 3; ++j) {
            I[j] = inertial ? e.traction_v[j] : 0.0;
            E[j] = e.qdot[3 + j] - I[j];
        }
    };
    // One implicit stage at the positions q_pos: velocities and drive states from their right-hand sides.
    auto stage = [&](HerState& st, Geometry& geo, Eval& ev, const double rhs_v[3],
                     const Eigen::Matrix<double, 4, 1>& rhs_z, const double I_guess[3]) {
        for (int j = 0; j < 3; ++j) st.q[3 + j] = rhs_v[j] + g * dt * I_guess[j];
        geometry(st, geo);
        if (!geo.valid) return StepStatus::EndOfTerrain;
        if (inertial) {
            double v[3] = {st.q[3], st.q[4], st.q[5]};
            if (!implicit_traction(geo, rhs_v, rhs_z, g * dt, v, st.z)) return StepStatus::Diverged;
            st.q[3] = v[0];
            st.q[4] = v[1];
            st.q[5] = v[2];
            set_velocities(geo, v);  // the velocity-dependent part at the solved velocities
        } else if (!implicit_drive(geo, rhs_z, g * dt, st.z)) {
            return StepStatus::Diverged;
        }
        forces_extended(geo, st.z, ev);
        return StepStatus::Ok;
    };
    for (int k = 0; k < n; ++k) {
        const Eval& e1 = cached_evaluation(state_);
        double E1[3], I1[3];
        split(e1, E1, I1);
        const Eigen::Matrix<double, 6, 1> q1dot = e1.qdot;
        HerState s = state_;
        const Geometry& g1 = cached_geometry(state_);
        s.d_guess_m[0] = g1.d_guess_m[0];
        s.d_guess_m[1] = g1.d_guess_m[1];
        // Stage 2 at c = g.
        HerState s2 = s;
        for (int j = 0; j < 3; ++j) s2.q[j] = s.q[j] + g * dt * q1dot[j];
        double rhs2[3];
        for (int j = 0; j < 3; ++j) rhs2[j] = s.q[3 + j] + g * dt * E1[j];
        StepStatus st = stage(s2, g2, e2, rhs2, s.z, I1);
        if (st != StepStatus::Ok) { dirty_ = true; return st; }
        double E2[3], I2[3];
        split(e2, E2, I2);
        // Stage 3 at c = 1: the new state.
        HerState s3 = s;
        for (int j = 0; j < 3; ++j) s3.q[j] = s.q[j] + dt * (dl * q1dot[j] + (1.0 - dl) * e2.qdot[j]);
        s3.d_guess_m[0] = g2.d_guess_m[0];
        s3.d_guess_m[1] = g2.d_guess_m[1];
        s3.z = s2.z;
        double rhs3[3];
        for (int j = 0; j < 3; ++j)
            rhs3[j] = s.q[3 + j] + dt * (dl * E1[j] + (1.0 - dl) * E2[j]) + (1.0 - g) * dt * I2[j];
        const Eigen::Matrix<double, 4, 1> rhs_z3 = s.z + (1.0 - g) * dt * e2.zdot;
        st = stage(s3, g3, e3, rhs3, rhs_z3, I2);
        if (st != StepStatus::Ok) { dirty_ = true; return st; }
        // The quadratures with the implicit weights (0, 1 - g, g) at the nodes (0, g, 1): order 2.
        s3.time_s = t0 + (k + 1) * dt;
        s3.energy_J = s.energy_J + dt * ((1.0 - g) * e2.power_W + g * e3.power_W);
        s3.energy_cmd_J = s.energy_cmd_J + dt * ((1.0 - g) * e2.power_cmd_W + g * e3.power_cmd_W);
        s3.damper_J = s.damper_J + dt * ((1.0 - g) * e2.damper_W + g * e3.damper_W);
        double* acc[5] = {&s3.shaft_J, &s3.electric_J, &s3.joule_J, &s3.friction_J, &s3.gear_J};
        for (int j = 0; j < 5; ++j) *acc[j] += dt * ((1.0 - g) * e2.aux[j] + g * e3.aux[j]);
        if (!(s3.q.allFinite() && s3.z.allFinite())) { dirty_ = true; return StepStatus::Diverged; }
        if (std::fabs(s3.q[2]) > kHalfPi) { dirty_ = true; return StepStatus::Flipped; }
        state_ = s3;
        // The last stage's geometry and evaluation are those of the new state.
        geo_ = g3;
        geo_ok_ = true;
        eval_ = e3;
        std::memcpy(eval_T_, T_Nm_, sizeof(T_Nm_));
        std::memcpy(eval_z_, state_.z.data(), sizeof(eval_z_));
        eval_ok_ = true;
    }
    state_.time_s = t0 + h;
    dirty_ = true;
    return StepStatus::Ok;
}

}  // namespace her
