// Wheel-terrain friction laws of the inertial wheel and the DC motor drive (docs/model.md): pure
// functions of one wheel's slip and one motor's state, shared by the plant's integrator and its Jacobian.
// SI units; signs: forward drive and forward spin positive.
#pragma once

namespace her {

/// Which wheel model the plant integrates (`wheel.model`).
enum class WheelModel { Massless, Inertial };
/// Which friction law an inertial wheel has (`friction.model`).
enum class FrictionModel { Coulomb, Burckhardt, Janosi };
/// Which motor drives a wheel (`motor.model`).
enum class MotorModel { Ideal, Dc };

/// Parameters of the friction laws of the inertial wheel (the peak coefficient is the plant's mu).
struct FrictionLaw {
    FrictionModel model = FrictionModel::Coulomb;
    double mu_k_ratio = 1.0;    ///< kinetic / static coefficient (Coulomb)
    double v_window = 0.01;     ///< regularisation window of the Coulomb law, m/s
    double v_stribeck = 0.1;    ///< Stribeck velocity of the static -> kinetic drop, m/s
    double c1 = 1.2801, c2 = 23.99, c3 = 0.52;  ///< Burckhardt coefficients (shape; scaled to peak mu)
    double burckhardt_peak = 1.0;               ///< max over lambda in [0, 1] of the unscaled curve
    double burckhardt_slip = 1.0;               ///< the slip ratio of that maximum
    double slip_K = 0.1;        ///< Janosi-Hanamoto slip modulus K / patch length (dimensionless)
    double eps = 0.1;           ///< speed floor of the slip ratio's denominator, m/s
};

/// Slip ratio (r w - V) / max(|r w|, |V|, eps): finite at rest, in [-1, 1] once a speed exceeds eps.
double slip_ratio(double v_wheel, double V, double eps);

/// Signed friction coefficient of a wheel with peak coefficient mu at rim speed v_wheel = r w and
/// wheel-centre speed V (the traction force is F = coefficient * N).
double friction_coefficient(const FrictionLaw& law, double mu, double v_wheel, double V);

/// The slip ratio in [0, 1] of the unscaled Burckhardt curve's maximum (closed form: ln(c1 c2 / c3) / c2).
double burckhardt_peak_slip(double c1, double c2, double c3);
/// The unscaled Burckhardt curve at slip ratio lam >= 0.
double burckhardt(double c1, double c2, double c3, double lam);

/// DC motor drive of one wheel: armature R, L, k_t = k_e, gear and its efficiency, supply and current limit,
/// and a current loop of bandwidth `bandwidth` (rad/s) with ideal feed-forward (docs/model.md).
struct DcMotor {
    double R = 0.1;          ///< armature resistance, ohm
    double L = 5e-5;         ///< armature inductance, H
    double k_t = 0.12;       ///< torque constant = back-EMF constant, N m/A = V s/rad
    double gear = 25.0;      ///< gear ratio motor : wheel
    double efficiency = 0.8; ///< gear efficiency (motoring: eta, back-driven: 1/eta on the torque)
    double V_supply = 48.0;  ///< supply voltage, V
    double i_max = 40.0;     ///< current limit of the driver, A
    double bandwidth = 2000.0;  ///< current-loop bandwidth, rad/s
};

/// One motor's terminal quantities at armature current i (A), wheel speed w (rad/s) and wheel-torque command
/// T_cmd (N m).
struct MotorState {
    double di_dt = 0.0;    ///< current rate, A/s (0 when L = 0: the current is then algebraic)
    double i = 0.0;        ///< armature current, A (the state, or the algebraic current when L = 0)
    double V = 0.0;        ///< terminal voltage, V
    double torque = 0.0;   ///< torque at the wheel, N m
    double P_el = 0.0;     ///< electrical power V i, W
    double P_joule = 0.0;  ///< Joule loss R i^2, W
    double P_gear = 0.0;   ///< gear loss (motor shaft power - wheel power), W, >= 0
};

/// Evaluates the drive: current command T_cmd / (gear k_t eta) limited to +-i_max, feed-forward plus
/// proportional voltage V = R i + k_e w_m + L bandwidth (i_cmd - i) limited to +-V_supply.
MotorState dc_motor(const DcMotor& m, double i, double w, double T_cmd);

/// The current i = rhs + a di/dt(i, w, T_cmd) of an implicit stage of step a (s) at wheel speed w (L > 0):
/// di/dt is piecewise linear and decreasing in i (the loop, or the supply's limit), so the root is unique
/// and each piece has it in closed form; the piece whose voltage is consistent is the one.
double dc_implicit_current(const DcMotor& m, double rhs, double a, double w, double T_cmd);

}  // namespace her
