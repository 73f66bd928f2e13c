// Analytic pins of the extended plant (docs/model.md): a wheel off the ground spins up at T/J, a locked
// rotor draws V/R, the no-load speed is V/(k_e gear), the steady torque-speed line of the DC drive, and
// the friction laws' closed forms. The robot is lifted off the ground by a state with the chassis high in
// the air (both wheels hang free), so the drive is the only thing acting on the wheel.
#include <cmath>
#include <string>

#include "plant/plant.hpp"
#include "expect.hpp"

namespace {

using her::test::expect;

/// A flat-ground plant with the given parameters, initialized; the chassis is then lifted 2 m
/// (it falls for 0.64 s before a wheel touches the ground: every test ends before).
her::Plant lifted(const her::HerParams& p, double w0 = 0.0) {
    her::TerrainSpec flat;
    her::Plant plant;
    const std::string err = plant.initialize(p, flat, "");
    expect(err.empty(), "initialize: " + err);
    her::HerState s = plant.state();
    s.q[1] += 2.0;
    s.z[0] = s.z[1] = w0;
    s.z[2] = s.z[3] = 0.0;
    plant.set_state(s);
    return plant;
}

bool near(double a, double b, double rel) { return std::fabs(a - b) <= rel * std::fabs(b); }

void spin_up_is_T_over_J() {
    her::HerParams p;
    p.wheel_model = "inertial";
    p.J1_kgm2 = 0.2;
    p.J2_kgm2 = 0.5;
    her::Plant plant = lifted(p);
    plant.set_torques(30.0, -12.0);
    for (int k = 0; k < 100; ++k) plant.step(1e-3);  // 0.1 s of free fall
    const her::HerOutputs& o = plant.outputs();
    expect(!o.wheel[0].contact && !o.wheel[1].contact, "spin-up: both wheels hang free");
    // A constant rate: the stage solves meet it to their stopping tolerance, 1e-14 relative per stage
    // (measured 4e-14 relative after 200 stages); 1e-11 bounds 200 stages at twice that tolerance.
    expect(near(o.drive[0].omega_rad_per_s, 30.0 / 0.2 * 0.1, 1e-11), "spin-up: rear w = T t / J");
    expect(near(o.drive[1].omega_rad_per_s, -12.0 / 0.5 * 0.1, 1e-11), "spin-up: front w = T t / J");
    expect(near(o.spin_energy_J, 0.5 * 0.2 * 15.0 * 15.0 + 0.5 * 0.5 * 2.4 * 2.4, 1e-12), "spin-up: 1/2 J w^2");
    expect(near(o.shaft_J, 0.5 * 0.2 * 15.0 * 15.0 + 0.5 * 0.5 * 2.4 * 2.4, 1e-12),
           "spin-up: shaft work = spin energy (trapezoid of a linear power is exact)");
}

her::HerParams dc_params() {
    her::HerParams p;
    p.wheel_model = "inertial";
    p.motor_model = "dc";
    return p;
}

void locked_rotor_draws_V_over_R() {
    her::HerParams p = dc_params();
    p.J1_kgm2 = p.J2_kgm2 = 1e12;  // the wheel cannot turn
    p.motor.i_max = 1e4;            // above V/R, so the supply is the limit
    her::Plant plant = lifted(p);
    plant.set_torques(1e6, 1e6);
    for (int k = 0; k < 200; ++k) plant.step(1e-3);  // 400 L/R time constants
    const her::HerOutputs& o = plant.outputs();
    // The current's error decays as exp(-t R / L); after 0.2 s what is left is the back-EMF of the spin
    // that 1152 N m gives the 1e12 kg m2 wheel, 3e-9 relative; 1e-7 bounds it.
    expect(near(o.drive[0].i_A, 48.0 / 0.1, 1e-7), "locked rotor: i = V / R, got " + std::to_string(o.drive[0].i_A));
    expect(near(o.drive[0].V_V, 48.0, 1e-15), "locked rotor: the driver saturates at V_supply");
    expect(near(o.drive[0].P_joule_W, 48.0 * 48.0 / 0.1, 2e-7), "locked rotor: Joule loss V^2 / R");
}

void no_load_speed_is_V_over_ke_gear() {
    her::HerParams p = dc_params();
    p.J1_kgm2 = p.J2_kgm2 = 0.05;
    her::Plant plant = lifted(p);
    plant.set_torques(500.0, 500.0);
    for (int k = 0; k < 500; ++k) plant.step(1e-3);  // mechanical time constant J R / (k gear)^2 eta = 0.7 ms
    const her::HerOutputs& o = plant.outputs();
    const double w0 = 48.0 / (0.12 * 25.0);
    // Without load the current dies out and the back-EMF meets the supply (measured 3e-16 relative).
    expect(near(o.drive[0].omega_rad_per_s, w0, 1e-12), "no-load speed V / (k_e gear), got " +
                                                         std::to_string(o.drive[0].omega_rad_per_s));
}

void torque_speed_line() {
    // A wheel held at speed w by a huge inertia, the supply saturated: i = (V - k_e gear w) / R, and the
    // torque at the wheel gear k_t i eta (motoring) until the current limit cuts the line off.
    for (double w : {2.0, 8.0, 12.0, 15.0}) {
        her::HerParams p = dc_params();
        p.J1_kgm2 = p.J2_kgm2 = 1e12;
        her::Plant plant = lifted(p, w);
        plant.set_torques(1e3, 1e3);
        for (int k = 0; k < 200; ++k) plant.step(1e-3);
        const her::HerOutputs& o = plant.outputs();
        const double i = std::fmin((48.0 - 0.12 * 25.0 * w) / 0.1, 40.0);
        // The efficiency blend is eta^tanh(P / 10 W): at these shaft powers (> 100 W) tanh = 1 to 1e-8.
        const double T = 25.0 * 0.12 * i * 0.8;
        expect(near(o.drive[0].i_A, i, 1e-9), "torque-speed line: current at w = " + std::to_string(w));
        expect(near(o.drive[0].T_Nm, T, 1e-7), "torque-speed line: torque at w = " + std::to_string(w) + ": " +
                                                   std::to_string(o.drive[0].T_Nm) + " vs " + std::to_string(T));
    }
}

void friction_laws() {
    her::FrictionLaw law;
    law.model = her::FrictionModel::Burckhardt;
    const double lam = her::burckhardt_peak_slip(1.2801, 23.99, 0.52);
    // The peak of dry asphalt's curve: lambda* = ln(c1 c2 / c3) / c2 = 0.170008, mu = 1.170020 (closed form).
    expect(std::fabs(lam - std::log(1.2801 * 23.99 / 0.52) / 23.99) < 1e-15, "Burckhardt peak slip");
    law.burckhardt_peak = her::burckhardt(1.2801, 23.99, 0.52, lam);
    expect(std::fabs(law.burckhardt_peak - 1.1700199) < 1e-6, "Burckhardt peak value");
    // Scaled to peak mu at lambda*: driving, lambda = (r w - V) / (r w), so r w = V / (1 - lambda*).
    const double V = 2.0, vw = V / (1.0 - lam);
    expect(std::fabs(her::friction_coefficient(law, 0.5, vw, V) - 0.5) < 1e-14, "Burckhardt scaled to mu at its peak");
    expect(std::fabs(her::friction_coefficient(law, 0.5, 0.0, V) + 0.5 * her::burckhardt(1.2801, 23.99, 0.52, 1.0) /
                                                                    law.burckhardt_peak) < 1e-14,
           "Burckhardt: a locked wheel (lambda = -1) brakes with the curve's value at 1");
    her::FrictionLaw jh;
    jh.model = her::FrictionModel::Janosi;
    jh.slip_K = 0.1;
    expect(std::fabs(her::friction_coefficient(jh, 0.5, 1.25, 1.0) - 0.5 * (1.0 - std::exp(-2.0))) < 1e-15,
           "Janosi-Hanamoto at lambda = 0.2, K = 0.1");
    expect(her::slip_ratio(0.0, 0.0, 0.1) == 0.0 && her::slip_ratio(0.05, 0.0, 0.1) == 0.5,
           "slip ratio finite at rest (eps floor)");
    her::FrictionLaw c;
    c.mu_k_ratio = 0.8;
    expect(std::fabs(her::friction_coefficient(c, 0.5, 10.0, 1.0) - 0.4) < 1e-15, "Coulomb: mu_k when sliding fast");
    expect(std::fabs(her::friction_coefficient(c, 0.5, 1.0, 1.0)) == 0.0, "Coulomb: no force without slip");
}

void bad_parameters() {
    struct Case { const char* name; void (*set)(her::HerParams&); };
    const Case cases[] = {
        {"wheel.J1", [](her::HerParams& p) { p.J1_kgm2 = 0.0; }},
        {"motor.R", [](her::HerParams& p) { p.motor.R = -1.0; }},
        {"motor.L", [](her::HerParams& p) { p.motor.L = -1e-6; }},
        {"motor.i_max", [](her::HerParams& p) { p.motor.i_max = 0.0; }},
        {"motor.gear", [](her::HerParams& p) { p.motor.gear = 0.0; }},
        {"friction.mu_k", [](her::HerParams& p) { p.wheel_model = "inertial"; p.mu_k = 0.6; }},
        {"wheel.model", [](her::HerParams& p) { p.wheel_model = "rubber"; }},
        {"motor.model", [](her::HerParams& p) { p.motor_model = "stepper"; }},
        {"friction.model", [](her::HerParams& p) { p.friction_model = "magic"; }},
    };
    for (const Case& c : cases) {
        her::HerParams p;
        c.set(p);
        const std::string bad = her::validate(p);
        expect(bad.find(c.name) != std::string::npos, std::string("bad ") + c.name + " named: " + bad);
    }
    her::HerParams ok;
    ok.mu_k = 0.6;  // above mu, but the massless wheel has no kinetic coefficient
    expect(her::validate(ok).empty(), "mu_k > mu is fine for the massless wheel");
}

}  // namespace

int main() {
    spin_up_is_T_over_J();
    locked_rotor_draws_V_over_R();
    no_load_speed_is_V_over_ke_gear();
    torque_speed_line();
    friction_laws();
    bad_parameters();
    if (her::test::failures) std::printf("%d failure(s)\n", her::test::failures);
    return her::test::failures ? 1 : 0;
}
