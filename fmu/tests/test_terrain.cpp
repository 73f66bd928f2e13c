// Centers-curve checks (MODEL.md "Terrain and centers curve"): level ground, a circular bump, a step;
// the optional mu column of a terrain table (interpolation, fallback, validation).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "plant/terrain.hpp"
#include "expect.hpp"

namespace {

std::string write_table(const std::string& name, double x_min, double x_max, double dx, double (*f)(double)) {
    const std::string path = std::string(TEST_TMP_DIR) + "/" + name;
    std::ofstream out(path);
    out << "x,y\n";
    const auto n = static_cast<long>(std::llround((x_max - x_min) / dx));
    out.precision(17);
    for (long k = 0; k <= n; ++k) {
        const double x = x_min + static_cast<double>(k) * dx;
        out << x << ',' << f(x) << '\n';
    }
    return path;
}

constexpr double kR = 0.3;  // wheel radius

double bump(double x) { return std::fabs(x) < 1.0 ? std::sqrt(1.0 - x * x) : 0.0; }
double step(double x) { return x >= 0.0 ? 0.1 : 0.0; }

void level_ground() {
    her::TerrainSpec spec;  // slope 0
    her::Terrain t;
    expect(t.build(spec, kR, "").empty(), "level ground builds");
    for (double x : {-5.0, 0.0, 0.0012345, 17.3}) {
        double g = 0, dg = 0;
        expect(t.centers(x, g, dg), "lookup inside range");
        expect(std::fabs(g - kR) < 1e-12 && std::fabs(dg) < 1e-12, "level ground: g = f + r, g' = 0 at x=" + std::to_string(x));
    }
    double g = 0, dg = 0;
    expect(!t.centers(spec.x_min_m, g, dg), "no lookup at the grid end (window incomplete)");
}

void slope() {
    her::TerrainSpec spec;
    spec.slope = 0.2;
    her::Terrain t;
    expect(t.build(spec, kR, "").empty(), "slope builds");
    double g = 0, dg = 0;
    t.centers(3.21, g, dg);
    const double exact = 0.2 * 3.21 + kR * std::sqrt(1.0 + 0.04);
    expect(std::fabs(g - exact) < 2e-5, "slope: g = f + r sqrt(1 + s^2) (" + std::to_string(g - exact) + ")");
    expect(std::fabs(dg - 0.2) < 1e-6, "slope: g' = s");
}

void circular_bump() {
    her::TerrainSpec spec;
    spec.kind = her::TerrainKind::Table;
    spec.file = write_table("bump.csv", -3.0, 3.0, 0.002, bump);
    her::Terrain t;
    const std::string err = t.build(spec, kR, "");
    expect(err.empty(), "bump builds: " + err);
    double worst = 0.0;
    for (double x = -0.6; x <= 0.6; x += 0.01) {
        double g = 0, dg = 0;
        t.centers(x, g, dg);
        const double exact = std::sqrt((1.0 + kR) * (1.0 + kR) - x * x);  // offset of a radius-1 circle by r
        worst = std::max(worst, std::fabs(g - exact));
    }
    expect(worst < 1e-4, "bump: g matches the analytic offset circle (worst " + std::to_string(worst) + " m)");
}

void step_terrain() {
    her::TerrainSpec spec;
    spec.kind = her::TerrainKind::Table;
    spec.file = write_table("step.csv", -2.0, 2.0, 0.001, step);
    her::Terrain t;
    expect(t.build(spec, kR, "").empty(), "step builds");
    // Continuous: no jump between neighbouring lookups; slope jumps where the circle around the corner
    // takes over, at x* = -sqrt(r^2 - (r - 0.1)^2).
    double prev = 0, dg = 0, worst_jump = 0;
    t.centers(-1.0, prev, dg);
    for (double x = -1.0 + 1e-4; x < 1.0; x += 1e-4) {
        double g = 0;
        t.centers(x, g, dg);
        worst_jump = std::max(worst_jump, std::fabs(g - prev));
        prev = g;
    }
    expect(worst_jump < 2e-4, "step: g is continuous (largest jump " + std::to_string(worst_jump) + " m per 0.1 mm)");
    const double xs = -std::sqrt(kR * kR - (kR - 0.1) * (kR - 0.1));
    double gl = 0, dl = 0, gr = 0, dr = 0;
    t.centers(xs - 0.01, gl, dl);
    t.centers(xs + 0.01, gr, dr);
    expect(std::fabs(dl) < 1e-6, "step: flat before the corner circle takes over");
    const double expect_slope = -(xs + 0.01) / std::sqrt(kR * kR - (xs + 0.01) * (xs + 0.01));
    expect(std::fabs(dr - expect_slope) < 0.02, "step: slope after the kink is the corner circle's (" + std::to_string(dr) + ")");
    double gm = 0;
    t.centers(0.5, gm, dg);
    expect(std::fabs(gm - 0.4) < 1e-12, "step: g = 0.1 + r on the upper level");
}

void bad_tables() {
    her::Terrain t;
    her::TerrainSpec spec;
    spec.kind = her::TerrainKind::Table;
    spec.file = std::string(TEST_TMP_DIR) + "/missing.csv";
    expect(t.build(spec, kR, "").find("cannot be opened") != std::string::npos, "missing file is reported");
    const std::string bad = std::string(TEST_TMP_DIR) + "/bad.csv";
    std::ofstream(bad) << "x,y\n0,0\n0.01,0\n0.03,0\n";
    spec.file = bad;
    expect(t.build(spec, kR, "").find("line 4") != std::string::npos, "non-uniform spacing names the line");
    std::ofstream(bad) << "x,y\n0,0\n0.01,nan\n";
    expect(t.build(spec, kR, "").find("not finite") != std::string::npos, "NaN is reported");
    std::ofstream(bad) << "x,y\n0,0\n0.01,0\n0.02,0\n";
    expect(t.build(spec, kR, "").find("too short") != std::string::npos, "too short is reported");
    spec.file = "";
    expect(!t.build(spec, kR, "").empty(), "table without a file is refused");
}

void friction_column() {
    const std::string path = std::string(TEST_TMP_DIR) + "/mu.csv";
    {
        std::ofstream out(path);
        out << "x,y,mu\n";
        out.precision(17);
        for (long k = 0; k <= 400; ++k) {
            const double x = -1.0 + 0.005 * static_cast<double>(k);
            out << x << ',' << 0.0 << ',' << (x < 0.0 ? 0.5 : 0.5 + 0.25 * x) << '\n';  // ramp from x = 0
        }
    }
    her::TerrainSpec spec;
    spec.kind = her::TerrainKind::Table;
    spec.file = path;
    her::Terrain t;
    const std::string err = t.build(spec, kR, "");
    expect(err.empty(), "x,y,mu table builds: " + err);
    expect(t.has_friction(), "mu column is detected");
    expect(std::fabs(t.friction(-0.5, 9.0) - 0.5) < 1e-15, "mu on the constant part");
    expect(std::fabs(t.friction(0.5012, 9.0) - (0.5 + 0.25 * 0.5012)) < 1e-12, "mu interpolates linearly between samples");
    expect(std::fabs(t.friction(-7.0, 9.0) - 0.5) < 1e-15 && std::fabs(t.friction(7.0, 9.0) - 0.75) < 1e-12,
           "mu is clamped to the end samples outside the table");
    double g = 0, dg = 0;
    t.centers(0.0, g, dg);
    expect(std::fabs(g - kR) < 1e-12, "mu column does not change the centers curve");

    her::TerrainSpec plain;  // analytic terrain: the plant's scalar mu applies
    her::Terrain t2;
    expect(t2.build(plain, kR, "").empty() && !t2.has_friction() && t2.friction(1.0, 0.37) == 0.37,
           "without a mu column friction() returns the fallback");

    const std::string bad = std::string(TEST_TMP_DIR) + "/mu_bad.csv";
    auto refused = [&](const std::string& body, const std::string& needle, const std::string& what) {
        std::ofstream(bad) << body;
        spec.file = bad;
        her::Terrain tb;
        const std::string e = tb.build(spec, kR, "");
        expect(e.find(needle) != std::string::npos, what + " (got '" + e + "')");
    };
    refused("x,y,mu\n0,0,0.5\n0.01,0,0\n", "line 3: mu must be finite and > 0", "mu = 0 is refused with its line");
    refused("x,y,mu\n0,0,0.5\n0.01,0,-0.2\n", "mu must be finite and > 0", "negative mu is refused");
    refused("x,y,mu\n0,0,0.5\n0.01,0,inf\n", "mu must be finite and > 0", "infinite mu is refused");
    refused("x,y,mu\n0,0,0.5\n0.01,0,nan\n", "mu must be finite and > 0", "NaN mu is refused");
    refused("x,y,mu\n0,0,0.5\n0.01,0\n", "line 3: has 2 columns but line 2 has 3", "a missing mu is refused");
    refused("x,y\n0,0\n0.01,0,0.5\n", "line 3: has 3 columns but line 2 has 2", "a mu on some rows only is refused");
}

}  // namespace

int main() {
    level_ground();
    slope();
    circular_bump();
    step_terrain();
    bad_tables();
    friction_column();
    if (failures) std::printf("%d failure(s)\n", failures);
    else std::printf("terrain: all checks passed\n");
    return failures ? 1 : 0;
}
