// The plant reuses one evaluation for its outputs, the first RK4 stage of a step and the check at the
// end of a step (caches keyed on the state, the warm starts of the wheel-position solve and the torques).
// Every result must equal, bit for bit, what a plant computes with cold caches at the same state and
// torques: after set_torques, set_state (a restored earlier state, the same q with other warm starts),
// step (with one and with four RK4 sub-steps), derivative at another state and a second initialize()
// on another terrain. The reference is a copy of a freshly initialised plant, driven only to the state.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "plant/plant.hpp"
#include "expect.hpp"

namespace {

/// Rough ground (three sines) with a friction column low enough that big torques slip.
std::string write_terrain() {
    const std::string path = std::string(TEST_TMP_DIR) + "/cache_terrain.csv";
    std::ofstream out(path);
    out.precision(17);
    out << "x,y,mu\n";
    for (int k = 0; k <= 8000; ++k) {
        const double x = -5.0 + 0.005 * k;
        const double y = 0.05 * std::sin(2.1 * x) + 0.02 * std::sin(7.3 * x + 1.0) + 0.004 * std::sin(31.0 * x);
        out << x << ',' << y << ',' << 0.3 + 0.15 * std::sin(0.9 * x) << '\n';
    }
    return path;
}

bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

/// Every field of the outputs, bit for bit; appends the first differing field to `where`.
bool same_outputs(const her::HerOutputs& a, const her::HerOutputs& b, std::string& where) {
    const double da[] = {a.xc_m, a.yc_m, a.alpha_rad, a.vxc_m_per_s, a.vyc_m_per_s, a.omega_rad_per_s,
                         a.V_L_m_per_s, a.a_L_m_per_s2, a.power_W, a.power_cmd_W, a.energy_J, a.damper_J,
                         a.mech_energy_J};
    const double db[] = {b.xc_m, b.yc_m, b.alpha_rad, b.vxc_m_per_s, b.vyc_m_per_s, b.omega_rad_per_s,
                         b.V_L_m_per_s, b.a_L_m_per_s2, b.power_W, b.power_cmd_W, b.energy_J, b.damper_J,
                         b.mech_energy_J};
    for (std::size_t k = 0; k < sizeof da / sizeof da[0]; ++k)
        if (!same(da[k], db[k])) { where = "chassis field " + std::to_string(k); return false; }
    if (a.flipped != b.flipped || a.end_of_terrain != b.end_of_terrain) { where = "flags"; return false; }
    for (int i = 0; i < 2; ++i) {
        const her::WheelOutputs& u = a.wheel[i];
        const her::WheelOutputs& v = b.wheel[i];
        const double wu[] = {u.xi_m, u.xi_dot_m_per_s, u.Fs_N, u.gamma_rad, u.N_N, u.F_N, u.F_cmd_N, u.x_m, u.y_m,
                             u.V_m_per_s};
        const double wv[] = {v.xi_m, v.xi_dot_m_per_s, v.Fs_N, v.gamma_rad, v.N_N, v.F_N, v.F_cmd_N, v.x_m, v.y_m,
                             v.V_m_per_s};
        for (std::size_t k = 0; k < sizeof wu / sizeof wu[0]; ++k)
            if (!same(wu[k], wv[k])) { where = "wheel " + std::to_string(i) + " field " + std::to_string(k); return false; }
        if (u.contact != v.contact || u.slip != v.slip) { where = "wheel " + std::to_string(i) + " flags"; return false; }
    }
    return true;
}

bool same_state(const her::HerState& a, const her::HerState& b) {
    return same(a.time_s, b.time_s) && std::memcmp(a.q.data(), b.q.data(), 6 * sizeof(double)) == 0 &&
           same(a.energy_J, b.energy_J) && same(a.energy_cmd_J, b.energy_cmd_J) && same(a.damper_J, b.damper_J) &&
           same(a.d_guess_m[0], b.d_guess_m[0]) && same(a.d_guess_m[1], b.d_guess_m[1]);
}

/// Outputs of a cold copy of `fresh` put at s with torques T.
her::HerOutputs cold_outputs(const her::Plant& fresh, const her::HerState& s, const double T[2]) {
    her::Plant p = fresh;
    p.set_state(s);
    p.set_torques(T[0], T[1]);
    return p.outputs();
}

struct Lcg {  // deterministic torque noise
    std::uint64_t x = 12345;
    double next() {  // in [-1, 1)
        x = x * 6364136223846793005ULL + 1442695040888963407ULL;
        return static_cast<double>(x >> 11) / 4503599627370496.0 - 1.0;
    }
};

struct Tally {
    long outputs = 0, steps = 0, slips = 0, stops = 0;
};

void check_outputs(const her::Plant& fresh, const her::Plant& a, const double T[2], const std::string& what,
                   Tally& tally) {
    std::string where;
    const bool ok = same_outputs(a.outputs(), cold_outputs(fresh, a.state(), T), where);
    expect(ok, what + ": outputs equal a cold plant's at t = " + std::to_string(a.state().time_s) + " (" + where + ")");
    ++tally.outputs;
    for (const auto& w : a.outputs().wheel) tally.slips += w.slip;
}

/// Drives a plant through `steps` steps of h with torque noise, checking it against cold copies of `fresh`.
Tally drive(const her::Plant& fresh, long steps, double h, const std::string& name) {
    Tally tally;
    her::Plant a = fresh;
    her::Plant untouched = fresh;  // the same torques, no reads, no restores: the trajectory must not change
    const her::HerState start = fresh.state();
    std::vector<her::HerState> saved;
    Lcg noise;
    double T[2] = {0.0, 0.0};
    for (long k = 0; k < steps; ++k) {
        check_outputs(fresh, a, T, name + " before set_torques", tally);  // old torques at the new state
        const her::HerOutputs& o = a.outputs();
        const double base = 0.3 * 0.5 * 120.0 * (5.0 * (0.6 - o.V_L_m_per_s) + 9.8 * std::sin(o.alpha_rad));
        T[0] = base + 60.0 * noise.next();
        T[1] = base + 60.0 * noise.next();
        a.set_torques(T[0], T[1]);
        check_outputs(fresh, a, T, name + " after set_torques", tally);
        if (k % 7 == 3) {  // derivative at another state, then the outputs at the current one
            her::HerState other = a.state();
            other.q[1] += 1e-3;
            const Eigen::Matrix<double, 6, 1> d = a.derivative(other);
            her::Plant c = fresh;
            c.set_torques(T[0], T[1]);
            const Eigen::Matrix<double, 6, 1> dc = c.derivative(other);
            expect(std::memcmp(d.data(), dc.data(), 6 * sizeof(double)) == 0, name + ": derivative equals a cold plant's");
            check_outputs(fresh, a, T, name + " after derivative elsewhere", tally);
        }
        if (k % 50 == 10) saved.push_back(a.state());
        if (k % 50 == 30 && !saved.empty()) {  // restore an earlier state, read, come back
            const her::HerState now = a.state();
            a.set_state(saved[saved.size() / 2]);
            check_outputs(fresh, a, T, name + " restored earlier state", tally);
            her::HerState cold_start = now;  // the same q, other warm starts
            cold_start.d_guess_m[0] = fresh.params().h1_m;
            cold_start.d_guess_m[1] = 0.0;
            a.set_state(cold_start);
            check_outputs(fresh, a, T, name + " same q, other warm starts", tally);
            a.set_state(now);
            check_outputs(fresh, a, T, name + " back to the current state", tally);
        }
        her::Plant cold = fresh;
        cold.set_state(a.state());
        cold.set_torques(T[0], T[1]);
        const her::StepStatus st = a.step(h);
        const her::StepStatus st_cold = cold.step(h);
        untouched.set_torques(T[0], T[1]);
        const her::StepStatus st_untouched = untouched.step(h);
        expect(st == st_cold && same_state(a.state(), cold.state()),
               name + ": step equals a cold plant's step at t = " + std::to_string(a.state().time_s));
        expect(st == st_untouched && same_state(a.state(), untouched.state()),
               name + ": reads and restores leave the trajectory unchanged at t = " + std::to_string(a.state().time_s));
        ++tally.steps;
        if (st != her::StepStatus::Ok) {  // the last valid state, reported with why it ended; start again
            std::string where;
            const her::HerOutputs so = a.stopped_outputs(st);
            her::Plant c = fresh;
            c.set_state(a.state());
            c.set_torques(T[0], T[1]);
            expect(same_outputs(so, c.stopped_outputs(st), where), name + ": stopped outputs equal a cold plant's");
            ++tally.stops;
            a.set_state(start);
            untouched.set_state(start);
        }
    }
    return tally;
}

void closed_loops(const std::string& terrain_file) {
    her::TerrainSpec table;
    table.kind = her::TerrainKind::Table;
    table.file = terrain_file;
    struct Case { const char* name; her::HerParams p; double h; long steps; };
    her::HerParams grip;
    grip.ideal_grip = true;
    her::HerParams react;
    react.motor_reaction_torque = true;
    react.max_substep_s = 0.25e-3;  // four sub-steps per 1 ms step
    her::HerParams slow;
    slow.x0_m = 33.0;  // near the end of the table: the run ends there and restarts (2 sub-steps per step)
    const Case cases[] = {{"default", her::HerParams{}, 1e-3, 1500},
                          {"ideal grip", grip, 1e-3, 400},
                          {"reaction torque, 4 sub-steps", react, 1e-3, 400},
                          {"end of terrain", slow, 2e-3, 1500}};
    long slips = 0, stops = 0;
    for (const Case& c : cases) {
        her::Plant fresh;
        const std::string err = fresh.initialize(c.p, table, "");
        expect(err.empty(), std::string(c.name) + ": initialize: " + err);
        if (!err.empty()) continue;
        const Tally t = drive(fresh, c.steps, c.h, c.name);
        std::printf("%s: %ld steps, %ld output checks, %ld slipping wheel reads, %ld runs ended\n", c.name, t.steps,
                    t.outputs, t.slips, t.stops);
        slips += t.slips;
        stops += t.stops;
    }
    expect(slips > 0, "the drives exercise the friction limit (some wheel slips)");
    expect(stops > 0, "the drives reach the end of the terrain (a step that stops a run)");
}

/// initialize() on another terrain must drop the caches: the same state then has other outputs.
void reinitialize(const std::string& terrain_file) {
    her::TerrainSpec table;
    table.kind = her::TerrainKind::Table;
    table.file = terrain_file;
    her::TerrainSpec sine;
    sine.kind = her::TerrainKind::Sine;
    sine.amplitude_m = 0.05;
    sine.wavelength_m = 3.0;
    her::Plant a;
    expect(a.initialize(her::HerParams{}, table, "").empty(), "reinitialize: table terrain");
    a.set_torques(20.0, 20.0);
    for (int k = 0; k < 200; ++k) a.step(1e-3);
    const her::HerState s = a.state();
    const her::HerOutputs on_table = a.outputs();
    expect(a.initialize(her::HerParams{}, sine, "").empty(), "reinitialize: sine terrain");
    her::Plant fresh;
    expect(fresh.initialize(her::HerParams{}, sine, "").empty(), "reinitialize: fresh sine plant");
    a.set_state(s);
    const double T[2] = {0.0, 0.0};
    std::string where;
    expect(same_outputs(a.outputs(), cold_outputs(fresh, s, T), where),
           "reinitialize: outputs at the old state on the new terrain equal a fresh plant's (" + where + ")");
    expect(!same_outputs(a.outputs(), on_table, where), "reinitialize: the two terrains differ at that state");
    her::Plant cold = fresh;
    cold.set_state(s);
    expect(a.step(1e-3) == cold.step(1e-3) && same_state(a.state(), cold.state()),
           "reinitialize: a step from the old state equals a fresh plant's");
}

}  // namespace

int main() {
    const std::string terrain = write_terrain();
    closed_loops(terrain);
    reinitialize(terrain);
    if (failures) std::printf("%d check(s) failed\n", failures);
    else std::printf("plant cache: all checks passed\n");
    return failures ? 1 : 0;
}
