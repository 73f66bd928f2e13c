// The FMU's one value-reference table (docs/signals.md): every variable with its FMI attributes and the
// plant field it maps to. The FMI glue's get/set switch (instance.cpp) and modelDescription.xml
// (tools/gen_model_description.cpp) are both expanded from HER_VARIABLES, so they cannot disagree.
//
// Rules of the table:
// - the value reference is the row number (0-based); the ModelVariables index is vr + 1;
// - rows were grouped parameters, calculated parameters, inputs, outputs, then the Model Exchange derivatives
//   as locals; rows added since (the extended plant's parameters and outputs, docs/model.md) are appended at
//   the end, whatever their causality, so that every existing value reference stays what it was;
// - the continuous states of Model Exchange are the outputs x, y, alpha, vx, vy, omega (Plant's HerState::q);
//   their derivative rows are the locals der(...) bound with HER_DER(i); HER_STATES below pairs them;
// - `start` is the XML start value as text ("" = none); for parameters and inputs the generator checks that
//   it equals the default of the mapped HerParams / TerrainSpec field, so the table and the physics agree;
// - `bind` is an lvalue expression in terms of a `Bindings b` (below): HER_PAR(field) a HerParams field,
//   HER_TER(field) a TerrainSpec field, HER_IN(i) the torque input i, HER_CALC() the holding force,
//   HER_OUT(field) a HerOutputs field (read-only), HER_DER(i) the state derivative dq_i/dt, HER_EVT(i) event
//   indicator i (Plant::event_indicators). Its C++ type must match the FMI type (checked at compile
//   time; TerrainKind counts as Integer).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>

#include "plant/plant.hpp"
#include "plant/terrain.hpp"

namespace her::fmi {

/// GUID of the model description; fmi2Instantiate refuses any other. Change it when the table changes.
inline constexpr const char* kGuid = "{2f6c9a1d-84e3-4b07-9d5a-e1c73b0a6f42}";
/// FMI 3.0 instantiationToken: fmi3Instantiate* refuses any other. Change it with the GUID.
inline constexpr const char* kInstantiationToken = "{c91e4d7a-2b58-4f03-a6d1-7e5b9c2f8a10}";
inline constexpr const char* kModelName = "HER";
inline constexpr const char* kModelDescription =
    "HER: planar chassis on two suspended, driven wheels (massless by default; inertial wheels and DC drives as options) over a 2D terrain (FMI 2.0 Model Exchange and Co-Simulation)";
inline constexpr const char* kModelDescription3 =
    "HER: planar chassis on two suspended, driven wheels (massless by default; inertial wheels and DC drives as options) over a 2D terrain (FMI 3.0 Model Exchange and Co-Simulation)";

// clang-format off
//                vr  name                     type     causality            variability  initial     unit     start    description                                                        bind
#define HER_VARIABLES(X) \
    X( 0, "m",                     Real,    parameter,           fixed,      exact,      "kg",    "120",   "chassis mass",                                                    HER_PAR(mass_kg)) \
    X( 1, "I",                     Real,    parameter,           fixed,      exact,      "kg.m2", "15.22", "chassis pitch inertia about the CM",                              HER_PAR(inertia_kgm2)) \
    X( 2, "r",                     Real,    parameter,           fixed,      exact,      "m",     "0.3",   "wheel radius",                                                    HER_PAR(wheel_radius_m)) \
    X( 3, "L1",                    Real,    parameter,           fixed,      exact,      "m",     "0.7",   "CM -> rear wheel centre along the chassis",                       HER_PAR(L1_m)) \
    X( 4, "L2",                    Real,    parameter,           fixed,      exact,      "m",     "0.7",   "CM -> front wheel centre along the chassis",                      HER_PAR(L2_m)) \
    X( 5, "h1",                    Real,    parameter,           fixed,      exact,      "m",     "0.425", "unloaded CM -> rear wheel centre normal to the chassis",          HER_PAR(h1_m)) \
    X( 6, "h2",                    Real,    parameter,           fixed,      exact,      "m",     "0.425", "unloaded CM -> front wheel centre normal to the chassis",         HER_PAR(h2_m)) \
    X( 7, "K",                     Real,    parameter,           fixed,      exact,      "N/m",   "1e5",   "suspension stiffness",                                            HER_PAR(stiffness_N_per_m)) \
    X( 8, "c",                     Real,    parameter,           fixed,      exact,      "N.s/m", "4800",  "suspension damping",                                              HER_PAR(damping_Ns_per_m)) \
    X( 9, "Fsat1",                 Real,    parameter,           fixed,      exact,      "N",     "320",   "rear motor saturation as traction force (torque limit Fsat1*r)",  HER_PAR(Fsat1_N)) \
    X(10, "Fsat2",                 Real,    parameter,           fixed,      exact,      "N",     "320",   "front motor saturation as traction force (torque limit Fsat2*r)", HER_PAR(Fsat2_N)) \
    X(11, "mu",                    Real,    parameter,           fixed,      exact,      "1",     "0.5",   "true wheel-terrain friction coefficient",                         HER_PAR(mu)) \
    X(12, "g",                     Real,    parameter,           fixed,      exact,      "m/s2",  "9.8",   "gravity",                                                         HER_PAR(gravity_m_per_s2)) \
    X(13, "x0",                    Real,    parameter,           fixed,      exact,      "m",     "0",     "initial CM abscissa (at rest, static equilibrium, equal holding forces)", HER_PAR(x0_m)) \
    X(14, "motor_reaction_torque", Boolean, parameter,           fixed,      exact,      "",      "false", "add r*F_i to the chassis moment (lever h + r)",                   HER_PAR(motor_reaction_torque)) \
    X(15, "ideal_grip",            Boolean, parameter,           fixed,      exact,      "",      "false", "wheels transmit the saturated command, no friction limit",        HER_PAR(ideal_grip)) \
    X(16, "solver.max_step",       Real,    parameter,           fixed,      exact,      "s",     "0.001", "largest RK4 sub-step",                                            HER_PAR(max_substep_s)) \
    X(17, "terrain.kind",          Integer, parameter,           fixed,      exact,      "",      "1",     "terrain kind: 1 slope, 2 sine, 3 table",                          HER_TER(kind)) \
    X(18, "terrain.slope",         Real,    parameter,           fixed,      exact,      "1",     "0",     "linear part dy/dx of the terrain",                                HER_TER(slope)) \
    X(19, "terrain.amplitude",     Real,    parameter,           fixed,      exact,      "m",     "0",     "sine amplitude",                                                  HER_TER(amplitude_m)) \
    X(20, "terrain.wavelength",    Real,    parameter,           fixed,      exact,      "m",     "1",     "sine wavelength",                                                 HER_TER(wavelength_m)) \
    X(21, "terrain.phase",         Real,    parameter,           fixed,      exact,      "rad",   "0",     "sine phase",                                                      HER_TER(phase_rad)) \
    X(22, "terrain.x_min",         Real,    parameter,           fixed,      exact,      "m",     "-20",   "start of the sampled range of slope/sine",                        HER_TER(x_min_m)) \
    X(23, "terrain.x_max",         Real,    parameter,           fixed,      exact,      "m",     "200",   "end of the sampled range of slope/sine",                          HER_TER(x_max_m)) \
    X(24, "terrain.dx",            Real,    parameter,           fixed,      exact,      "m",     "0.005", "grid spacing of slope/sine",                                      HER_TER(dx_m)) \
    X(25, "terrain.file",          String,  parameter,           fixed,      exact,      "",      "",      "CSV x,y at constant spacing; relative to the FMU resources folder unless absolute", HER_TER(file)) \
    X(26, "F_hold",                Real,    calculatedParameter, fixed,      calculated, "N",     "",      "equal traction force per wheel that holds the robot at rest at x0", HER_CALC()) \
    X(27, "T1",                    Real,    input,               continuous, none,       "N.m",   "0",     "rear motor torque",                                               HER_IN(0)) \
    X(28, "T2",                    Real,    input,               continuous, none,       "N.m",   "0",     "front motor torque",                                              HER_IN(1)) \
    X(29, "x",                     Real,    output,              continuous, calculated, "m",     "",      "CM abscissa",                                                     HER_OUT(xc_m)) \
    X(30, "y",                     Real,    output,              continuous, calculated, "m",     "",      "CM height",                                                       HER_OUT(yc_m)) \
    X(31, "alpha",                 Real,    output,              continuous, calculated, "rad",   "",      "pitch (nose up > 0)",                                             HER_OUT(alpha_rad)) \
    X(32, "vx",                    Real,    output,              continuous, calculated, "m/s",   "",      "CM horizontal velocity",                                          HER_OUT(vxc_m_per_s)) \
    X(33, "vy",                    Real,    output,              continuous, calculated, "m/s",   "",      "CM vertical velocity",                                            HER_OUT(vyc_m_per_s)) \
    X(34, "omega",                 Real,    output,              continuous, calculated, "rad/s", "",      "pitch rate",                                                      HER_OUT(omega_rad_per_s)) \
    X(35, "V_L",                   Real,    output,              continuous, calculated, "m/s",   "",      "longitudinal speed along the chassis axis",                       HER_OUT(V_L_m_per_s)) \
    X(36, "a_L",                   Real,    output,              continuous, calculated, "m/s2",  "",      "longitudinal acceleration along the chassis axis",                HER_OUT(a_L_m_per_s2)) \
    HER_WHEEL_VARIABLES(X, 37, 1, 0) \
    HER_WHEEL_VARIABLES(X, 49, 2, 1) \
    X(61, "power",                 Real,    output,              continuous, calculated, "W",     "",      "transmitted power sum abs(F_i V_i)",                              HER_OUT(power_W)) \
    X(62, "power_cmd",             Real,    output,              continuous, calculated, "W",     "",      "commanded power sum abs(F_cmd,i V_i)",                            HER_OUT(power_cmd_W)) \
    X(63, "energy",                Real,    output,              continuous, calculated, "J",     "",      "integral of power",                                               HER_OUT(energy_J)) \
    X(64, "energy_damper",         Real,    output,              continuous, calculated, "J",     "",      "damper dissipation, integral of sum c xi_dot_i^2",                HER_OUT(damper_J)) \
    X(65, "energy_mech",           Real,    output,              continuous, calculated, "J",     "",      "1/2 m v^2 + 1/2 I omega^2 + m g y + sum 1/2 K xi_i^2",            HER_OUT(mech_energy_J)) \
    X(66, "flipped",               Boolean, output,              discrete,   calculated, "",      "",      "abs(alpha) > 90 deg",                                             HER_OUT(flipped)) \
    X(67, "end_of_terrain",        Boolean, output,              discrete,   calculated, "",      "",      "a wheel reached the end of the terrain",                          HER_OUT(end_of_terrain)) \
    X(68, "der(x)",                Real,    local,               continuous, calculated, "m/s",   "",      "state derivative dx/dt (Model Exchange)",                         HER_DER(0)) \
    X(69, "der(y)",                Real,    local,               continuous, calculated, "m/s",   "",      "state derivative dy/dt (Model Exchange)",                         HER_DER(1)) \
    X(70, "der(alpha)",            Real,    local,               continuous, calculated, "rad/s", "",      "state derivative dalpha/dt (Model Exchange)",                     HER_DER(2)) \
    X(71, "der(vx)",               Real,    local,               continuous, calculated, "m/s2",  "",      "state derivative dvx/dt (Model Exchange)",                        HER_DER(3)) \
    X(72, "der(vy)",               Real,    local,               continuous, calculated, "m/s2",  "",      "state derivative dvy/dt (Model Exchange)",                        HER_DER(4)) \
    X(73, "der(omega)",            Real,    local,               continuous, calculated, "rad/s2", "",     "state derivative domega/dt (Model Exchange)",                     HER_DER(5)) \
    X(74, "wheel.model",           String,  parameter,           fixed,      exact,      "",      "massless", "wheel model: massless (the paper's) or inertial (spin state, slip friction law)", HER_PAR(wheel_model)) \
    X(75, "wheel.J1",              Real,    parameter,           fixed,      exact,      "kg.m2", "0.35",  "rear wheel spin inertia incl. the rotor reflected through the gear (inertial wheel)", HER_PAR(J1_kgm2)) \
    X(76, "wheel.J2",              Real,    parameter,           fixed,      exact,      "kg.m2", "0.35",  "front wheel spin inertia incl. the rotor reflected through the gear (inertial wheel)", HER_PAR(J2_kgm2)) \
    X(77, "friction.model",        String,  parameter,           fixed,      exact,      "",      "coulomb", "friction law of the inertial wheel: coulomb (regularised, Stribeck), burckhardt or janosi", HER_PAR(friction_model)) \
    X(78, "friction.mu_k",         Real,    parameter,           fixed,      exact,      "1",     "0.5",   "kinetic friction coefficient of the coulomb law (<= mu, the static one)", HER_PAR(mu_k)) \
    X(79, "friction.v_window",     Real,    parameter,           fixed,      exact,      "m/s",   "0.01",  "regularisation window of the coulomb law: F = mu N tanh(v_slip / v_window)", HER_PAR(v_window_m_per_s)) \
    X(80, "friction.v_stribeck",   Real,    parameter,           fixed,      exact,      "m/s",   "0.1",   "Stribeck velocity of the coulomb law's drop from mu to mu_k", HER_PAR(v_stribeck_m_per_s)) \
    X(81, "friction.c1",           Real,    parameter,           fixed,      exact,      "1",     "1.2801", "Burckhardt c1 of c1 (1 - exp(-c2 lambda)) - c3 lambda (shape, scaled to peak mu)", HER_PAR(burckhardt_c1)) \
    X(82, "friction.c2",           Real,    parameter,           fixed,      exact,      "1",     "23.99", "Burckhardt c2", HER_PAR(burckhardt_c2)) \
    X(83, "friction.c3",           Real,    parameter,           fixed,      exact,      "1",     "0.52",  "Burckhardt c3", HER_PAR(burckhardt_c3)) \
    X(84, "friction.janosi_K",     Real,    parameter,           fixed,      exact,      "1",     "0.1",   "Janosi-Hanamoto slip modulus: mu (1 - exp(-lambda / K))", HER_PAR(janosi_K)) \
    X(85, "friction.slip_eps",     Real,    parameter,           fixed,      exact,      "m/s",   "0.1",   "speed floor of the slip ratio (r w - V) / max(|r w|, |V|, eps)", HER_PAR(slip_eps_m_per_s)) \
    X(86, "motor.model",           String,  parameter,           fixed,      exact,      "",      "ideal", "motor model: ideal (torque source limited to Fsat r) or dc (DC drive, motor.*)", HER_PAR(motor_model)) \
    X(87, "motor.R",               Real,    parameter,           fixed,      exact,      "Ohm",   "0.1",   "armature resistance (dc)", HER_PAR(motor.R)) \
    X(88, "motor.L",               Real,    parameter,           fixed,      exact,      "H",     "5e-05", "armature inductance (dc; 0: the current follows at once)", HER_PAR(motor.L)) \
    X(89, "motor.k_t",             Real,    parameter,           fixed,      exact,      "N.m/A", "0.12",  "torque constant = back-EMF constant (dc)", HER_PAR(motor.k_t)) \
    X(90, "motor.gear",            Real,    parameter,           fixed,      exact,      "1",     "25",    "gear ratio motor : wheel (dc)", HER_PAR(motor.gear)) \
    X(91, "motor.efficiency",      Real,    parameter,           fixed,      exact,      "1",     "0.8",   "gear efficiency, motoring (back-driven: torque / efficiency) (dc)", HER_PAR(motor.efficiency)) \
    X(92, "motor.V_supply",        Real,    parameter,           fixed,      exact,      "V",     "48",    "supply voltage of the driver (dc)", HER_PAR(motor.V_supply)) \
    X(93, "motor.i_max",           Real,    parameter,           fixed,      exact,      "A",     "40",    "current limit of the driver (dc)", HER_PAR(motor.i_max)) \
    X(94, "motor.bandwidth",       Real,    parameter,           fixed,      exact,      "rad/s", "2000",  "current-loop bandwidth of the driver (dc)", HER_PAR(motor.bandwidth)) \
    HER_DRIVE_VARIABLES(X, 95, 1, 0) \
    HER_DRIVE_VARIABLES(X, 104, 2, 1) \
    X(113, "power_shaft",          Real,    output,              continuous, calculated, "W",     "",      "shaft power sum abs(T_i w_i) (the paper's P; massless: sum abs(F_i V_i))", HER_OUT(power_shaft_W)) \
    X(114, "power_el",             Real,    output,              continuous, calculated, "W",     "",      "electrical power sum V_i i_i (ideal motor: sum T_i w_i)", HER_OUT(power_el_W)) \
    X(115, "power_joule",          Real,    output,              continuous, calculated, "W",     "",      "Joule loss sum R i_i^2 (dc)", HER_OUT(power_joule_W)) \
    X(116, "energy_shaft",         Real,    output,              continuous, calculated, "J",     "",      "integral of power_shaft (the paper's E; massless: equals energy)", HER_OUT(shaft_J)) \
    X(117, "energy_el",            Real,    output,              continuous, calculated, "J",     "",      "integral of power_el (extended models; 0 for the paper's)", HER_OUT(electric_J)) \
    X(118, "energy_joule",         Real,    output,              continuous, calculated, "J",     "",      "integral of power_joule (dc)", HER_OUT(joule_J)) \
    X(119, "energy_friction",      Real,    output,              continuous, calculated, "J",     "",      "slip dissipation, integral of sum F_i (r w_i - V_i) (extended models)", HER_OUT(friction_J)) \
    X(120, "energy_gear",          Real,    output,              continuous, calculated, "J",     "",      "gear losses, integral (dc)", HER_OUT(gear_J)) \
    X(121, "energy_spin",          Real,    output,              continuous, calculated, "J",     "",      "wheel spin kinetic energy sum 1/2 J_i w_i^2 (inertial wheel)", HER_OUT(spin_energy_J)) \
    X(122, "energy_magnetic",      Real,    output,              continuous, calculated, "J",     "",      "armature magnetic energy sum 1/2 L i_i^2 (dc)", HER_OUT(magnetic_energy_J)) \
    X(123, "solver.locate_events", Boolean, parameter,           fixed,      exact,      "",      "false", "Co-Simulation, the paper's model: sub-step to each switch the event indicators mark", HER_PAR(locate_events)) \
    X(124, "solver.event_indicators", Boolean, parameter,        fixed,      exact,      "",      "true",  "Model Exchange: report the event indicators (false: constant 1, no state events)", HER_PAR(event_indicators)) \
    HER_EVENT_VARIABLES(X, 125, 1, 0) \
    HER_EVENT_VARIABLES(X, 131, 2, 1) \
    X(137, "event.flip",           Real,    local,               continuous, calculated, "rad",   "",      "event indicator: pi/2 - abs(alpha)", HER_EVT(12))

/// Value references of the event indicators (FMI 3.0 ModelStructure <EventIndicator>), in plant order.
inline constexpr std::uint32_t kFirstEventVr = 125;
static_assert(kFirstEventVr + kNumEventIndicators - 1 == 137, "HER_VARIABLES: the event indicator rows");

/// Value reference of the terrain kind (an Integer parameter with the range 1..3 in FMI 3.0).
inline constexpr std::uint32_t kTerrainKindVr = 17;

/// Model Exchange continuous states: X(i, state vr, derivative vr), i the index in HerState::q.
#define HER_STATES(X) \
    X(0, 29, 68) X(1, 30, 69) X(2, 31, 70) X(3, 32, 71) X(4, 33, 72) X(5, 34, 73)

/// The six event indicators of wheel I (Model Exchange, docs/model.md "Events"), W its index in HerOutputs.
#define HER_EVENT_VARIABLES(X, V0, I, W) \
    X(V0 + 0, "event.wheel" #I ".contact",  Real, local, continuous, calculated, "m", "", "event indicator: depth of the fully extended wheel " #I " below the centers curve (> 0: contact)", HER_EVT(6 * W + 0)) \
    X(V0 + 1, "event.wheel" #I ".Fs",       Real, local, continuous, calculated, "N", "", "event indicator: unclamped suspension force of wheel " #I " (-1 without contact)", HER_EVT(6 * W + 1)) \
    X(V0 + 2, "event.wheel" #I ".slip_hi",  Real, local, continuous, calculated, "N", "", "event indicator: friction bound minus command of wheel " #I " (1e9: unbounded)", HER_EVT(6 * W + 2)) \
    X(V0 + 3, "event.wheel" #I ".slip_lo",  Real, local, continuous, calculated, "N", "", "event indicator: command minus lower friction bound of wheel " #I " (1e9: unbounded)", HER_EVT(6 * W + 3)) \
    X(V0 + 4, "event.wheel" #I ".motor_hi", Real, local, continuous, calculated, "N", "", "event indicator: Fsat minus T/r of motor " #I, HER_EVT(6 * W + 4)) \
    X(V0 + 5, "event.wheel" #I ".motor_lo", Real, local, continuous, calculated, "N", "", "event indicator: T/r plus Fsat of motor " #I, HER_EVT(6 * W + 5))

/// The nine drive outputs of wheel I and its motor from value reference V0 on (extended plant, docs/model.md).
#define HER_DRIVE_VARIABLES(X, V0, I, W) \
    X(V0 + 0, "wheel" #I ".omega",      Real, output, continuous, calculated, "rad/s", "", "spin rate of wheel " #I " (massless: the rolling rate V/r)", HER_OUT(drive[W].omega_rad_per_s)) \
    X(V0 + 1, "wheel" #I ".slip_ratio", Real, output, continuous, calculated, "1",     "", "slip ratio of wheel " #I ", (r w - V) / max(|r w|, |V|, eps) (massless: 0)", HER_OUT(drive[W].slip_ratio)) \
    X(V0 + 2, "wheel" #I ".v_slip",     Real, output, continuous, calculated, "m/s",   "", "slip velocity r w - V of wheel " #I " (massless: 0)", HER_OUT(drive[W].v_slip_m_per_s)) \
    X(V0 + 3, "wheel" #I ".T",          Real, output, continuous, calculated, "N.m",   "", "shaft torque at wheel " #I " (massless, ideal motor: r F)", HER_OUT(drive[W].T_Nm)) \
    X(V0 + 4, "wheel" #I ".P_mech",     Real, output, continuous, calculated, "W",     "", "shaft power T w of wheel " #I, HER_OUT(drive[W].P_mech_W)) \
    X(V0 + 5, "motor" #I ".i",          Real, output, continuous, calculated, "A",     "", "armature current of motor " #I " (dc)", HER_OUT(drive[W].i_A)) \
    X(V0 + 6, "motor" #I ".V",          Real, output, continuous, calculated, "V",     "", "terminal voltage of motor " #I " (dc)", HER_OUT(drive[W].V_V)) \
    X(V0 + 7, "motor" #I ".P_el",       Real, output, continuous, calculated, "W",     "", "electrical power V i of motor " #I " (ideal: T w)", HER_OUT(drive[W].P_el_W)) \
    X(V0 + 8, "motor" #I ".P_joule",    Real, output, continuous, calculated, "W",     "", "Joule loss R i^2 of motor " #I " (dc)", HER_OUT(drive[W].P_joule_W))

/// The twelve outputs of wheel I (1 rear, 2 front) from value reference V0 on; W is HerOutputs::wheel's index.
#define HER_WHEEL_VARIABLES(X, V0, I, W) \
    X(V0 +  0, "wheel" #I ".xi",      Real,    output, continuous, calculated, "m",   "", "suspension deflection of wheel " #I ", < 0 compression",       HER_OUT(wheel[W].xi_m)) \
    X(V0 +  1, "wheel" #I ".xi_dot",  Real,    output, continuous, calculated, "m/s", "", "suspension deflection rate of wheel " #I,                      HER_OUT(wheel[W].xi_dot_m_per_s)) \
    X(V0 +  2, "wheel" #I ".Fs",      Real,    output, continuous, calculated, "N",   "", "suspension force of wheel " #I " on the chassis (>= 0)",       HER_OUT(wheel[W].Fs_N)) \
    X(V0 +  3, "wheel" #I ".gamma",   Real,    output, continuous, calculated, "rad", "", "contact angle of wheel " #I,                                   HER_OUT(wheel[W].gamma_rad)) \
    X(V0 +  4, "wheel" #I ".N",       Real,    output, continuous, calculated, "N",   "", "normal force on wheel " #I,                                    HER_OUT(wheel[W].N_N)) \
    X(V0 +  5, "wheel" #I ".F",       Real,    output, continuous, calculated, "N",   "", "transmitted traction force of wheel " #I,                      HER_OUT(wheel[W].F_N)) \
    X(V0 +  6, "wheel" #I ".F_cmd",   Real,    output, continuous, calculated, "N",   "", "commanded traction of wheel " #I " after saturation (T/r clipped to +-Fsat)", HER_OUT(wheel[W].F_cmd_N)) \
    X(V0 +  7, "wheel" #I ".x",       Real,    output, continuous, calculated, "m",   "", "wheel " #I " centre abscissa",                                 HER_OUT(wheel[W].x_m)) \
    X(V0 +  8, "wheel" #I ".y",       Real,    output, continuous, calculated, "m",   "", "wheel " #I " centre height",                                   HER_OUT(wheel[W].y_m)) \
    X(V0 +  9, "wheel" #I ".V",       Real,    output, continuous, calculated, "m/s", "", "wheel " #I " centre speed along the centers curve",            HER_OUT(wheel[W].V_m_per_s)) \
    X(V0 + 10, "wheel" #I ".contact", Boolean, output, discrete,   calculated, "",    "", "wheel " #I " touches the terrain",                             HER_OUT(wheel[W].contact)) \
    X(V0 + 11, "wheel" #I ".slip",    Boolean, output, discrete,   calculated, "",    "", "friction limit of wheel " #I " active",                        HER_OUT(wheel[W].slip))
// clang-format on

enum class VarType { Real, Integer, Boolean, String };
enum class Causality { parameter, calculatedParameter, input, output, local, independent };
enum class Variability { constant, fixed, tunable, discrete, continuous };
enum class Initial { none, exact, approx, calculated };

/// FMI attribute spellings of the table's enums (modelDescription.xml and log messages).
inline const char* str(Causality c) {
    switch (c) {
        case Causality::parameter: return "parameter";
        case Causality::calculatedParameter: return "calculatedParameter";
        case Causality::input: return "input";
        case Causality::output: return "output";
        case Causality::local: return "local";
        case Causality::independent: return "independent";
    }
    return "";
}

inline const char* str(Variability v) {
    switch (v) {
        case Variability::constant: return "constant";
        case Variability::fixed: return "fixed";
        case Variability::tunable: return "tunable";
        case Variability::discrete: return "discrete";
        case Variability::continuous: return "continuous";
    }
    return "";
}

inline const char* str(Initial i) {
    switch (i) {
        case Initial::none: return "";
        case Initial::exact: return "exact";
        case Initial::approx: return "approx";
        case Initial::calculated: return "calculated";
    }
    return "";
}

inline const char* str(VarType t) {
    switch (t) {
        case VarType::Real: return "Real";
        case VarType::Integer: return "Integer";
        case VarType::Boolean: return "Boolean";
        case VarType::String: return "String";
    }
    return "";
}

/// One row of the table, without its binding.
struct VarInfo {
    std::uint32_t vr;
    const char* name;
    VarType type;
    Causality causality;
    Variability variability;
    Initial initial;
    const char* unit;         ///< "" for none
    const char* start;        ///< "" for none (String parameters: the empty string is the start value)
    const char* description;
};

#define HER_VAR_INFO(vr_, name_, type_, caus_, var_, init_, unit_, start_, desc_, bind_) \
    VarInfo{vr_, name_, VarType::type_, Causality::caus_, Variability::var_, Initial::init_, unit_, start_, desc_},
inline constexpr VarInfo kVariables[] = {HER_VARIABLES(HER_VAR_INFO)};
#undef HER_VAR_INFO

inline constexpr std::size_t kNumVariables = sizeof(kVariables) / sizeof(kVariables[0]);

/// FMI 3.0 requires the independent variable: `time`, value reference kNumVariables, outside the table (the
/// FMI 2.0 model description leaves it implicit). Readable with fmi3GetFloat64, never settable.
inline constexpr std::uint32_t kTimeVr = static_cast<std::uint32_t>(kNumVariables);
inline constexpr VarInfo kTimeVariable{kTimeVr, "time", VarType::Real, Causality::independent,
                                       Variability::continuous, Initial::none, "s", "", "simulation time"};

/// Number of Model Exchange continuous states (HerState::q).
inline constexpr std::size_t kNumStates = 6;
#define HER_STATE_VR(i_, s_, d_) std::uint32_t{s_},
#define HER_DERIVATIVE_VR(i_, s_, d_) std::uint32_t{d_},
/// Value references of the states and of their derivatives, in HerState::q order.
inline constexpr std::uint32_t kStateVr[kNumStates] = {HER_STATES(HER_STATE_VR)};
inline constexpr std::uint32_t kDerivativeVr[kNumStates] = {HER_STATES(HER_DERIVATIVE_VR)};
#undef HER_STATE_VR
#undef HER_DERIVATIVE_VR

/// State index i (0..5) of value reference vr, or -1 when vr is not a state.
constexpr int state_index(std::uint32_t vr) {
    for (std::size_t i = 0; i < kNumStates; ++i)
        if (kStateVr[i] == vr) return static_cast<int>(i);
    return -1;
}
/// State index i whose derivative has value reference vr, or -1.
constexpr int derivative_index(std::uint32_t vr) {
    for (std::size_t i = 0; i < kNumStates; ++i)
        if (kDerivativeVr[i] == vr) return static_cast<int>(i);
    return -1;
}

/// Every derivative row is named der(<state>), is a continuous Real local, and its state a continuous Real output.
constexpr bool states_are_consistent() {
    for (std::size_t i = 0; i < kNumStates; ++i) {
        const VarInfo& s = kVariables[kStateVr[i]];
        const VarInfo& d = kVariables[kDerivativeVr[i]];
        if (s.type != VarType::Real || s.causality != Causality::output || s.variability != Variability::continuous)
            return false;
        if (d.type != VarType::Real || d.causality != Causality::local || d.variability != Variability::continuous)
            return false;
        const char* n = d.name;
        const char* prefix = "der(";
        while (*prefix)
            if (*n++ != *prefix++) return false;
        const char* m = s.name;
        while (*m && *m == *n) ++m, ++n;
        if (*m != '\0' || n[0] != ')' || n[1] != '\0') return false;
    }
    return true;
}
static_assert(states_are_consistent(), "HER_STATES: each derivative row must be der(<state>) of a continuous output");

constexpr bool value_references_are_row_numbers() {
    for (std::size_t i = 0; i < kNumVariables; ++i)
        if (kVariables[i].vr != i) return false;
    return true;
}
static_assert(value_references_are_row_numbers(), "HER_VARIABLES: the value reference must equal the row number");

/// What a table row binds to: the instance's parameter and input copies and the plant's results.
struct Bindings {
    HerParams* params;
    TerrainSpec* terrain;
    double* torque;            ///< [2]: T1, T2
    const HerOutputs* out;
    const double* F_hold;
    const double* der = kNoDerivatives;  ///< [6]: dq/dt, bound by HER_DER(i) (zeros unless the reader computed it)
    static constexpr double kNoDerivatives[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    const double* events = kNoEvents;  ///< [13]: event indicators, bound by HER_EVT(i) (zeros unless computed)
    static constexpr double kNoEvents[kNumEventIndicators] = {};
};

#define HER_PAR(field) (b.params->field)
#define HER_TER(field) (b.terrain->field)
#define HER_IN(i) (b.torque[i])
#define HER_CALC() (*b.F_hold)
#define HER_OUT(field) (std::as_const(b.out->field))
#define HER_DER(i) (std::as_const(b.der[i]))
#define HER_EVT(i) (std::as_const(b.events[i]))

/// The C++ type a binding of FMI type T may have.
template <VarType T, class C> inline constexpr bool kBindsAs = false;
template <> inline constexpr bool kBindsAs<VarType::Real, double> = true;
template <> inline constexpr bool kBindsAs<VarType::Integer, int> = true;
template <> inline constexpr bool kBindsAs<VarType::Integer, TerrainKind> = true;
template <> inline constexpr bool kBindsAs<VarType::Boolean, bool> = true;
template <> inline constexpr bool kBindsAs<VarType::String, std::string> = true;

/// Compile-time check of every binding's type against its row's FMI type (never called).
inline void check_binding_types(Bindings& b) {
#define HER_CHECK(vr_, name_, type_, caus_, var_, init_, unit_, start_, desc_, bind_) \
    static_assert(kBindsAs<VarType::type_, std::decay_t<decltype(bind_)>>, "HER_VARIABLES: C++ type of " name_);
    HER_VARIABLES(HER_CHECK)
#undef HER_CHECK
    (void)b;
}

/// Calls f(binding) for value reference vr and returns its result; f(nullptr) when vr is not in the table.
/// The binding is an lvalue: non-const for parameters and inputs, const for calculated parameters and outputs.
template <class F>
decltype(auto) visit_variable(std::uint32_t vr, Bindings& b, F&& f) {
    switch (vr) {
#define HER_CASE(vr_, name_, type_, caus_, var_, init_, unit_, start_, desc_, bind_) \
    case vr_: return f(bind_);
        HER_VARIABLES(HER_CASE)
#undef HER_CASE
        default: return f(nullptr);
    }
}

}  // namespace her::fmi
