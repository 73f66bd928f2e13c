// Centers-curve checks (MODEL.md "Terrain and centers curve"): level ground, a circular bump, a step.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "plant/terrain.hpp"

namespace {

int failures = 0;

void expect(bool ok, const std::string& what) {
    if (!ok) {
        std::printf("FAIL: %s\n", what.c_str());
        ++failures;
    }
}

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

}  // namespace

int main() {
    level_ground();
    slope();
    circular_bump();
    step_terrain();
    bad_tables();
    if (failures) std::printf("%d failure(s)\n", failures);
    else std::printf("terrain: all checks passed\n");
    return failures ? 1 : 0;
}
