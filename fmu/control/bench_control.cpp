// Micro-benchmark of one control-law call (her::control::Drtc::step, Tvc::step) on measurements recorded
// from a plant run: no FMI, no Python. Each timed sample is a batch of calls over the recorded states; the
// per-call figure is the batch time divided by its size. Prints one JSON object:
//   {"drtc": {"median_ns": ..., "p99_ns": ..., "calls": ...}, "tvc": {...}}
//
//   bench_control [--states FILE.csv] [--samples 2000] [--batch 256]
// FILE.csv has the columns V_L,alpha,omega,wheel1.xi,wheel1.xi_dot,wheel1.gamma,wheel1.contact,wheel2.xi,
// wheel2.xi_dot,wheel2.gamma,wheel2.contact,Vd (a header line first); without it, a built-in set of
// level-ground and slope states with lost contacts is used.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "her_control.hpp"

using namespace her::control;

namespace {

struct Sample {
    double vd;
    Measurement y;
};

std::vector<Sample> builtin_states() {
    std::vector<Sample> out;
    for (int i = 0; i < 256; ++i) {
        Sample s{};
        const double u = i / 256.0;
        s.vd = 0.5 + u;
        s.y.V_L = u * 1.2;
        s.y.alpha = 0.2 * std::sin(6.0 * u);
        s.y.omega = 0.3 * std::cos(5.0 * u);
        s.y.wheel[0] = {-0.004 - 0.002 * u, 0.01 * std::sin(9.0 * u), s.y.alpha + 0.1 * std::sin(13.0 * u), i % 29 != 0};
        s.y.wheel[1] = {-0.003 - 0.002 * u, -0.01 * std::sin(7.0 * u), s.y.alpha - 0.1 * std::cos(11.0 * u), i % 31 != 0};
        out.push_back(s);
    }
    return out;
}

bool read_states(const char* path, std::vector<Sample>& out) {
    std::FILE* f = std::fopen(path, "r");
    if (!f) return false;
    char line[4096];
    if (!std::fgets(line, sizeof line, f)) {
        std::fclose(f);
        return false;
    }
    double v[12];
    while (std::fgets(line, sizeof line, f)) {
        char* p = line;
        int n = 0;
        for (; n < 12; ++n) {
            char* end = nullptr;
            v[n] = std::strtod(p, &end);
            if (end == p) break;
            p = *end == ',' ? end + 1 : end;
        }
        if (n != 12) continue;
        Sample s{};
        s.y.V_L = v[0], s.y.alpha = v[1], s.y.omega = v[2];
        s.y.wheel[0] = {v[3], v[4], v[5], v[6] != 0.0};
        s.y.wheel[1] = {v[7], v[8], v[9], v[10] != 0.0};
        s.vd = v[11];
        out.push_back(s);
    }
    std::fclose(f);
    return !out.empty();
}

template <class Law>
void bench(const char* name, const Law& law, const std::vector<Sample>& states, int samples, int batch, bool last) {
    using Clock = std::chrono::steady_clock;
    std::vector<double> per_call(samples);
    volatile double sink = 0.0;
    std::size_t k = 0;
    for (int s = 0; s < samples; ++s) {
        const auto t0 = Clock::now();
        double acc = 0.0;
        for (int i = 0; i < batch; ++i) {
            const Sample& x = states[k];
            k = k + 1 == states.size() ? 0 : k + 1;
            const Command c = law.step(x.vd, x.y);
            acc += c.T1 + c.T2;
        }
        const auto t1 = Clock::now();
        sink = sink + acc;
        per_call[s] = std::chrono::duration<double, std::nano>(t1 - t0).count() / batch;
    }
    std::sort(per_call.begin(), per_call.end());
    const double median = per_call[per_call.size() / 2];
    const double p99 = per_call[std::min(per_call.size() - 1, static_cast<std::size_t>(0.99 * per_call.size()))];
    std::printf("\"%s\": {\"median_ns\": %.3f, \"p99_ns\": %.3f, \"calls\": %lld}%s", name, median, p99,
                static_cast<long long>(samples) * batch, last ? "" : ", ");
}

}  // namespace

int main(int argc, char** argv) {
    const char* states_path = nullptr;
    int samples = 2000, batch = 256;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--states" && i + 1 < argc) states_path = argv[++i];
        else if (a == "--samples" && i + 1 < argc) samples = std::atoi(argv[++i]);
        else if (a == "--batch" && i + 1 < argc) batch = std::atoi(argv[++i]);
        else {
            std::fprintf(stderr, "bench_control: unknown argument %s\n", argv[i]);
            return 2;
        }
    }
    if (samples < 1 || batch < 1) {
        std::fprintf(stderr, "bench_control: --samples and --batch must be >= 1\n");
        return 2;
    }
    std::vector<Sample> states;
    if (states_path && !read_states(states_path, states)) {
        std::fprintf(stderr, "bench_control: cannot read states from %s\n", states_path);
        return 2;
    }
    if (states.empty()) states = builtin_states();
    const Model model;
    std::printf("{\"states\": %zu, ", states.size());
    bench("drtc", Drtc(model), states, samples, batch, false);
    bench("tvc", Tvc(model), states, samples, batch, true);
    std::printf("}\n");
    return 0;
}
