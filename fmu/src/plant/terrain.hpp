// Terrain profile y = f(x) on a uniform grid and its centers curve g(x): the path of a wheel
// centre of radius r rolling on it (upper envelope of the radius-r circles around the terrain points).
// Frames: global x forward, y up; metres.
#pragma once

#include <string>
#include <vector>

namespace her {

enum class TerrainKind : int { Slope = 1, Sine = 2, Table = 3 };

/// What the terrain is: y = slope x + amplitude sin(2 pi x / wavelength + phase), or a CSV table.
struct TerrainSpec {
    TerrainKind kind = TerrainKind::Slope;
    double slope = 0.0;            ///< dy/dx of the linear part (Slope, Sine)
    double amplitude_m = 0.0;      ///< sine amplitude (Sine)
    double wavelength_m = 1.0;     ///< sine wavelength (Sine)
    double phase_rad = 0.0;        ///< sine phase (Sine)
    double x_min_m = -20.0;        ///< sampled range of an analytic terrain
    double x_max_m = 200.0;
    double dx_m = 0.005;           ///< grid spacing of an analytic terrain
    std::string file;              ///< CSV "x,y" or "x,y,mu" at constant spacing (Table); relative paths: resources folder
};

/// Checks what can be checked of a terrain spec without building it (the kind); "" or what is wrong.
std::string validate(const TerrainSpec& spec);

/// Sampled terrain and centers curve with O(1) cubic-Hermite lookup of g and g'; optionally a friction
/// coefficient per sample (third table column "mu"), linearly interpolated.
class Terrain {
public:
    /// Samples or reads the terrain and builds g for wheel radius r. Returns "" or what is wrong and where.
    std::string build(const TerrainSpec& spec, double wheel_radius_m, const std::string& resource_dir);

    /// Centers-curve height g(x) and slope g'(x); returns false outside the valid range.
    bool centers(double x_m, double& g_m, double& dg) const;
    /// Terrain height f(x) (linear interpolation of the samples); false outside the range.
    bool height(double x_m, double& y_m) const;
    /// True when the table carried a mu column.
    bool has_friction() const { return !mu_.empty(); }
    /// Friction coefficient at x (linear interpolation of the samples, clamped to the end samples);
    /// `fallback` when the terrain has no mu column.
    double friction(double x_m, double fallback) const;

    /// Range where the centers curve is valid (a wheel radius inside the sampled range).
    double x_lo() const { return x_lo_; }
    double x_hi() const { return x_hi_; }
    double dx() const { return dx_; }
    std::size_t size() const { return y_.size(); }

private:
    double x0_ = 0.0, dx_ = 0.0, x_lo_ = 0.0, x_hi_ = 0.0;
    std::vector<double> y_, g_, dg_, mu_;
};

}  // namespace her
