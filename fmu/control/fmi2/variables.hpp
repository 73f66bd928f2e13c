// HERControl.fmu's value-reference table: the glue (fmi2_control.cpp) and modelDescription.xml
// (gen_control_description.cpp) both read it, so they cannot disagree. The value reference is the row number.
//
// Parameters: the RobotModel fields (her::control::Model) by name, tie_break and law. Inputs: the union of
// DRTC's and TVC's measurements (HER.fmu output names, types, units and descriptions) and Vd. Outputs: T1, T2
// and ctrl.<name> for every DRTC diagnostic (TVC's are a subset; the others are nan under law = "tvc").
#pragma once

#include <cstddef>
#include <cstdint>

#include "her_control.hpp"

namespace her::control::fmi {

inline constexpr const char* kGuid = "{5b0e7c2a-91d4-4f3b-b6a8-2e7d1c9f4a06}";
inline constexpr const char* kModelName = "HERControl";
inline constexpr const char* kModelDescription =
    "HER control laws DRTC and TVC in C++ (law parameter), direct feedthrough from the plant's outputs to the "
    "torques (FMI 2.0 Co-Simulation)";

enum class Type { Real, Boolean, String };
enum class Causality { parameter, input, output };

struct Var {
    std::uint32_t vr;
    const char* name;
    Type type;
    Causality causality;
    const char* variability;
    const char* unit;   ///< "" for none
    const char* start;  ///< parameters and inputs; "" for outputs
    const char* description;
};

// Value references of the groups.
inline constexpr std::uint32_t kFirstParameter = 0;   // 15 Real Model fields, in Model's order
inline constexpr std::uint32_t kTieBreakVr = 15;
inline constexpr std::uint32_t kLawVr = 16;
inline constexpr std::uint32_t kFirstInput = 17;
inline constexpr std::uint32_t kVdVr = 28;
inline constexpr std::uint32_t kT1Vr = 29;
inline constexpr std::uint32_t kT2Vr = 30;
inline constexpr std::uint32_t kFirstDiagnostic = 31;  // kNumDiagnostics rows, in kDiagnosticNames order

// clang-format off
inline constexpr Var kVariables[] = {
    { 0, "m",     Type::Real, Causality::parameter, "fixed", "kg",    "120",   "chassis mass the controller designs with"},
    { 1, "I",     Type::Real, Causality::parameter, "fixed", "kg.m2", "15.22", "chassis pitch inertia (not used by the laws)"},
    { 2, "r",     Type::Real, Causality::parameter, "fixed", "m",     "0.3",   "wheel radius, T_i = r F_i"},
    { 3, "L1",    Type::Real, Causality::parameter, "fixed", "m",     "0.7",   "CM -> rear wheel centre along the chassis (not used by the laws)"},
    { 4, "L2",    Type::Real, Causality::parameter, "fixed", "m",     "0.7",   "CM -> front wheel centre along the chassis (not used by the laws)"},
    { 5, "h1",    Type::Real, Causality::parameter, "fixed", "m",     "0.425", "unloaded CM -> rear wheel centre normal to the chassis"},
    { 6, "h2",    Type::Real, Causality::parameter, "fixed", "m",     "0.425", "unloaded CM -> front wheel centre normal to the chassis"},
    { 7, "K",     Type::Real, Causality::parameter, "fixed", "N/m",   "1e5",   "suspension stiffness"},
    { 8, "c",     Type::Real, Causality::parameter, "fixed", "N.s/m", "4800",  "suspension damping"},
    { 9, "Fsat1", Type::Real, Causality::parameter, "fixed", "N",     "320",   "rear motor saturation as traction force"},
    {10, "Fsat2", Type::Real, Causality::parameter, "fixed", "N",     "320",   "front motor saturation as traction force"},
    {11, "g",     Type::Real, Causality::parameter, "fixed", "m/s2",  "9.8",   "gravity"},
    {12, "mu",    Type::Real, Causality::parameter, "fixed", "1",     "0.5",   "friction coefficient estimate (the law uses mu/sf)"},
    {13, "sf",    Type::Real, Causality::parameter, "fixed", "1",     "1",     "safety factor: the law uses mu/sf and Fsat_i/sf"},
    {14, "Kp",    Type::Real, Causality::parameter, "fixed", "1/s",   "2.45",  "speed-loop proportional gain"},
    {15, "tie_break", Type::String, Causality::parameter, "fixed", "", "utilisation",
         "DRTC: how least-power candidates tied within 1e-6 are resolved: utilisation | paper"},
    {16, "law",   Type::String, Causality::parameter, "fixed", "", "drtc", "control law: drtc | tvc"},
    {17, "V_L",   Type::Real, Causality::input, "continuous", "m/s",   "0", "longitudinal speed along the chassis axis"},
    {18, "alpha", Type::Real, Causality::input, "continuous", "rad",   "0", "pitch (nose up > 0)"},
    {19, "omega", Type::Real, Causality::input, "continuous", "rad/s", "0", "pitch rate"},
    {20, "wheel1.xi",      Type::Real,    Causality::input, "continuous", "m",   "0", "suspension deflection of wheel 1, < 0 compression"},
    {21, "wheel1.xi_dot",  Type::Real,    Causality::input, "continuous", "m/s", "0", "suspension deflection rate of wheel 1"},
    {22, "wheel1.gamma",   Type::Real,    Causality::input, "continuous", "rad", "0", "contact angle of wheel 1"},
    {23, "wheel1.contact", Type::Boolean, Causality::input, "discrete",   "",    "false", "wheel 1 touches the terrain"},
    {24, "wheel2.xi",      Type::Real,    Causality::input, "continuous", "m",   "0", "suspension deflection of wheel 2, < 0 compression"},
    {25, "wheel2.xi_dot",  Type::Real,    Causality::input, "continuous", "m/s", "0", "suspension deflection rate of wheel 2"},
    {26, "wheel2.gamma",   Type::Real,    Causality::input, "continuous", "rad", "0", "contact angle of wheel 2"},
    {27, "wheel2.contact", Type::Boolean, Causality::input, "discrete",   "",    "false", "wheel 2 touches the terrain"},
    {28, "Vd",    Type::Real, Causality::input, "continuous", "m/s", "0", "desired longitudinal speed"},
    {29, "T1",    Type::Real, Causality::output, "continuous", "N.m", "", "rear motor torque command"},
    {30, "T2",    Type::Real, Causality::output, "continuous", "N.m", "", "front motor torque command"},
    {31, "ctrl.a_des",   Type::Real, Causality::output, "continuous", "m/s2", "", "desired acceleration Kp (Vd - V_L)"},
    {32, "ctrl.a_pred",  Type::Real, Causality::output, "continuous", "m/s2", "", "DRTC: acceleration (26) predicted at the chosen forces"},
    {33, "ctrl.case",    Type::Real, Causality::output, "continuous", "",     "", "DRTC: 0 segment, 1 vertex, 2 front lost, 3 rear lost, 4 both lost"},
    {34, "ctrl.F1",      Type::Real, Causality::output, "continuous", "N",    "", "rear traction command"},
    {35, "ctrl.F2",      Type::Real, Causality::output, "continuous", "N",    "", "front traction command"},
    {36, "ctrl.lo1",     Type::Real, Causality::output, "continuous", "N",    "", "DRTC: lower bound of the rear traction interval"},
    {37, "ctrl.hi1",     Type::Real, Causality::output, "continuous", "N",    "", "DRTC: upper bound of the rear traction interval"},
    {38, "ctrl.lo2",     Type::Real, Causality::output, "continuous", "N",    "", "DRTC: lower bound of the front traction interval"},
    {39, "ctrl.hi2",     Type::Real, Causality::output, "continuous", "N",    "", "DRTC: upper bound of the front traction interval"},
    {40, "ctrl.N1_pred", Type::Real, Causality::output, "continuous", "N",    "", "DRTC: rear normal force (7) predicted at the chosen forces"},
    {41, "ctrl.N2_pred", Type::Real, Causality::output, "continuous", "N",    "", "DRTC: front normal force (7) predicted at the chosen forces"},
    {42, "ctrl.ratio1",  Type::Real, Causality::output, "continuous", "1",    "", "DRTC: rear friction ratio abs(F1)/N1_pred"},
    {43, "ctrl.ratio2",  Type::Real, Causality::output, "continuous", "1",    "", "DRTC: front friction ratio abs(F2)/N2_pred"},
    {44, "ctrl.Fs1",     Type::Real, Causality::output, "continuous", "N",    "", "DRTC: rear suspension force"},
    {45, "ctrl.Fs2",     Type::Real, Causality::output, "continuous", "N",    "", "DRTC: front suspension force"},
    {46, "ctrl.P_pred",  Type::Real, Causality::output, "continuous", "W",    "", "DRTC: power lambda1 abs(F1) + lambda2 abs(F2) at the chosen forces"},
    {47, "ctrl.P_min",   Type::Real, Causality::output, "continuous", "W",    "", "DRTC: least power over the segment Gamma"},
    {48, "ctrl.sensor_fault", Type::Real, Causality::output, "continuous", "", "", "1 when an input was not finite (zero torque), else 0"},
};
// clang-format on

inline constexpr std::size_t kNumVariables = sizeof(kVariables) / sizeof(kVariables[0]);

constexpr bool table_is_consistent() {
    for (std::size_t i = 0; i < kNumVariables; ++i)
        if (kVariables[i].vr != i) return false;
    if (kNumVariables != kFirstDiagnostic + kNumDiagnostics) return false;
    return kVariables[kTieBreakVr].type == Type::String && kVariables[kLawVr].type == Type::String &&
           kVariables[kVdVr].causality == Causality::input && kVariables[kT1Vr].causality == Causality::output;
}
static_assert(table_is_consistent(), "HERControl variables: vr = row number, diagnostics last");

}  // namespace her::control::fmi
