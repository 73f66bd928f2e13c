// Native step-cost benchmark of the HER plant: no Python anywhere.
//
// For each terrain kind (slope, sine, table) it drives the plant with a small speed controller written here
// (TVC's law, Vd = 0.3 m/s) and times every 1 ms communication step twice over:
//   physics   her::Plant::step(h) linked from fmu/src/plant (what a HIL target would compile), and the
//             whole exchange of one master step: set_torques + step + outputs();
//   fmi2      fmi2DoStep of the FMU's shipped binary (dlopen of binaries/<platform>/HER.so), and the whole
//             exchange of one master step: fmi2SetReal(T1, T2) + fmi2DoStep + fmi2GetReal(all Real outputs).
// The outputs are computed lazily: a step alone leaves part of the work (the torque part of the evaluation
// at the new state) to the first read after it, so compare exchanges across plant versions, not steps alone.
// When the robot reaches the end of a terrain the start state is restored (outside the timed region).
// Then, physics layer only, the whole exchange of each plant variant (docs/model.md: paper, inertial wheels,
// inertial wheels on DC drives) on each kind, in the same run.
// Prints one JSON object on stdout: per kind and layer, steps, median, p99, p99.9, max and mean in ns; the
// exchange layers add cpu_mean_ns, the thread's CPU time of the whole loop (law and clock reads included)
// over its steps, to set beside the wall-clock mean on a shared host.
//
//   bench_plant --fmu-binary build/.../HER.so --resources fmu/resources [--steps 200000] [--h 0.001]
#include <dlfcn.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "fmi2/fmi2Functions.h"
#include "plant/plant.hpp"
#include "plant/terrain.hpp"
#include "variables.hpp"

namespace {

using Clock = std::chrono::steady_clock;

struct Kind {
    const char* name;
    her::TerrainSpec spec;
};

std::vector<Kind> kinds() {
    her::TerrainSpec slope;
    slope.kind = her::TerrainKind::Slope;
    slope.slope = 0.2;
    her::TerrainSpec sine;
    sine.kind = her::TerrainKind::Sine;
    sine.amplitude_m = 0.35;
    sine.wavelength_m = 3.0;
    her::TerrainSpec table;
    table.kind = her::TerrainKind::Table;
    table.file = "rough_seed6.csv";
    return {{"slope", slope}, {"sine", sine}, {"table", table}};
}

/// TVC's law (MODEL.md (37)-(38)) with the default robot: equal torques for Vd.
double torque_for(double V_L, double alpha) {
    const double m = 120.0, g = 9.8, Kp = 5.0, r = 0.3, vd = 0.3;
    return r * 0.5 * m * (Kp * (vd - V_L) + g * std::sin(alpha));
}

struct Stats {
    std::size_t n = 0;
    double median = 0, p99 = 0, p999 = 0, max = 0, mean = 0;
    double cpu_mean = -1;  ///< thread CPU time of the loop per step, ns (< 0: not measured)
};

/// CPU time of the calling thread, ns.
double thread_cpu_ns() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e9 + static_cast<double>(ts.tv_nsec);
}

Stats stats(std::vector<double>& ns) {
    Stats s;
    s.n = ns.size();
    if (ns.empty()) return s;
    std::sort(ns.begin(), ns.end());
    auto q = [&](double p) { return ns[std::min(ns.size() - 1, static_cast<std::size_t>(p * (ns.size() - 1) + 0.5))]; };
    s.median = q(0.5);
    s.p99 = q(0.99);
    s.p999 = q(0.999);
    s.max = ns.back();
    double sum = 0;
    for (double v : ns) sum += v;
    s.mean = sum / ns.size();
    return s;
}

void print_stats(const char* key, const Stats& s, bool comma) {
    std::printf("      \"%s\": {\"steps\": %zu, \"median_ns\": %.1f, \"p99_ns\": %.1f, \"p999_ns\": %.1f, "
                "\"max_ns\": %.1f, \"mean_ns\": %.1f",
                key, s.n, s.median, s.p99, s.p999, s.max, s.mean);
    if (s.cpu_mean >= 0) std::printf(", \"cpu_mean_ns\": %.1f", s.cpu_mean);
    std::printf("}%s\n", comma ? "," : "");
}

double elapsed_ns(Clock::time_point a, Clock::time_point b) {
    return static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count());
}

// ---- physics layer ---------------------------------------------------------------------------------

struct PhysicsStats {
    Stats step, exchange;
};

PhysicsStats bench_physics(const Kind& k, const std::string& resources, long steps, double h, std::string& err,
                           const her::HerParams& p = her::HerParams{}) {
    her::Plant plant;
    err = plant.initialize(p, k.spec, resources);
    if (!err.empty()) return {};
    const her::HerState start = plant.state();
    std::vector<double> ns_step, ns_exchange;
    ns_step.reserve(steps);
    ns_exchange.reserve(steps);
    double meas[2] = {plant.outputs().V_L_m_per_s, plant.outputs().alpha_rad};
    const double cpu0 = thread_cpu_ns();
    for (long i = 0; i < steps; ++i) {
        const double T = torque_for(meas[0], meas[1]);
        const auto t0 = Clock::now();
        plant.set_torques(T, T);
        const auto t1 = Clock::now();
        const her::StepStatus st = plant.step(h);
        const auto t2 = Clock::now();
        const her::HerOutputs& o = plant.outputs();
        meas[0] = o.V_L_m_per_s;
        meas[1] = o.alpha_rad;
        const auto t3 = Clock::now();
        if (st != her::StepStatus::Ok) {
            plant.set_state(start);
            meas[0] = plant.outputs().V_L_m_per_s;
            meas[1] = plant.outputs().alpha_rad;
            continue;
        }
        ns_step.push_back(elapsed_ns(t1, t2));
        ns_exchange.push_back(elapsed_ns(t0, t3));
    }
    const double cpu = thread_cpu_ns() - cpu0;
    PhysicsStats r{stats(ns_step), stats(ns_exchange)};
    if (r.exchange.n) r.exchange.cpu_mean = cpu / static_cast<double>(r.exchange.n);
    return r;
}

// ---- FMI layer (the shipped binary) ------------------------------------------------------------------

struct Api {
    fmi2InstantiateTYPE* instantiate;
    fmi2FreeInstanceTYPE* free_instance;
    fmi2SetupExperimentTYPE* setup;
    fmi2EnterInitializationModeTYPE* enter_init;
    fmi2ExitInitializationModeTYPE* exit_init;
    fmi2SetRealTYPE* set_real;
    fmi2SetIntegerTYPE* set_integer;
    fmi2SetStringTYPE* set_string;
    fmi2GetRealTYPE* get_real;
    fmi2DoStepTYPE* do_step;
    fmi2GetFMUstateTYPE* get_state;
    fmi2SetFMUstateTYPE* set_state;
};

template <class F>
bool load(void* lib, const char* name, F*& f) {
    f = reinterpret_cast<F*>(dlsym(lib, name));
    if (!f) std::fprintf(stderr, "bench_plant: %s not found in the FMU binary\n", name);
    return f != nullptr;
}

constexpr fmi2ValueReference vr_of(const char* name) {
    for (const auto& v : her::fmi::kVariables)
        if (std::string_view(v.name) == name) return v.vr;
    return 9999;
}

void quiet_logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...) {}

struct FmiStats {
    Stats do_step, exchange;
};

FmiStats bench_fmi(const Api& api, const Kind& k, const std::string& resource_uri, long steps, double h,
                   std::string& err) {
    const fmi2CallbackFunctions cb{quiet_logger, std::calloc, std::free, nullptr, nullptr};
    fmi2Component c = api.instantiate("bench", fmi2CoSimulation, her::fmi::kGuid, resource_uri.c_str(), &cb,
                                      fmi2False, fmi2False);
    if (!c) {
        err = "fmi2Instantiate failed (an FMU built from other sources than this benchmark? its GUID differs)";
        return {};
    }
    const fmi2ValueReference kind_vr = vr_of("terrain.kind");
    const fmi2Integer kind = static_cast<fmi2Integer>(k.spec.kind);
    api.set_integer(c, &kind_vr, 1, &kind);
    auto set1 = [&](const char* n, double v) {
        const fmi2ValueReference vr = vr_of(n);
        api.set_real(c, &vr, 1, &v);
    };
    set1("terrain.slope", k.spec.slope);
    set1("terrain.amplitude", k.spec.amplitude_m);
    set1("terrain.wavelength", k.spec.wavelength_m);
    if (!k.spec.file.empty()) {
        const fmi2ValueReference vr = vr_of("terrain.file");
        const fmi2String f = k.spec.file.c_str();
        api.set_string(c, &vr, 1, &f);
    }
    if (api.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || api.enter_init(c) != fmi2OK ||
        api.exit_init(c) != fmi2OK) {
        err = "initialization failed";
        api.free_instance(c);
        return {};
    }
    std::vector<fmi2ValueReference> outs;
    for (const auto& v : her::fmi::kVariables)
        if (v.causality == her::fmi::Causality::output && v.type == her::fmi::VarType::Real) outs.push_back(v.vr);
    std::vector<double> y(outs.size());
    const fmi2ValueReference vr_T[2] = {vr_of("T1"), vr_of("T2")};
    const fmi2ValueReference vr_in[2] = {vr_of("V_L"), vr_of("alpha")};
    fmi2FMUstate start = nullptr;
    api.get_state(c, &start);
    std::vector<double> ns_step, ns_exchange;
    ns_step.reserve(steps);
    ns_exchange.reserve(steps);
    double t = 0.0, meas[2] = {0.0, 0.0};
    api.get_real(c, vr_in, 2, meas);
    const double cpu0 = thread_cpu_ns();
    for (long i = 0; i < steps; ++i) {
        const double T = torque_for(meas[0], meas[1]);
        const double u[2] = {T, T};
        const auto t0 = Clock::now();
        api.set_real(c, vr_T, 2, u);
        const auto t1 = Clock::now();
        const fmi2Status st = api.do_step(c, t, h, fmi2True);
        const auto t2 = Clock::now();
        api.get_real(c, outs.data(), outs.size(), y.data());
        const auto t3 = Clock::now();
        if (st != fmi2OK) {
            api.set_state(c, start);
            t = 0.0;
            api.get_real(c, vr_in, 2, meas);
            continue;
        }
        t += h;
        ns_step.push_back(elapsed_ns(t1, t2));
        ns_exchange.push_back(elapsed_ns(t0, t3));
        api.get_real(c, vr_in, 2, meas);
    }
    const double cpu = thread_cpu_ns() - cpu0;
    api.free_instance(c);
    FmiStats r{stats(ns_step), stats(ns_exchange)};
    if (r.exchange.n) r.exchange.cpu_mean = cpu / static_cast<double>(r.exchange.n);
    return r;
}

const char* arg(int argc, char** argv, const char* name, const char* fallback) {
    for (int i = 1; i + 1 < argc; ++i)
        if (std::strcmp(argv[i], name) == 0) return argv[i + 1];
    return fallback;
}

}  // namespace

int main(int argc, char** argv) {
    const char* binary = arg(argc, argv, "--fmu-binary", nullptr);
    const std::string resources = arg(argc, argv, "--resources", "fmu/resources");
    const long steps = std::atol(arg(argc, argv, "--steps", "200000"));
    const double h = std::atof(arg(argc, argv, "--h", "0.001"));
    if (!binary || steps <= 0 || !(h > 0.0)) {
        std::fprintf(stderr, "usage: bench_plant --fmu-binary HER.so --resources DIR [--steps N] [--h S]\n");
        return 2;
    }
    void* lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        std::fprintf(stderr, "bench_plant: cannot load %s: %s\n", binary, dlerror());
        return 2;
    }
    Api api{};
    const bool ok = load(lib, "fmi2Instantiate", api.instantiate) && load(lib, "fmi2FreeInstance", api.free_instance) &&
                    load(lib, "fmi2SetupExperiment", api.setup) &&
                    load(lib, "fmi2EnterInitializationMode", api.enter_init) &&
                    load(lib, "fmi2ExitInitializationMode", api.exit_init) && load(lib, "fmi2SetReal", api.set_real) &&
                    load(lib, "fmi2SetInteger", api.set_integer) && load(lib, "fmi2SetString", api.set_string) &&
                    load(lib, "fmi2GetReal", api.get_real) && load(lib, "fmi2DoStep", api.do_step) &&
                    load(lib, "fmi2GetFMUstate", api.get_state) && load(lib, "fmi2SetFMUstate", api.set_state);
    if (!ok) return 2;
    char real[4096];
    const std::string res_abs = realpath(resources.c_str(), real) ? std::string(real) : resources;
    const std::string uri = "file://" + res_abs + "/";

    std::printf("{\n  \"h_s\": %g,\n  \"steps_requested\": %ld,\n  \"kinds\": {\n", h, steps);
    const auto ks = kinds();
    int status = 0;
    for (std::size_t i = 0; i < ks.size(); ++i) {
        std::string err;
        const PhysicsStats phys = bench_physics(ks[i], res_abs, steps, h, err);
        if (!err.empty()) {
            std::fprintf(stderr, "bench_plant: %s (physics): %s\n", ks[i].name, err.c_str());
            status = 1;
        }
        const FmiStats fmi = bench_fmi(api, ks[i], uri, steps, h, err);
        if (!err.empty()) {
            std::fprintf(stderr, "bench_plant: %s (fmi2): %s\n", ks[i].name, err.c_str());
            status = 1;
        }
        std::printf("    \"%s\": {\n", ks[i].name);
        print_stats("physics_step", phys.step, true);
        print_stats("physics_exchange", phys.exchange, true);
        print_stats("fmi2DoStep", fmi.do_step, true);
        print_stats("fmi2_exchange", fmi.exchange, false);
        std::printf("    }%s\n", i + 1 < ks.size() ? "," : "");
    }
    // The plant variants of docs/model.md, physics layer: the paper's robot again beside them, in the same
    // run, so that their ratio is measured on one host state.
    std::printf("  },\n  \"variants\": {\n");
    her::HerParams inertial, extended;
    inertial.wheel_model = extended.wheel_model = "inertial";
    extended.motor_model = "dc";
    const std::pair<const char*, her::HerParams> variants[] = {
        {"paper", her::HerParams{}}, {"inertial", inertial}, {"extended", extended}};
    for (std::size_t i = 0; i < ks.size(); ++i) {
        std::printf("    \"%s\": {\n", ks[i].name);
        for (std::size_t j = 0; j < 3; ++j) {
            std::string err;
            const PhysicsStats phys = bench_physics(ks[i], res_abs, steps, h, err, variants[j].second);
            if (!err.empty()) {
                std::fprintf(stderr, "bench_plant: %s (%s): %s\n", ks[i].name, variants[j].first, err.c_str());
                status = 1;
            }
            print_stats(variants[j].first, phys.exchange, j + 1 < 3);
        }
        std::printf("    }%s\n", i + 1 < ks.size() ? "," : "");
    }
    std::printf("  }\n}\n");
    dlclose(lib);
    return status;
}
