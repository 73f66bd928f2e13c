// The plant alone through the FMI 2.0 API, with a fixed torque profile: a trajectory to compare between
// builds (make cross-test runs the x86-64 binary and the aarch64 one under qemu, then diffs the CSVs).
//
//   plant_trajectory OUT.csv [T_END_S]
//
// Terrain: the `sine` scenario's (y = 0.35 sin(2 pi x / 3)); h = 1 ms; T1 = T2 = 40 + 30 sin(pi t) N.m.
// Writes time and every Real and Boolean output per step with 17 significant digits (exact doubles).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string_view>
#include <vector>

#include "fmi2/fmi2Functions.h"
#include "variables.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

fmi2ValueReference vr_of(const char* name) {
    for (const auto& v : her::fmi::kVariables)
        if (std::string_view(v.name) == name) return v.vr;
    std::fprintf(stderr, "plant_trajectory: no variable %s\n", name);
    std::exit(2);
}

void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status status, fmi2String category, fmi2String message, ...) {
    if (status >= fmi2Warning) std::fprintf(stderr, "plant_trajectory: FMU %s: %s\n", category, message);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2 || argc > 3) {
        std::fprintf(stderr, "usage: plant_trajectory OUT.csv [T_END_S]\n");
        return 2;
    }
    const double t_end = argc == 3 ? std::atof(argv[2]) : 4.0, h = 1e-3;
    if (!(t_end > 0.0)) {
        std::fprintf(stderr, "plant_trajectory: T_END_S must be > 0\n");
        return 2;
    }
    std::FILE* out = std::fopen(argv[1], "w");
    if (!out) {
        std::fprintf(stderr, "plant_trajectory: cannot write %s\n", argv[1]);
        return 2;
    }
    const fmi2CallbackFunctions cb{logger, nullptr, nullptr, nullptr, nullptr};
    fmi2Component c = fmi2Instantiate("trajectory", fmi2CoSimulation, her::fmi::kGuid, nullptr, &cb, fmi2False, fmi2False);
    const fmi2ValueReference kind = vr_of("terrain.kind"), par[2] = {vr_of("terrain.amplitude"), vr_of("terrain.wavelength")};
    const fmi2Integer sine = 2;
    const fmi2Real sine_par[2] = {0.35, 3.0};
    if (!c || fmi2SetInteger(c, &kind, 1, &sine) != fmi2OK || fmi2SetReal(c, par, 2, sine_par) != fmi2OK ||
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        std::fprintf(stderr, "plant_trajectory: initialisation failed\n");
        return 2;
    }
    std::vector<fmi2ValueReference> reals, bools;
    std::fprintf(out, "time");
    for (const auto& v : her::fmi::kVariables) {
        if (v.causality != her::fmi::Causality::output) continue;
        if (v.type == her::fmi::VarType::Real) reals.push_back(v.vr);
        else if (v.type == her::fmi::VarType::Boolean) bools.push_back(v.vr);
    }
    for (auto vr : reals) std::fprintf(out, ",%s", her::fmi::kVariables[vr].name);
    for (auto vr : bools) std::fprintf(out, ",%s", her::fmi::kVariables[vr].name);
    std::fprintf(out, "\n");
    std::vector<fmi2Real> rv(reals.size());
    std::vector<fmi2Boolean> bv(bools.size());
    const fmi2ValueReference torque[2] = {vr_of("T1"), vr_of("T2")};
    const long n = std::lround(t_end / h);
    int rc = 0;
    for (long k = 0; k <= n; ++k) {
        const double t = k * h, T = 40.0 + 30.0 * std::sin(kPi * t), Ts[2] = {T, T};
        fmi2SetReal(c, torque, 2, Ts);
        fmi2GetReal(c, reals.data(), reals.size(), rv.data());
        fmi2GetBoolean(c, bools.data(), bools.size(), bv.data());
        std::fprintf(out, "%.17g", t);
        for (double v : rv) std::fprintf(out, ",%.17g", v);
        for (int b : bv) std::fprintf(out, ",%d", b ? 1 : 0);
        std::fprintf(out, "\n");
        if (k == n) break;
        const fmi2Status s = fmi2DoStep(c, t, h, fmi2True);
        if (s != fmi2OK) {
            std::fprintf(stderr, "plant_trajectory: fmi2DoStep returned %d at t = %g s\n", static_cast<int>(s), t);
            rc = s == fmi2Discard ? 0 : 2;
            break;
        }
    }
    fmi2FreeInstance(c);
    std::fclose(out);
    return rc;
}
