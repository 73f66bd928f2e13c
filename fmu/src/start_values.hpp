// Start values read from the FMU's resources (her-cosim export-ssp): see start_values.cpp.
#pragma once

#include <string>

namespace her::fmi {

class Instance;

/// Name of the optional resource file of `name = value` lines that sets parameter defaults.
inline constexpr const char* kStartValuesFile = "start_values.txt";

/// Sets each parameter named in `<resource_dir>/start_values.txt`, when that file exists, through the
/// instance's typed setter. Returns "" or the first problem (line number and why).
std::string apply_start_values(Instance& in, const std::string& resource_dir);

}  // namespace her::fmi
