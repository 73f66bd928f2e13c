// Friction laws of the inertial wheel and the DC motor drive (docs/model.md "Wheel spin", "DC drive").
#include "drive.hpp"

#include <algorithm>
#include <cmath>

namespace her {
namespace {

/// Motor shaft power (W) over which the gear efficiency blends from motoring (eta) to back-driven (1/eta):
/// a smooth switch, so that holding torque at rest does not chatter between the two.
constexpr double kGearPowerWindow_W = 10.0;

}  // namespace

double slip_ratio(double v_wheel, double V, double eps) {
    return (v_wheel - V) / std::max({std::fabs(v_wheel), std::fabs(V), eps});
}

double burckhardt_peak_slip(double c1, double c2, double c3) {
    return c3 > 0.0 ? std::clamp(std::log(c1 * c2 / c3) / c2, 0.0, 1.0) : 1.0;
}

double burckhardt(double c1, double c2, double c3, double lam) { return c1 * (1.0 - std::exp(-c2 * lam)) - c3 * lam; }

double friction_coefficient(const FrictionLaw& law, double mu, double v_wheel, double V) {
    switch (law.model) {
        case FrictionModel::Coulomb: {
            // Regularised Coulomb with a Stribeck drop: mu_s at the onset of slip, mu_k when sliding fast.
            const double vs = v_wheel - V;
            const double mu_k = mu * law.mu_k_ratio;
            const double x = vs / law.v_stribeck;
            return (mu_k + (mu - mu_k) * std::exp(-x * x)) * std::tanh(vs / law.v_window);
        }
        case FrictionModel::Burckhardt: {
            const double lam = slip_ratio(v_wheel, V, law.eps), a = std::fabs(lam);
            const double shape = burckhardt(law.c1, law.c2, law.c3, a);
            return std::copysign(mu * shape / law.burckhardt_peak, lam);
        }
        case FrictionModel::Janosi: {
            const double lam = slip_ratio(v_wheel, V, law.eps);
            return std::copysign(mu * (1.0 - std::exp(-std::fabs(lam) / law.slip_K)), lam);
        }
    }
    return 0.0;
}

MotorState dc_motor(const DcMotor& m, double i, double w, double T_cmd) {
    MotorState s;
    const double w_m = m.gear * w, emf = m.k_t * w_m;
    const double i_cmd = std::clamp(T_cmd / (m.gear * m.k_t * m.efficiency), -m.i_max, m.i_max);
    if (m.L > 0.0) {
        s.i = i;
        s.V = std::clamp(m.R * i + emf + m.L * m.bandwidth * (i_cmd - i), -m.V_supply, m.V_supply);
        s.di_dt = (s.V - m.R * i - emf) / m.L;
    } else {
        // No inductance: the loop sets the current at once, within what the supply can drive.
        s.i = std::clamp(i_cmd, (-m.V_supply - emf) / m.R, (m.V_supply - emf) / m.R);
        s.V = m.R * s.i + emf;
    }
    const double P_shaft = m.k_t * s.i * w_m;
    // Beyond 20 windows tanh is +-1 in double precision: eta or 1/eta without the power function.
    const double x = P_shaft / kGearPowerWindow_W;
    const double eff = x > 20.0 ? m.efficiency : x < -20.0 ? 1.0 / m.efficiency : std::pow(m.efficiency, std::tanh(x));
    s.torque = m.gear * m.k_t * s.i * eff;
    s.P_el = s.V * s.i;
    s.P_joule = m.R * s.i * s.i;
    s.P_gear = P_shaft * (1.0 - eff);
    return s;
}

double dc_implicit_current(const DcMotor& m, double rhs, double a, double w, double T_cmd) {
    const double emf = m.k_t * m.gear * w, wc = m.bandwidth;
    const double i_cmd = std::clamp(T_cmd / (m.gear * m.k_t * m.efficiency), -m.i_max, m.i_max);
    const double i_loop = (rhs + a * wc * i_cmd) / (1.0 + a * wc);
    const double V_loop = m.R * i_loop + emf + m.L * wc * (i_cmd - i_loop);
    if (std::fabs(V_loop) <= m.V_supply) return i_loop;
    const double V = std::copysign(m.V_supply, V_loop);
    return (rhs + a * (V - emf) / m.L) / (1.0 + a * m.R / m.L);
}

}  // namespace her
