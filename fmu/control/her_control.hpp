// The HER control laws DRTC and TVC for an ECU (MODEL.md "DRTC", (37)-(38)): plain C++17, no FMI, no heap,
// no exceptions. A second, independent implementation of controllers/drtc.py and controllers/tvc.py that
// reproduces their every branch: contact loss, the vertex fallback, singular contacts (cos delta <= kCosMin),
// the least-power candidates with the TIE_RTOL tie-break ("utilisation" or "paper") and the sensor-fault
// guard of controllers/base.py. The arithmetic follows the Python operations in the same order, so on
// the same inputs the torques are equal to the last bit (tests/test_native_equality.py).
//
// Frames and signs are MODEL.md's: chassis axes t (forward) and n (chassis up), pitch alpha > 0 nose up,
// contact angle gamma_i of wheel i (1 rear, 2 front), delta_i = gamma_i - alpha, deflection xi_i < 0 in
// compression, traction F_i > 0 driving forward, torque T_i = r F_i.
//
//   her::control::Model model;                      // MODEL.md's defaults; change fields, then validate()
//   if (const char* why = her::control::validate(model)) { ... refuse ... }
//   her::control::Drtc drtc(model, her::control::TieBreak::utilisation);
//   her::control::Command cmd = drtc.step(vd, measurement);   // noexcept, constant time
#pragma once

namespace her::control {

/// Relative power difference below which two DRTC candidates are tied (controllers.drtc.TIE_RTOL).
inline constexpr double kTieRtol = 1e-6;
/// Smallest cos(delta_i) for which a contact is modelled (controllers.traction_model.COS_MIN).
inline constexpr double kCosMin = 1e-3;

/// The controller's copy of the robot parameters, SI units (controllers.params.RobotModel).
struct Model {
    double m = 120.0;      ///< chassis mass, kg (> 0)
    double I = 15.22;      ///< pitch inertia about the CM, kg m^2 (> 0); unused by the laws
    double r = 0.3;        ///< wheel radius, m (> 0)
    double L1 = 0.7;       ///< CM -> rear wheel centre along t, m (> 0); unused by the laws
    double L2 = 0.7;       ///< CM -> front wheel centre along t, m (> 0); unused by the laws
    double h1 = 0.425;     ///< unloaded CM -> rear wheel centre along -n, m (> 0)
    double h2 = 0.425;     ///< unloaded CM -> front wheel centre along -n, m (> 0)
    double K = 1e5;        ///< suspension stiffness, N/m (> 0)
    double c = 4.8e3;      ///< suspension damping, N s/m (>= 0)
    double Fsat1 = 320.0;  ///< rear saturation as traction force, N (> 0)
    double Fsat2 = 320.0;  ///< front saturation as traction force, N (> 0)
    double g = 9.8;        ///< gravity, m/s^2 (>= 0)
    double mu = 0.5;       ///< friction coefficient estimate (> 0)
    double sf = 1.0;       ///< safety factor (> 0): the laws use mu/sf and Fsat_i/sf
    double Kp = 2.45;      ///< speed-loop gain, 1/s (>= 0)
};

/// nullptr when every field is finite and in range (RobotModel's bounds), else a static message naming
/// the first bad field.
const char* validate(const Model& model) noexcept;

/// How DRTC resolves least-power candidates tied within kTieRtol.
enum class TieBreak {
    utilisation,  ///< least friction utilisation max_i |F_i| / bound_i (with the balanced point)
    paper,        ///< the first tied one in the order P1, P2, F1 = 0, F2 = 0
};

/// DRTC's `case` diagnostic (controllers.drtc.CASE_*).
enum class Case : int { segment = 0, vertex = 1, front_lost = 2, rear_lost = 3, both_lost = 4 };

/// One wheel's measurements (HER.fmu outputs wheelI.*).
struct WheelMeasurement {
    double xi = 0.0;      ///< suspension deflection, m (< 0 compression)
    double xi_dot = 0.0;  ///< its rate, m/s
    double gamma = 0.0;   ///< contact angle, rad
    bool contact = false; ///< wheel touches the terrain
};

/// What the laws read (HER.fmu outputs V_L, alpha, omega, wheel1.*, wheel2.*). TVC reads V_L and alpha only.
struct Measurement {
    double V_L = 0.0;    ///< longitudinal speed along the chassis axis, m/s
    double alpha = 0.0;  ///< pitch, rad (nose up > 0)
    double omega = 0.0;  ///< pitch rate, rad/s
    WheelMeasurement wheel[2];  ///< [0] rear (1), [1] front (2)
};

/// DRTC's diagnostics (controllers.DRTC.diag_names, same order); TVC fills a_des, F1, F2, sensor_fault and
/// leaves the others nan. On a sensor fault F1 = F2 = 0, sensor_fault = 1 and the others are nan.
struct Diagnostics {
    double a_des;         ///< Kp (Vd - V_L), m/s^2
    double a_pred;        ///< (26) at the chosen forces, m/s^2
    double case_code;     ///< Case as a number
    double F1, F2;        ///< chosen traction, N
    double lo1, hi1, lo2, hi2;  ///< the rectangle D, N
    double N1_pred, N2_pred;    ///< normal forces (7) at the chosen forces, N
    double ratio1, ratio2;      ///< |F_i| / N_i_pred
    double Fs1, Fs2;            ///< suspension forces, N
    double P_pred;              ///< lambda1 |F1| + lambda2 |F2|, W
    double P_min;               ///< least power over Gamma, W
    double sensor_fault;        ///< 1 when an input was not finite, else 0
};

/// Number of fields of Diagnostics, and their names in order (without the "ctrl." prefix).
inline constexpr int kNumDiagnostics = 18;
extern const char* const kDiagnosticNames[kNumDiagnostics];
/// The Diagnostics field of each name: d.*kDiagnosticFields[i] is the value named kDiagnosticNames[i].
extern double Diagnostics::*const kDiagnosticFields[kNumDiagnostics];

/// One step's output: torques T1, T2 (N m) and the diagnostics.
struct Command {
    double T1;
    double T2;
    Diagnostics diag;
};

/// Dynamic Rough Terrain Control (the paper's Fig. 8, MODEL.md "DRTC"); memoryless.
class Drtc {
public:
    /// `model` must pass validate(); the constructor does not check it.
    explicit Drtc(const Model& model, TieBreak tie_break = TieBreak::utilisation) noexcept;
    /// Torques for desired speed `vd` (m/s, finite) and the measurement `y`.
    Command step(double vd, const Measurement& y) const noexcept;

private:
    double m_, g_, Kp_, r_, h1_, h2_, K_, c_, mu_, Fsat1_, Fsat2_;
    bool by_utilisation_;
};

/// Traditional velocity control with gravity compensation (MODEL.md (37)-(38)); memoryless.
class Tvc {
public:
    explicit Tvc(const Model& model) noexcept;
    /// Torques for desired speed `vd` (m/s) and V_L, alpha of `y`.
    Command step(double vd, const Measurement& y) const noexcept;

private:
    double half_m_, g_, Kp_, r_;
};

}  // namespace her::control
