// HER plant: planar chassis on two suspended, driven wheels over a 2D terrain: the paper's massless wheels
// with ideal torque motors (the default), or inertial wheels with slip-curve friction and DC drives.
// This is the physics of the FMU and knows nothing of FMI (../../../../shared/MODEL.md, docs/model.md).
// Frames: global x forward, y up; angles counter-clockwise positive; SI units throughout.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>

#include "drive.hpp"
#include "terrain.hpp"

namespace her {

/// Robot and integrator parameters (MODEL.md parameter table, plant side).
struct HerParams {
    double mass_kg = 120.0;           ///< chassis mass m
    double inertia_kgm2 = 15.22;      ///< chassis pitch inertia I about the CM
    double wheel_radius_m = 0.3;      ///< wheel radius r
    double L1_m = 0.7;                ///< CM -> rear wheel centre, along the chassis
    double L2_m = 0.7;                ///< CM -> front wheel centre, along the chassis
    double h1_m = 0.425;              ///< unloaded CM -> rear wheel centre, normal to the chassis
    double h2_m = 0.425;              ///< unloaded CM -> front wheel centre, normal to the chassis
    double stiffness_N_per_m = 1e5;   ///< suspension stiffness K
    double damping_Ns_per_m = 4.8e3;  ///< suspension damping c
    double Fsat1_N = 320.0;           ///< rear motor saturation as a traction force
    double Fsat2_N = 320.0;           ///< front motor saturation as a traction force
    double mu = 0.5;                  ///< true wheel-terrain friction (unless the terrain table has a mu column)
    double gravity_m_per_s2 = 9.8;    ///< gravity g
    double x0_m = 0.0;                ///< initial CM abscissa (start at rest in equilibrium)
    bool motor_reaction_torque = false;  ///< add r*F_i to the chassis pitch moment (lever h + r)
    bool ideal_grip = false;             ///< wheels transmit the saturated command, no friction limit
    double max_substep_s = 1e-3;         ///< largest RK4 (or ROS2) sub-step inside a communication step (extended: IMEX)
    // --- beyond the paper (docs/model.md); the defaults are the paper's model ---
    std::string wheel_model = "massless";  ///< "massless" (the paper's) or "inertial" (spin state, slip law)
    double J1_kgm2 = 0.35;                 ///< rear wheel + reflected rotor spin inertia (inertial wheel)
    double J2_kgm2 = 0.35;                 ///< front wheel + reflected rotor spin inertia (inertial wheel)
    std::string friction_model = "coulomb";  ///< inertial wheel: "coulomb", "burckhardt" or "janosi"
    double mu_k = 0.5;                     ///< kinetic friction coefficient (coulomb, <= mu)
    double v_window_m_per_s = 0.01;        ///< regularisation window of the Coulomb law
    double v_stribeck_m_per_s = 0.1;       ///< Stribeck velocity of the mu -> mu_k drop
    double burckhardt_c1 = 1.2801, burckhardt_c2 = 23.99, burckhardt_c3 = 0.52;  ///< curve shape (dry asphalt)
    double janosi_K = 0.1;                 ///< Janosi-Hanamoto slip modulus (shear modulus / patch length)
    double slip_eps_m_per_s = 0.1;         ///< speed floor of the slip ratio's denominator
    std::string motor_model = "ideal";     ///< "ideal" (torque source, Fsat) or "dc" (DcMotor below)
    DcMotor motor;                         ///< DC drive parameters (both wheels)
    bool locate_events = false;  ///< CS, paper's model: sub-step to each switch (the event indicators')
    bool event_indicators = true;  ///< ME: report the event indicators (false: constant, no events)
};

/// Event indicators (docs/model.md "Events"): per wheel (rear, then front) contact, suspension force, the
/// two friction margins and the two motor margins; then the flip-over margin. Each changes sign where
/// the model switches.
inline constexpr int kNumEventIndicators = 13;

/// The models selected by the parameters' names (resolve() checks them).
struct Models {
    WheelModel wheel = WheelModel::Massless;
    MotorModel motor = MotorModel::Ideal;
    FrictionLaw friction;
    /// The paper's model: massless wheels and ideal motors (RK4 on the chassis states only).
    bool paper() const { return wheel == WheelModel::Massless && motor == MotorModel::Ideal; }
};

/// Resolves the model names and friction coefficients of p into m; returns "" or what is wrong.
std::string resolve(const HerParams& p, Models& m);

/// Checks the parameters; returns an empty string or a sentence naming the bad one and why.
std::string validate(const HerParams& p);

/// Mechanical state and integrated auxiliaries; plain data, safe to copy byte-wise.
struct HerState {
    double time_s = 0.0;
    Eigen::Matrix<double, 6, 1> q = Eigen::Matrix<double, 6, 1>::Zero();  ///< xc, yc, alpha, vxc, vyc, omega
    double energy_J = 0.0;         ///< integral of transmitted power sum |F_i V_ci|
    double energy_cmd_J = 0.0;     ///< integral of commanded power sum |F_cmd,i V_ci|
    double damper_J = 0.0;         ///< integral of damper dissipation sum c xi_dot_i^2
    double d_guess_m[2] = {0.0, 0.0};  ///< warm start of the wheel-position solve, CM -> wheel centre
    /// Drive states: w1, w2 wheel spin rates (rad/s, inertial wheel), i1, i2 armature currents (A, DC drive).
    Eigen::Matrix<double, 4, 1> z = Eigen::Matrix<double, 4, 1>::Zero();
    double shaft_J = 0.0;     ///< integral of sum |T_i w_i| at the wheel shafts (the paper's energy)
    double electric_J = 0.0;  ///< integral of sum V_i i_i (DC drive; ideal motor: the shaft power)
    double joule_J = 0.0;     ///< integral of sum R i_i^2
    double friction_J = 0.0;  ///< integral of the slip dissipation sum F_i (r w_i - V_i)
    double gear_J = 0.0;      ///< integral of the gear losses
};

/// Per-wheel quantities at the current state and inputs.
struct WheelOutputs {
    double xi_m = 0.0;         ///< suspension deflection (negative: compression)
    double xi_dot_m_per_s = 0.0;
    double Fs_N = 0.0;         ///< suspension force on the chassis along +n (>= 0)
    double gamma_rad = 0.0;    ///< contact angle (centers-curve slope angle)
    double N_N = 0.0;          ///< normal contact force
    double F_N = 0.0;          ///< transmitted traction force (along the terrain tangent)
    double F_cmd_N = 0.0;      ///< commanded traction after motor saturation, T/r clipped
    double x_m = 0.0;          ///< wheel-centre position
    double y_m = 0.0;
    double V_m_per_s = 0.0;    ///< wheel-centre speed along the centers curve
    bool contact = false;      ///< wheel touches the terrain
    bool slip = false;         ///< friction limit active (transmits mu N); inertial: |lambda| past the grip zone
};

/// One wheel's drive quantities (docs/model.md): kept apart from WheelOutputs, so that the paper's
/// evaluation, which never sets them, does not copy them.
struct DriveOutputs {
    double omega_rad_per_s = 0.0;  ///< wheel spin rate (massless: the rolling rate V / r)
    double slip_ratio = 0.0;   ///< (r w - V) / max(|r w|, |V|, eps) (massless: 0)
    double v_slip_m_per_s = 0.0;  ///< r w - V (massless: 0)
    double T_Nm = 0.0;         ///< shaft torque at the wheel (massless: r F)
    double P_mech_W = 0.0;     ///< shaft power T w
    double i_A = 0.0;          ///< armature current (DC drive)
    double V_V = 0.0;          ///< terminal voltage (DC drive)
    double P_el_W = 0.0;       ///< electrical power V i (ideal motor: T w)
    double P_joule_W = 0.0;    ///< Joule loss R i^2
};

/// Everything the FMU reports at the current state and inputs.
struct HerOutputs {
    double xc_m = 0.0, yc_m = 0.0, alpha_rad = 0.0;
    double vxc_m_per_s = 0.0, vyc_m_per_s = 0.0, omega_rad_per_s = 0.0;
    double V_L_m_per_s = 0.0;      ///< longitudinal speed along the chassis axis t
    double a_L_m_per_s2 = 0.0;     ///< longitudinal acceleration along t
    WheelOutputs wheel[2];         ///< 0: rear (1), 1: front (2)
    DriveOutputs drive[2];         ///< the wheels' drive quantities, same order
    double power_W = 0.0;          ///< sum |F_i V_ci|
    double power_cmd_W = 0.0;      ///< sum |F_cmd,i V_ci|
    double energy_J = 0.0;
    double damper_J = 0.0;
    double mech_energy_J = 0.0;    ///< 1/2 m v^2 + 1/2 I omega^2 + m g yc + sum 1/2 K xi^2
    double power_shaft_W = 0.0;    ///< sum |T_i w_i| (the paper's P)
    double power_el_W = 0.0;       ///< sum V_i i_i
    double power_joule_W = 0.0;    ///< sum R i_i^2
    double shaft_J = 0.0, electric_J = 0.0, joule_J = 0.0, friction_J = 0.0, gear_J = 0.0;  ///< HerState's
    double spin_energy_J = 0.0;    ///< sum 1/2 J_i w_i^2
    double magnetic_energy_J = 0.0;  ///< sum 1/2 L i_i^2
    bool flipped = false;
    bool end_of_terrain = false;
};

/// Why a step stopped.
enum class StepStatus { Ok, Flipped, EndOfTerrain, Diverged };
/// What happened, as a sentence fragment: "the robot flipped over (|alpha| > 90 deg)", ...
const char* describe(StepStatus s) noexcept;
/// True for the reasons that end a run (Flipped, EndOfTerrain); a diverged step may be retried.
bool ends_run(StepStatus s) noexcept;

/// The plant: owns its terrain, state and inputs. No heap allocation after initialize().
class Plant {
public:
    /// Builds the terrain and centers curve and puts the robot at rest in equilibrium at x0.
    /// Returns an empty string on success, otherwise what went wrong.
    std::string initialize(const HerParams& params, const TerrainSpec& terrain, const std::string& resource_dir);

    /// Motor torques T1 (rear), T2 (front) in N m, held until changed.
    void set_torques(double T1_Nm, double T2_Nm);

    /// Highest order of the torque derivatives set_torque_derivatives takes.
    static constexpr int kTorqueOrders = 3;
    /// Time derivatives of T1, T2 at the start of each step (`d[i][k - 1]`: order k, N m / s^k): over a step
    /// from t0 the torques are T_i + sum_k d[i][k - 1] (t - t0)^k / k! (fmi2SetRealInputDerivatives; all
    /// zero: held). The paper's models only (massless wheels, ideal motors): false, nothing set, otherwise.
    bool set_torque_derivatives(const double d[2][kTorqueOrders]);

    /// Advances by h_s in equal RK4 sub-steps of at most max_substep_s. Otherwise than Ok (|alpha| > 90 deg,
    /// a wheel at the end of the terrain, a non-finite state) the state stays at the last valid sub-step.
    StepStatus step(double h_s);

    const HerState& state() const { return state_; }
    void set_state(const HerState& s);
    /// Outputs at the current state and inputs (recomputed lazily; reading them never changes the state).
    const HerOutputs& outputs() const;
    const HerParams& params() const { return p_; }
    const Models& models() const { return models_; }
    double holding_force_N() const { return F_hold_N_; }
    double torque(int i) const { return T_Nm_[i]; }

    /// What stops a run at the current state: Flipped, EndOfTerrain (a wheel off the terrain) or Ok.
    StepStatus stop_condition() const;
    /// The outputs at the current state with the flag of `reason` set (the last valid state of a run
    /// that ends for `reason`, reported with why it ended). No allocation.
    HerOutputs stopped_outputs(StepStatus reason) const;

    /// State derivative d/dt (xc, yc, alpha, vxc, vyc, omega) at the stored inputs (Model Exchange).
    Eigen::Matrix<double, 6, 1> derivative(const HerState& s) const;
    /// The event indicators at s and the stored inputs (kNumEventIndicators values, see above):
    /// [6 i + 0] the fully extended wheel's depth below the centers curve (> 0: contact), [6 i + 1] the
    /// unclamped suspension force -K xi - c xi_dot (N; -1 without contact), [6 i + 2], [6 i + 3] the
    /// friction margins hiF - F_cmd and F_cmd - loF (N; 1e9 when unbounded or unloaded), [6 i + 4],
    /// [6 i + 5] the motor margins Fsat - T/r and T/r + Fsat (N), [12] pi/2 - |alpha| (rad).
    void event_indicators(const HerState& s, double z[kNumEventIndicators]) const;

private:
    /// The state-only part of one wheel's evaluation: position, suspension, contact geometry, friction bounds.
    struct WheelGeometry {
        WheelOutputs w;            ///< all but F_cmd_N, F_N, N_N, slip (those depend on the torques)
        double d = 0.0;            ///< CM -> wheel centre along -n (solved)
        double cd = 1.0, sd = 0.0; ///< cos, sin of delta = gamma - alpha
        double cg = 1.0, sg = 0.0; ///< cos, sin of gamma
        double loF = 0.0, hiF = 0.0;  ///< friction bounds of the transmitted force (when `limited`)
        bool limited = false;      ///< loaded and not ideal grip: the transmitted force is clamped to [loF, hiF]
        bool hanging = false;      ///< on the terrain but hanging free (no contact)
        double depth = 0.0;        ///< the fully extended wheel centre's depth below the centers curve (m)
        double Fs_raw = -1.0;      ///< -K xi - c xi_dot before the clamp at 0 (N; -1 without contact)
        bool mu_known = false;     ///< mu holds the friction coefficient at the contact
        double mu = 0.0;           ///< friction coefficient at the contact (when mu_known)
    };
    /// The state-only part of one evaluation at (q, d_guess): all that does not depend on the torques.
    struct Geometry {
        double key[8] = {};        ///< q then d_guess_m of the state it was computed at (bit pattern compared)
        double ca = 1.0, sa = 0.0; ///< cos, sin of alpha
        double d_guess_m[2] = {0.0, 0.0};  ///< warm starts after the wheel-position solve
        double damper_W = 0.0;     ///< sum c xi_dot_i^2 over the loaded wheels
        WheelGeometry wheel[2];
        bool valid = true;         ///< false when a wheel left the terrain's valid range
    };
    /// Everything one evaluation of the model produces.
    struct Eval {
        Eigen::Matrix<double, 6, 1> qdot = Eigen::Matrix<double, 6, 1>::Zero();
        Eigen::Matrix<double, 4, 1> zdot = Eigen::Matrix<double, 4, 1>::Zero();  ///< drive states' rates
        double aux[5] = {};  ///< rates of shaft_J, electric_J, joule_J, friction_J, gear_J
        double traction_v[3] = {};  ///< inertial wheels: the traction forces' part of d(vx, vy, omega)/dt
        DriveOutputs d[2];   ///< the extended models' drive quantities (the paper's: unset)
        double power_W = 0.0, power_cmd_W = 0.0, damper_W = 0.0, a_L = 0.0;
        WheelOutputs w[2];
        bool valid = true;  ///< false when a wheel left the terrain's valid range
    };
    /// The state-only part of an evaluation at s (the wheel-position solve starts from s.d_guess_m).
    void geometry(const HerState& s, Geometry& g) const;
    /// The velocity-dependent part of wheel i's geometry (xi_dot, V, Fs, the friction bounds; adds its
    /// damper power to g.damper_W) at chassis velocities (vx, vy, om), its positions already in g.
    void velocity_part(Geometry& g, int i, double vx, double vy, double om) const;
    /// g at other chassis velocities v (vx, vy, omega), the same positions: its velocity-dependent part anew.
    void set_velocities(Geometry& g, const double v[3]) const;
    /// The torque part: commands, friction limit, contact forces, accelerations, power. F_hold forces
    /// F1 = F2 = *F_hold, no friction limit.
    void forces(const Geometry& g, Eval& e, const double* F_hold) const;
    /// The torque part of the extended models (inertial wheel and/or DC drive) at drive states z.
    void forces_extended(const Geometry& g, const Eigen::Matrix<double, 4, 1>& z, Eval& e) const;
    /// One wheel of forces_extended(): its spin and current rates, force and powers.
    struct WheelDrive {
        double F = 0.0, N = 0.0, T = 0.0, w = 0.0, lambda = 0.0, v_slip = 0.0, F_cmd = 0.0;
        double w_dot = 0.0, i_dot = 0.0;
        bool slip = false;
        MotorState motor;
    };
    WheelDrive drive_wheel(const WheelGeometry& wg, int i, double w, double current) const;
    /// One model evaluation at s (updates only s.d_guess_m): geometry() then forces().
    void evaluate(HerState& s, Eval& e, const double* F_hold) const;
    /// One RK4 sub-step of dt of s, in place (warm starts set, first-stage evaluation e1; time unset);
    /// false when a stage left the terrain. With torque derivatives (ramp_) the middle stages see the
    /// torques tau_mid s, the last stage tau_end s, into the communication step from `base`.
    bool rk4_substep(HerState& s, const Eval& e1, double dt, const double base[2], double tau_mid,
                     double tau_end);
    /// Plant::step with solver.locate_events: RK4 sub-steps that end at the first sign change of an event
    /// indicator (regula falsi on the sub-step's length).
    StepStatus step_locating(double h);
    /// Steps the extended models by h in IMEX ARS(2,2,2) sub-steps (docs/model.md "Integration").
    StepStatus step_extended(double h);
    /// Solves the implicit stage z = rhs + a G(z) of the drive states at geometry g (z: the start guess in,
    /// the root out); false when no root was bracketed.
    bool implicit_drive(const Geometry& g, const Eigen::Matrix<double, 4, 1>& rhs, double a,
                        Eigen::Matrix<double, 4, 1>& z) const;
    /// Inertial wheels: solves the implicit stage of the chassis velocities and the spins together,
    /// v = rhs_v + a sum_k B_k F_k(v, w_k) and w = rhs_w + a (T - r F(v, w)) / J, at the stage's positions
    /// (geometry g); the currents follow in closed form. v, z: the start guess in, the root out.
    bool implicit_traction(const Geometry& g, const double rhs_v[3], const Eigen::Matrix<double, 4, 1>& rhs_z,
                           double a, double v[3], Eigen::Matrix<double, 4, 1>& z) const;
    /// Rest state of the drive: the spin slip that transmits the holding force (or the law's largest
    /// force, when friction cannot hold the robot), the current that gives the holding torque.
    void initial_drive_state(HerState& s) const;
    /// geometry() at s, from the cache when it holds the same q and warm starts (bit for bit).
    const Geometry& cached_geometry(const HerState& s) const;
    /// The evaluation at s with the stored torques, from the caches when they hold the same q, warm
    /// starts and torques (bit for bit); the warm starts it ends at are cached_geometry(s).d_guess_m.
    const Eval& cached_evaluation(const HerState& s) const;
    void refresh_outputs() const;
    std::string solve_equilibrium();

    HerParams p_;
    Models models_;
    Terrain terrain_;
    HerState state_;
    mutable HerOutputs out_;
    mutable bool dirty_ = true;
    // One evaluation serves the outputs, the step's first RK4 stage and the check at its end: a cached
    // Geometry keyed on (q, d_guess) and an Eval keyed on that Geometry and the torques. The evaluation is a
    // pure function of these, the parameters and the terrain, so only initialize() must drop them.
    mutable Geometry geo_;
    mutable bool geo_ok_ = false;
    mutable Eval eval_;
    Eval scratch_[3];          ///< rk4_substep's stage evaluations (no construction per sub-step)
    HerState scratch_state_;   ///< rk4_substep's stage state
    mutable double eval_T_[2] = {0.0, 0.0};
    mutable double eval_z_[4] = {0.0, 0.0, 0.0, 0.0};
    mutable bool eval_ok_ = false;
    double T_Nm_[2] = {0.0, 0.0};
    double F_hold_N_ = 0.0;
    double dT_[2][kTorqueOrders] = {};  ///< set_torque_derivatives
    bool ramp_ = false;                  ///< a derivative is not zero
    /// The torques `tau` s into a step from `base` (N m), when ramp_.
    void torques_at(const double base[2], double tau);
};

/// Plant::velocity_part in the header, so that geometry()'s call inlines (it runs at every stage).
inline void Plant::velocity_part(Geometry& g, int i, double vx, double vy, double om) const {
    WheelGeometry& wg = g.wheel[i];
    WheelOutputs& w = wg.w;
    const double ca = g.ca, sa = g.sa, si = i == 0 ? -p_.L1_m : p_.L2_m, d = wg.d;
    if (wg.hanging) {
        const double hi = i == 0 ? p_.h1_m : p_.h2_m;
        w.V_m_per_s = std::hypot(vx + om * (hi * ca - si * sa), vy + om * (si * ca + hi * sa));
        return;
    }
    if (!w.contact) return;
    const double cg = wg.cg, sg = wg.sg, cd = wg.cd, sd = wg.sd, c = p_.damping_Ns_per_m;
    // (20): the wheel centre slides along the centers curve.
    const double xi_dot = (cg * (vy + om * (si * ca + d * sa)) - sg * (vx + om * (d * ca - si * sa))) / cd;
    const double xwd = vx + om * (d * ca - si * sa) + xi_dot * sa;
    const double ywd = vy + om * (si * ca + d * sa) - xi_dot * ca;
    w.xi_dot_m_per_s = xi_dot;
    w.V_m_per_s = cg * xwd + sg * ywd;
    wg.Fs_raw = -p_.stiffness_N_per_m * w.xi_m - c * xi_dot;
    const double Fs = std::max(0.0, wg.Fs_raw);
    w.Fs_N = Fs;
    wg.limited = false;
    wg.loF = wg.hiF = 0.0;
    if (Fs > 0.0) g.damper_W += c * xi_dot * xi_dot;
    if (Fs > 0.0 && !p_.ideal_grip) {
        // Conditions e, f with the true mu: |F| <= mu N, N from (7). With a mu column in the terrain
        // table, mu is the one at the contact point p_wi - r n_gi (x = x_wi + r sin gamma_i).
        if (!wg.mu_known) {
            wg.mu = terrain_.friction(w.x_m + p_.wheel_radius_m * sg, p_.mu);
            wg.mu_known = true;
        }
        const double mu = wg.mu;
        const double dp = cd + mu * sd, dm = cd - mu * sd;
        wg.hiF = dp > 0.0 ? mu * Fs / dp : HUGE_VAL;
        wg.loF = dm > 0.0 ? -mu * Fs / dm : -HUGE_VAL;
        wg.limited = true;
    }
}

}  // namespace her
