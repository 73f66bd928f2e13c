// Unit tests of her::control::Drtc and Tvc on cases computed by hand (default model: m = 120 kg, r = 0.3 m,
// K = 1e5 N/m, mu = 0.5, Fsat = 320 N, Kp = 2.45 1/s, g = 9.8 m/s^2). A wheel with xi = -5 mm, xi_dot = 0 on
// level ground (delta = 0) has Fs = 500 N and D_i = [-mu Fs, mu Fs] = [-250, 250] N, eta_i = 1/120 1/kg.
#include <cmath>
#include <cstdio>
#include <string>

#include "expect.hpp"
#include "her_control.hpp"

using namespace her::control;

namespace {

bool near(double a, double b, double tol = 1e-9) { return std::fabs(a - b) <= tol * (1.0 + std::fabs(b)); }

std::string show(double got, double want) { return " got " + std::to_string(got) + " want " + std::to_string(want); }

void check(const char* what, double got, double want) { expect(near(got, want), std::string(what) + show(got, want)); }

/// Level ground, both wheels pressed 5 mm (Fs = 500 N), at rest.
Measurement level(bool c1 = true, bool c2 = true) {
    Measurement y;
    y.wheel[0] = {-0.005, 0.0, 0.0, c1};
    y.wheel[1] = {-0.005, 0.0, 0.0, c2};
    return y;
}

void test_tvc() {
    const Tvc tvc{Model{}};
    Measurement y;  // at rest, level: F = (m/2) Kp Vd = 60 * 2.45 = 147 N, T = 44.1 N m
    Command c = tvc.step(1.0, y);
    check("tvc T1", c.T1, 44.1);
    check("tvc T2", c.T2, 44.1);
    check("tvc a_des", c.diag.a_des, 2.45);
    expect(std::isnan(c.diag.case_code) && c.diag.sensor_fault == 0.0, "tvc: DRTC-only diagnostics are nan");
    y.alpha = std::asin(0.5);  // 30 deg nose up: F = 60 (2.45 + 4.9) = 441 N
    c = tvc.step(1.0, y);
    check("tvc slope F1", c.diag.F1, 441.0);
    y.V_L = NAN;
    c = tvc.step(1.0, y);
    expect(c.T1 == 0.0 && c.T2 == 0.0 && c.diag.sensor_fault == 1.0 && std::isnan(c.diag.a_des),
           "tvc: a NaN speed is a sensor fault with zero torque");
}

void test_drtc_segment_tie_break() {
    // S: (F1 + F2) / 120 = 2.45, so F1 + F2 = 294 N, power |F1| + |F2| = 294 W all along Gamma: its ends
    // P1 = (44, 250) and P2 = (250, 44) tie. "paper" takes P1; "utilisation" the balanced point (147, 147).
    const Drtc paper(Model{}, TieBreak::paper);
    Command c = paper.step(1.0, level());
    check("paper F1", c.diag.F1, 44.0);
    check("paper F2", c.diag.F2, 250.0);
    check("paper T2", c.T2, 75.0);
    expect(c.diag.case_code == 0.0, "paper: segment case");
    const Drtc util(Model{}, TieBreak::utilisation);
    c = util.step(1.0, level());
    check("utilisation T1", c.T1, 44.1);
    check("utilisation T2", c.T2, 44.1);
    check("utilisation N1_pred", c.diag.N1_pred, 500.0);
    check("utilisation ratio2", c.diag.ratio2, 147.0 / 500.0);
    check("utilisation P_pred", c.diag.P_pred, 294.0);
    check("utilisation P_min", c.diag.P_min, 294.0);
    check("utilisation a_pred", c.diag.a_pred, 2.45);
    check("lo1", c.diag.lo1, -250.0);
    check("hi2", c.diag.hi2, 250.0);
    check("Fs1", c.diag.Fs1, 500.0);
}

void test_drtc_vertex_and_contact_loss() {
    const Drtc drtc{Model{}};
    Command c = drtc.step(10.0, level());  // a_des = 24.5 > 500 / 120: S misses D above -> (hi1, hi2)
    check("vertex up T1", c.T1, 75.0);
    check("vertex up T2", c.T2, 75.0);
    expect(c.diag.case_code == 1.0, "vertex up: case 1");
    c = drtc.step(-10.0, level());  // below -> (lo1, lo2)
    check("vertex down T1", c.T1, -75.0);
    expect(c.diag.case_code == 1.0, "vertex down: case 1");
    c = drtc.step(1.0, level(true, false));  // front lost: brake the rear, (lo1, 0)
    check("front lost T1", c.T1, -75.0);
    expect(c.T2 == 0.0 && c.diag.case_code == 2.0 && c.diag.N2_pred == 0.0, "front lost: (lo1, 0), case 2");
    c = drtc.step(1.0, level(false, true));  // rear lost: (0, hi2)
    check("rear lost T2", c.T2, 75.0);
    expect(c.T1 == 0.0 && c.diag.case_code == 3.0 && c.diag.Fs1 == 0.0, "rear lost: (0, hi2), case 3");
    c = drtc.step(1.0, level(false, false));
    expect(c.T1 == 0.0 && c.T2 == 0.0 && c.diag.case_code == 4.0, "both lost: (0, 0), case 4");
}

void test_drtc_singular_contact_and_fault() {
    const Drtc drtc{Model{}};
    Measurement y = level();
    y.wheel[0].gamma = std::acos(0.0);  // cos delta1 ~ 6e-17 <= kCosMin: D1 = [0, 0], eta1 = 0
    Command c = drtc.step(0.5, y);      // b = 1.225 < 250/120: Gamma is the point F2 = 120 b = 147 N
    check("singular T2", c.T2, 44.1);
    expect(c.T1 == 0.0 && c.diag.case_code == 0.0, "singular rear contact: F1 = 0, segment");
    expect(std::isnan(c.diag.N1_pred) && c.diag.ratio1 == 0.0, "singular contact: N1_pred nan, ratio1 0");
    c = drtc.step(1.0, y);  // b = 2.45 > 250/120 -> vertex (0, hi2)
    expect(c.diag.case_code == 1.0 && c.T1 == 0.0, "singular rear contact: vertex (0, hi2)");
    check("singular vertex T2", c.T2, 75.0);
    y = level();
    y.wheel[1].xi_dot = INFINITY;
    c = drtc.step(1.0, y);
    expect(c.T1 == 0.0 && c.T2 == 0.0 && c.diag.sensor_fault == 1.0 && c.diag.F1 == 0.0 &&
               std::isnan(c.diag.case_code) && std::isnan(c.diag.P_min),
           "drtc: an infinite xi_dot is a sensor fault");
    c = drtc.step(NAN, level());
    expect(c.diag.sensor_fault == 1.0 && c.T1 == 0.0, "drtc: a NaN Vd is a sensor fault");
}

void test_drtc_slope() {
    // The 0.2 slope at rest, chassis parallel to the ground (delta = 0): a0 = -g sin(alpha), and the speed
    // loop asks b = Kp Vd + g sin(alpha); least power with equal lambdas splits at the balanced point.
    Measurement y = level();
    y.alpha = std::atan(0.2);
    y.wheel[0].gamma = y.wheel[1].gamma = y.alpha;
    const Drtc drtc{Model{}};
    const Command c = drtc.step(0.1, y);
    const double b = 2.45 * 0.1 + 9.8 * std::sin(std::atan(0.2));
    check("slope a_pred = a_des", c.diag.a_pred, 0.245);
    check("slope F1", c.diag.F1, 60.0 * b);
    check("slope F2", c.diag.F2, 60.0 * b);
}

void test_validate() {
    Model m;
    expect(validate(m) == nullptr, "defaults are valid");
    m.c = 0.0;
    m.Kp = 0.0;
    m.g = 0.0;
    expect(validate(m) == nullptr, "c, Kp, g may be 0");
    m.mu = 0.0;
    expect(validate(m) != nullptr && std::string(validate(m)).rfind("mu", 0) == 0, "mu = 0 is refused by name");
    m = Model{};
    m.sf = NAN;
    expect(validate(m) != nullptr, "sf nan is refused");
    m = Model{};
    m.m = -1.0;
    expect(validate(m) != nullptr, "negative mass is refused");
    expect(std::string(kDiagnosticNames[2]) == "case" && kNumDiagnostics == 18, "diagnostic names");
}

}  // namespace

int main() {
    test_tvc();
    test_drtc_segment_tie_break();
    test_drtc_vertex_and_contact_loss();
    test_drtc_singular_contact_and_fault();
    test_drtc_slope();
    test_validate();
    if (failures) std::printf("%d check(s) failed\n", failures);
    return failures ? 1 : 0;
}
