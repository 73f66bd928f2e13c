// DRTC and TVC (her_control.hpp). Every expression keeps the operand order of controllers/drtc.py,
// controllers/traction_model.py and controllers/tvc.py; std::min/std::max pick the same operand as
// Python's min/max (the first unless the second is strictly smaller/larger), and the library is built with
// -ffp-contract=off so that no multiply-add is fused.
#include "her_control.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace her::control {

namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

double clamp(double x, double lo, double hi) noexcept { return std::min(std::max(x, lo), hi); }

/// One wheel's terms (DRTC._wheel): suspension force, interval D_i, eta_i, lambda_i, the a0 term, cos, sin.
struct Wheel {
    double Fs, lo, hi, eta, lam, a0_term, cos_d, sin_d;
};

/// Conditions a-f for a pushing wheel (traction_model.traction_bounds).
void traction_bounds(double Fs, double cos_d, double sin_d, double mu, double Fsat, double& lo, double& hi) noexcept {
    lo = -Fsat;  // a
    hi = Fsat;   // b
    if (sin_d > 0.0)  // c: N > 0
        hi = std::min(hi, Fs / sin_d);
    else if (sin_d < 0.0)  // d: N > 0
        lo = std::max(lo, Fs / sin_d);
    double den = cos_d + mu * sin_d;  // e: F <= mu N
    if (den > 0.0) hi = std::min(hi, mu * Fs / den);
    den = cos_d - mu * sin_d;  // f: -F <= mu N
    if (den > 0.0) lo = std::max(lo, -mu * Fs / den);
}

Wheel wheel_terms(const WheelMeasurement& w, double delta, double K, double c, double m, double mu, double Fsat,
                  double h, double vd, double omega) noexcept {
    Wheel out{};
    out.Fs = w.contact ? std::max(0.0, -K * w.xi - c * w.xi_dot) : 0.0;
    out.cos_d = std::cos(delta);
    if (out.cos_d <= kCosMin) return out;  // singular contact: D_i = [0, 0], eta = lambda = 0, no a0 term
    out.sin_d = std::sin(delta);
    if (out.Fs > 0.0) traction_bounds(out.Fs, out.cos_d, out.sin_d, mu, Fsat, out.lo, out.hi);
    out.eta = 1.0 / (m * out.cos_d);
    out.lam = std::fabs(vd + omega * (h + w.xi)) / out.cos_d;
    out.a0_term = out.Fs * out.sin_d / out.cos_d;
    return out;
}

/// Friction utilisation max_i |F_i| / bound_i over D (traction_model.utilisation).
double utilisation(double F1, double F2, double lo1, double hi1, double lo2, double hi2) noexcept {
    const double u1 = F1 > 0.0 ? F1 / hi1 : (F1 < 0.0 ? F1 / lo1 : 0.0);
    const double u2 = F2 > 0.0 ? F2 / hi2 : (F2 < 0.0 ? F2 / lo2 : 0.0);
    return std::max(u1, u2);
}

/// |F| / N, 0 for F == 0, nan when N <= 0 or nan (traction_model.friction_ratio).
double friction_ratio(double F, double N) noexcept {
    if (F == 0.0) return 0.0;
    if (N > 0.0) return std::fabs(F) / N;
    return kNan;
}

struct Point {
    double F1, F2;
};

/// The chosen point of Gamma = S cap D, S: eta1 F1 + eta2 F2 = b (DRTC._on_segment); sets p_min.
Point on_segment(double b, double eta1, double eta2, double lo1, double hi1, double lo2, double hi2, double lam1,
                 double lam2, bool by_utilisation, double& p_min) noexcept {
    if (eta1 == 0.0) {  // D1 = {0}: Gamma is one point (or D = {(0, 0)})
        const double f2 = eta2 > 0.0 ? clamp(b / eta2, lo2, hi2) : 0.0;
        p_min = lam2 * std::fabs(f2);
        return {0.0, f2};
    }
    if (eta2 == 0.0) {  // D2 = {0}
        const double f1 = clamp(b / eta1, lo1, hi1);
        p_min = lam1 * std::fabs(f1);
        return {f1, 0.0};
    }
    // Ends of Gamma, each placed exactly on the side of D it lies on.
    Point cand[4];
    double x = (b - eta2 * hi2) / eta1;
    cand[0] = x > lo1 ? Point{std::min(x, hi1), hi2} : Point{lo1, clamp((b - eta1 * lo1) / eta2, lo2, hi2)};
    x = (b - eta2 * lo2) / eta1;
    cand[1] = x < hi1 ? Point{std::max(x, lo1), lo2} : Point{hi1, clamp((b - eta1 * hi1) / eta2, lo2, hi2)};
    int n = 2;
    if (cand[0].F1 <= 0.0 && 0.0 <= cand[1].F1) cand[n++] = Point{0.0, clamp(b / eta2, lo2, hi2)};
    if (cand[1].F2 <= 0.0 && 0.0 <= cand[0].F2) cand[n++] = Point{clamp(b / eta1, lo1, hi1), 0.0};

    double power[4];
    for (int i = 0; i < n; ++i) power[i] = lam1 * std::fabs(cand[i].F1) + lam2 * std::fabs(cand[i].F2);
    p_min = power[0];
    for (int i = 1; i < n; ++i) p_min = std::min(p_min, power[i]);

    Point best = cand[0];
    double best_u = std::numeric_limits<double>::infinity();
    double tied_lo = std::numeric_limits<double>::infinity();  // F1 range spanned by the tied candidates
    double tied_hi = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < n; ++i) {
        if (power[i] - p_min > kTieRtol * power[i]) continue;
        if (!by_utilisation) return cand[i];
        const double u = utilisation(cand[i].F1, cand[i].F2, lo1, hi1, lo2, hi2);
        if (u < best_u) {
            best = cand[i];
            best_u = u;
        }
        tied_lo = std::min(tied_lo, cand[i].F1);
        tied_hi = std::max(tied_hi, cand[i].F1);
    }
    if (b != 0.0) {  // the balanced point F_i = b B_i / (eta1 B1 + eta2 B2), when between tied candidates
        const double bound1 = b > 0.0 ? hi1 : -lo1;
        const double bound2 = b > 0.0 ? hi2 : -lo2;
        const double scale = b / (eta1 * bound1 + eta2 * bound2);
        const double f1 = scale * bound1;
        if (tied_lo < f1 && f1 < tied_hi && utilisation(f1, scale * bound2, lo1, hi1, lo2, hi2) < best_u)
            best = Point{f1, scale * bound2};
    }
    return best;
}

Diagnostics fault_diagnostics() noexcept {
    Diagnostics d;
    for (double Diagnostics::*f : kDiagnosticFields) d.*f = kNan;
    d.F1 = d.F2 = 0.0;
    d.sensor_fault = 1.0;
    return d;
}

}  // namespace

const char* const kDiagnosticNames[kNumDiagnostics] = {
    "a_des", "a_pred", "case", "F1", "F2", "lo1", "hi1", "lo2", "hi2",
    "N1_pred", "N2_pred", "ratio1", "ratio2", "Fs1", "Fs2", "P_pred", "P_min", "sensor_fault"};

double Diagnostics::*const kDiagnosticFields[kNumDiagnostics] = {
    &Diagnostics::a_des,   &Diagnostics::a_pred,  &Diagnostics::case_code, &Diagnostics::F1,
    &Diagnostics::F2,      &Diagnostics::lo1,     &Diagnostics::hi1,       &Diagnostics::lo2,
    &Diagnostics::hi2,     &Diagnostics::N1_pred, &Diagnostics::N2_pred,   &Diagnostics::ratio1,
    &Diagnostics::ratio2,  &Diagnostics::Fs1,     &Diagnostics::Fs2,       &Diagnostics::P_pred,
    &Diagnostics::P_min,   &Diagnostics::sensor_fault};

const char* validate(const Model& p) noexcept {
    struct Bound {
        double value;
        bool inclusive;  // value == 0 allowed
        const char* message;
    };
    const Bound bounds[] = {
        {p.m, false, "m must be finite and > 0"},        {p.I, false, "I must be finite and > 0"},
        {p.r, false, "r must be finite and > 0"},        {p.L1, false, "L1 must be finite and > 0"},
        {p.L2, false, "L2 must be finite and > 0"},      {p.h1, false, "h1 must be finite and > 0"},
        {p.h2, false, "h2 must be finite and > 0"},      {p.K, false, "K must be finite and > 0"},
        {p.c, true, "c must be finite and >= 0"},        {p.Fsat1, false, "Fsat1 must be finite and > 0"},
        {p.Fsat2, false, "Fsat2 must be finite and > 0"}, {p.g, true, "g must be finite and >= 0"},
        {p.mu, false, "mu must be finite and > 0"},      {p.sf, false, "sf must be finite and > 0"},
        {p.Kp, true, "Kp must be finite and >= 0"},
    };
    for (const Bound& b : bounds) {
        const bool ok = std::isfinite(b.value) && (b.inclusive ? b.value >= 0.0 : b.value > 0.0);
        if (!ok) return b.message;
    }
    return nullptr;
}

// ---- DRTC -------------------------------------------------------------------------------------------------

Drtc::Drtc(const Model& p, TieBreak tie_break) noexcept
    : m_(p.m), g_(p.g), Kp_(p.Kp), r_(p.r), h1_(p.h1), h2_(p.h2), K_(p.K), c_(p.c), mu_(p.mu / p.sf),
      Fsat1_(p.Fsat1 / p.sf), Fsat2_(p.Fsat2 / p.sf), by_utilisation_(tie_break == TieBreak::utilisation) {}

Command Drtc::step(double vd, const Measurement& y) const noexcept {
    const WheelMeasurement& w1 = y.wheel[0];
    const WheelMeasurement& w2 = y.wheel[1];
    const double inputs[] = {vd, y.V_L, y.alpha, y.omega, w1.xi, w1.xi_dot, w1.gamma, w2.xi, w2.xi_dot, w2.gamma};
    for (double v : inputs)
        if (!std::isfinite(v)) return Command{0.0, 0.0, fault_diagnostics()};

    const bool c1 = w1.contact, c2 = w2.contact;
    const Wheel a = wheel_terms(w1, w1.gamma - y.alpha, K_, c_, m_, mu_, Fsat1_, h1_, vd, y.omega);
    const Wheel b2 = wheel_terms(w2, w2.gamma - y.alpha, K_, c_, m_, mu_, Fsat2_, h2_, vd, y.omega);
    double total = 0.0;  // drift_acceleration (30)
    if (a.cos_d > kCosMin) total += a.a0_term;
    if (b2.cos_d > kCosMin) total += b2.a0_term;
    const double a0 = -total / m_ - g_ * std::sin(y.alpha);
    const double a_des = Kp_ * (vd - y.V_L);

    double F1, F2, p_min = 0.0;
    Case which;
    if (!(c1 && c2)) {
        if (c1) {
            F1 = a.lo, F2 = 0.0, which = Case::front_lost;
        } else if (c2) {
            F1 = 0.0, F2 = b2.hi, which = Case::rear_lost;
        } else {
            F1 = 0.0, F2 = 0.0, which = Case::both_lost;
        }
    } else {
        const double b = a_des - a0;
        if (b < a.eta * a.lo + b2.eta * b2.lo) {
            F1 = a.lo, F2 = b2.lo, which = Case::vertex;
        } else if (b > a.eta * a.hi + b2.eta * b2.hi) {
            F1 = a.hi, F2 = b2.hi, which = Case::vertex;
        } else {
            const Point p = on_segment(b, a.eta, b2.eta, a.lo, a.hi, b2.lo, b2.hi, a.lam, b2.lam, by_utilisation_,
                                       p_min);
            F1 = p.F1, F2 = p.F2, which = Case::segment;
        }
    }
    const double power = a.lam * std::fabs(F1) + b2.lam * std::fabs(F2);
    if (which != Case::segment) p_min = power;
    // normal_force (7): nan for a singular contact, 0 without contact
    const double N1 = c1 ? (a.cos_d > kCosMin ? (a.Fs - F1 * a.sin_d) / a.cos_d : kNan) : 0.0;
    const double N2 = c2 ? (b2.cos_d > kCosMin ? (b2.Fs - F2 * b2.sin_d) / b2.cos_d : kNan) : 0.0;

    Command cmd;
    cmd.T1 = r_ * F1;
    cmd.T2 = r_ * F2;
    Diagnostics& d = cmd.diag;
    d.a_des = a_des;
    d.a_pred = a.eta * F1 + b2.eta * F2 + a0;
    d.case_code = static_cast<double>(static_cast<int>(which));
    d.F1 = F1;
    d.F2 = F2;
    d.lo1 = a.lo;
    d.hi1 = a.hi;
    d.lo2 = b2.lo;
    d.hi2 = b2.hi;
    d.N1_pred = N1;
    d.N2_pred = N2;
    d.ratio1 = friction_ratio(F1, N1);
    d.ratio2 = friction_ratio(F2, N2);
    d.Fs1 = a.Fs;
    d.Fs2 = b2.Fs;
    d.P_pred = power;
    d.P_min = p_min;
    d.sensor_fault = 0.0;
    return cmd;
}

// ---- TVC --------------------------------------------------------------------------------------------------

Tvc::Tvc(const Model& p) noexcept : half_m_(0.5 * p.m), g_(p.g), Kp_(p.Kp), r_(p.r) {}

Command Tvc::step(double vd, const Measurement& y) const noexcept {
    Command cmd;
    if (!std::isfinite(vd) || !std::isfinite(y.V_L) || !std::isfinite(y.alpha)) {
        cmd.T1 = cmd.T2 = 0.0;
        cmd.diag = fault_diagnostics();
        return cmd;
    }
    for (double Diagnostics::*f : kDiagnosticFields) cmd.diag.*f = kNan;
    const double a_des = Kp_ * (vd - y.V_L);
    const double force = half_m_ * (a_des + g_ * std::sin(y.alpha));
    const double torque = r_ * force;
    cmd.T1 = cmd.T2 = torque;
    cmd.diag.a_des = a_des;
    cmd.diag.F1 = cmd.diag.F2 = force;
    cmd.diag.sensor_fault = 0.0;
    return cmd;
}

}  // namespace her::control
