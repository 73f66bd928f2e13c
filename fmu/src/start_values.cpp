// Parameter defaults from resources/start_values.txt. her-cosim export-ssp writes this file into its
// copy of HER.fmu, with that copy's modelDescription start values rewritten to the same values, so an
// importer that ignores the SSP's ParameterBindings still runs the exported scenario, and the start
// values the description declares are what the binary uses (the FMI contract). Without the file
// (every HER.fmu the build makes) nothing changes.
#include "start_values.hpp"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include "instance.hpp"

namespace her::fmi {

namespace {

std::string trim(const std::string& s) {
    const auto b = s.find_first_not_of(" \t\r");
    if (b == std::string::npos) return "";
    return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

const VarInfo* parameter(const std::string& name) {
    for (const VarInfo& v : kVariables)
        if (name == v.name) return v.causality == Causality::parameter ? &v : nullptr;
    return nullptr;
}

/// Sets one parameter from its text; "" or why the text is not a value of its type (or was refused).
std::string set_from_text(Instance& in, const VarInfo& v, const std::string& text) {
    constexpr const char* fn = "start_values.txt";
    const ValueRef vr = v.vr;
    char* end = nullptr;
    errno = 0;
    Status s = kOK;
    if (v.type == VarType::Real) {
        const double x = std::strtod(text.c_str(), &end);
        if (text.empty() || *end != '\0' || errno != 0) return "not a number: '" + text + "'";
        s = in.set<VarType::Real, double>(&vr, 1, &x, fn);
    } else if (v.type == VarType::Integer) {
        const long x = std::strtol(text.c_str(), &end, 10);
        if (text.empty() || *end != '\0' || errno != 0) return "not an integer: '" + text + "'";
        const int i = static_cast<int>(x);
        s = in.set<VarType::Integer, int>(&vr, 1, &i, fn);
    } else if (v.type == VarType::Boolean) {
        if (text != "true" && text != "false") return "not true or false: '" + text + "'";
        const bool b = text == "true";
        s = in.set<VarType::Boolean, bool>(&vr, 1, &b, fn);
    } else {
        const char* c = text.c_str();
        s = in.set<VarType::String, const char*>(&vr, 1, &c, fn);
    }
    return s == kOK ? "" : "the FMU refused the value '" + text + "'";
}

}  // namespace

std::string apply_start_values(Instance& in, const std::string& resource_dir) {
    if (resource_dir.empty()) return "";
    std::ifstream file(resource_dir + "/" + kStartValuesFile);
    if (!file) return "";  // no file: the built-in defaults
    std::string raw;
    for (int line = 1; std::getline(file, raw); ++line) {
        const std::string text = trim(raw);
        if (text.empty() || text[0] == '#') continue;
        const auto eq = text.find('=');
        const std::string where = std::string(kStartValuesFile) + " line " + std::to_string(line) + ": ";
        if (eq == std::string::npos) return where + "expected NAME = VALUE";
        const std::string name = trim(text.substr(0, eq));
        const VarInfo* v = parameter(name);
        if (v == nullptr) return where + "'" + name + "' is not a parameter of this FMU";
        const std::string bad = set_from_text(in, *v, trim(text.substr(eq + 1)));
        if (!bad.empty()) return where + name + ": " + bad;
    }
    return "";
}

}  // namespace her::fmi
