// Terrain sampling / CSV reading and the centers curve (MODEL.md, "Terrain and centers curve").
#include "terrain.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>

namespace her {
namespace {

constexpr double kTwoPi = 6.283185307179586476925;

bool is_absolute(const std::string& path) { return !path.empty() && path[0] == '/'; }

std::string join(const std::string& dir, const std::string& file) {
    if (dir.empty() || is_absolute(file)) return file;
    return dir.back() == '/' ? dir + file : dir + "/" + file;
}

/// Parses "x,y" or "x,y,mu" (separator ',' or ';'); returns the count of numbers read (0 when the line does
/// not start with two numbers; a third field that is not a number is ignored: count 2).
int parse_row(const std::string& line, double& x, double& y, double& mu) {
    const char* s = line.c_str();
    char* end = nullptr;
    x = std::strtod(s, &end);
    if (end == s) return 0;
    while (*end == ' ' || *end == '\t') ++end;
    if (*end != ',' && *end != ';') return 0;
    const char* s2 = end + 1;
    y = std::strtod(s2, &end);
    if (end == s2) return 0;
    while (*end == ' ' || *end == '\t') ++end;
    if (*end != ',' && *end != ';') return 2;
    const char* s3 = end + 1;
    mu = std::strtod(s3, &end);
    return end == s3 ? 2 : 3;
}

std::string read_table(const std::string& path, double& x0, double& dx, std::vector<double>& y,
                       std::vector<double>& mu) {
    std::ifstream in(path);
    if (!in) return "terrain file '" + path + "' cannot be opened";
    std::string line;
    std::size_t lineno = 0, rows = 0, first_row_line = 0;
    double x_prev = 0.0, x_first = 0.0;
    bool header_allowed = true, with_mu = false;
    while (std::getline(in, line)) {
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty() || line[0] == '#') continue;
        double x = 0.0, v = 0.0, m = 0.0;
        const int cols = parse_row(line, x, v, m);
        if (cols == 0) {
            if (header_allowed) { header_allowed = false; continue; }
            return "terrain file '" + path + "' line " + std::to_string(lineno) + ": expected 'x,y' or 'x,y,mu', got '" +
                   line.substr(0, 60) + "'";
        }
        header_allowed = false;
        if (rows == 0) {
            with_mu = cols == 3;
            first_row_line = lineno;
        } else if ((cols == 3) != with_mu) {
            return "terrain file '" + path + "' line " + std::to_string(lineno) + ": has " + std::to_string(cols) +
                   " columns but line " + std::to_string(first_row_line) + " has " + (with_mu ? "3" : "2") +
                   " (the mu column must be given on every row or on none)";
        }
        if (!std::isfinite(x) || !std::isfinite(v))
            return "terrain file '" + path + "' line " + std::to_string(lineno) + ": value is not finite";
        if (with_mu && !(m > 0.0 && std::isfinite(m)))
            return "terrain file '" + path + "' line " + std::to_string(lineno) + ": mu must be finite and > 0, got '" +
                   line.substr(0, 60) + "'";
        if (rows == 0) {
            x_first = x;
        } else if (rows == 1) {
            dx = x - x_prev;
            if (!(dx > 0.0))
                return "terrain file '" + path + "' line " + std::to_string(lineno) + ": x is not increasing";
        } else {
            const double expect = x_first + static_cast<double>(rows) * dx;
            if (std::fabs(x - expect) > 1e-6 * dx + 1e-12 * std::fabs(x))
                return "terrain file '" + path + "' line " + std::to_string(lineno) +
                       ": spacing is not constant (x = " + std::to_string(x) + ", expected " +
                       std::to_string(expect) + ")";
        }
        x_prev = x;
        y.push_back(v);
        if (with_mu) mu.push_back(m);
        ++rows;
    }
    x0 = x_first;
    return "";
}

}  // namespace

std::string validate(const TerrainSpec& spec) {
    switch (spec.kind) {
        case TerrainKind::Slope: case TerrainKind::Sine: case TerrainKind::Table: return "";
    }
    return "terrain.kind = " + std::to_string(static_cast<int>(spec.kind)) +
           " is not a terrain kind (1 slope, 2 sine, 3 table)";
}

std::string Terrain::build(const TerrainSpec& spec, double r, const std::string& resource_dir) {
    y_.clear();
    g_.clear();
    dg_.clear();
    mu_.clear();
    if (!(r > 0.0) || !std::isfinite(r)) return "wheel radius must be positive";
    if (spec.kind == TerrainKind::Table) {
        if (spec.file.empty()) return "terrain.kind is table (3) but terrain.file is empty";
        const std::string err = read_table(join(resource_dir, spec.file), x0_, dx_, y_, mu_);
        if (!err.empty()) return err;
    } else if (spec.kind == TerrainKind::Slope || spec.kind == TerrainKind::Sine) {
        if (!std::isfinite(spec.slope)) return "terrain.slope must be finite";
        if (!(spec.dx_m > 0.0) || !std::isfinite(spec.dx_m)) return "terrain.dx must be positive";
        if (!std::isfinite(spec.x_min_m) || !std::isfinite(spec.x_max_m) || !(spec.x_max_m > spec.x_min_m))
            return "terrain.x_max must be greater than terrain.x_min";
        const bool sine = spec.kind == TerrainKind::Sine;
        if (sine && (!(spec.wavelength_m > 0.0) || !std::isfinite(spec.wavelength_m)))
            return "terrain.wavelength must be positive";
        if (sine && (!std::isfinite(spec.amplitude_m) || !std::isfinite(spec.phase_rad)))
            return "terrain.amplitude and terrain.phase must be finite";
        const double n_real = std::floor((spec.x_max_m - spec.x_min_m) / spec.dx_m) + 1.0;
        if (n_real > 5e7) return "terrain grid too large (more than 5e7 points): raise terrain.dx";
        const auto n = static_cast<std::size_t>(n_real);
        x0_ = spec.x_min_m;
        dx_ = spec.dx_m;
        y_.resize(n);
        for (std::size_t k = 0; k < n; ++k) {
            const double x = x0_ + static_cast<double>(k) * dx_;
            y_[k] = spec.slope * x + (sine ? spec.amplitude_m * std::sin(kTwoPi * x / spec.wavelength_m + spec.phase_rad) : 0.0);
        }
    } else {
        return "terrain.kind must be 1 (slope), 2 (sine) or 3 (table)";
    }
    if (dx_ > 0.25 * r) return "terrain spacing " + std::to_string(dx_) + " m is too coarse for wheel radius " +
                               std::to_string(r) + " m (need dx <= r/4)";
    // Window half-width in samples, checked as a double first: a huge r (1e17 m) overflowed the size_t
    // cast and 2 m + 8, and the envelope loop then ran with wrapped indices (UB, caught by UBSan).
    const double m_real = std::ceil(r / dx_);
    const std::size_t n = y_.size();
    if (!(2.0 * m_real + 8.0 <= static_cast<double>(n)))
        return "terrain has " + std::to_string(n) + " points: too short for a wheel of radius " + std::to_string(r) +
               " m (need at least " + std::to_string(2.0 * m_real + 8.0) + ")";
    const auto m = static_cast<std::size_t>(m_real);
    // Upper envelope of the radius-r circles around every sample (valid where the full window exists).
    g_.assign(n, 0.0);
    dg_.assign(n, 0.0);
    const double r2 = r * r;
    for (std::size_t k = m; k + m < n; ++k) {
        double best = y_[k] + r;
        for (std::size_t j = k - m; j <= k + m; ++j) {
            const double u = static_cast<double>(static_cast<long>(j) - static_cast<long>(k)) * dx_;
            const double w = r2 - u * u;
            if (w <= 0.0) continue;
            const double c = y_[j] + std::sqrt(w);
            if (c > best) best = c;
        }
        g_[k] = best;
    }
    for (std::size_t k = m + 1; k + m + 1 < n; ++k) dg_[k] = (g_[k + 1] - g_[k - 1]) / (2.0 * dx_);
    x_lo_ = x0_ + static_cast<double>(m + 1) * dx_;
    x_hi_ = x0_ + static_cast<double>(n - m - 2) * dx_;
    return "";
}

bool Terrain::centers(double x, double& g, double& dg) const {
    if (!(x >= x_lo_ && x <= x_hi_)) return false;
    const double u = (x - x0_) / dx_;
    auto k = static_cast<std::size_t>(u);
    if (k + 1 >= g_.size()) k = g_.size() - 2;
    const double t = u - static_cast<double>(k);
    const double t2 = t * t, t3 = t2 * t;
    const double g0 = g_[k], g1 = g_[k + 1], m0 = dg_[k] * dx_, m1 = dg_[k + 1] * dx_;
    g = (2 * t3 - 3 * t2 + 1) * g0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * g1 + (t3 - t2) * m1;
    dg = ((6 * t2 - 6 * t) * g0 + (3 * t2 - 4 * t + 1) * m0 + (-6 * t2 + 6 * t) * g1 + (3 * t2 - 2 * t) * m1) / dx_;
    return true;
}

bool Terrain::height(double x, double& y) const {
    if (y_.size() < 2) return false;
    const double u = (x - x0_) / dx_;
    if (!(u >= 0.0 && u <= static_cast<double>(y_.size() - 1))) return false;
    auto k = static_cast<std::size_t>(u);
    if (k + 1 >= y_.size()) k = y_.size() - 2;
    const double t = u - static_cast<double>(k);
    y = (1.0 - t) * y_[k] + t * y_[k + 1];
    return true;
}

double Terrain::friction(double x, double fallback) const {
    if (mu_.size() < 2) return fallback;
    const double u = (x - x0_) / dx_;
    if (!(u > 0.0)) return mu_.front();  // also NaN
    if (u >= static_cast<double>(mu_.size() - 1)) return mu_.back();
    const auto k = static_cast<std::size_t>(u);
    const double t = u - static_cast<double>(k);
    return (1.0 - t) * mu_[k] + t * mu_[k + 1];
}

}  // namespace her
