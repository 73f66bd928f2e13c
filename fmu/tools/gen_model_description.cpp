// Writes the FMU's modelDescription.xml from the value-reference table (src/variables.hpp), so that the
// XML and the glue's get/set switch come from the same rows. Built and run by CMake (no Python needed).
//
// usage: gen_model_description [--fmi 2|3] OUTPUT.xml SOURCE.cpp...   (sources relative to the FMU's sources/ folder)
//
// Before writing it checks the table: unique names, legal causality/variability/initial combinations
// (FMI 2.0 section 2.2.7), a start value exactly where one is required or allowed, every unit defined, and
// that each parameter's and input's start equals the default of the HerParams/TerrainSpec field it binds.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "fmu_base.hpp"  // log categories (header only)
#include "variables.hpp"

namespace {

using namespace her;
using namespace her::fmi;

/// A unit and its SI base-unit exponents (kg, m, s, A, rad).
struct Unit {
    const char* name;
    int kg, m, s, rad, A = 0;
};

constexpr Unit kUnits[] = {
    {"kg", 1, 0, 0, 0},    {"m", 0, 1, 0, 0},     {"s", 0, 0, 1, 0},     {"rad", 0, 0, 0, 1},
    {"N", 1, 1, -2, 0},    {"N.m", 1, 2, -2, 0},  {"N/m", 1, 0, -2, 0},  {"N.s/m", 1, 0, -1, 0},
    {"kg.m2", 1, 2, 0, 0}, {"m/s", 0, 1, -1, 0},  {"m/s2", 0, 1, -2, 0}, {"rad/s", 0, 0, -1, 1},
    {"W", 1, 2, -3, 0},    {"J", 1, 2, -2, 0},    {"1", 0, 0, 0, 0},    {"rad/s2", 0, 0, -2, 1},
    {"A", 0, 0, 0, 0, 1},  {"V", 1, 2, -3, 0, -1}, {"Ohm", 1, 2, -3, 0, -2}, {"H", 1, 2, -2, 0, -2},
    {"N.m/A", 1, 2, -2, 0, -1},
};

std::string xml_escape(const std::string& s) {
    std::string out;
    for (char c : s) {
        switch (c) {
            case '&': out += "&amp;"; break;
            case '<': out += "&lt;"; break;
            case '>': out += "&gt;"; break;
            case '"': out += "&quot;"; break;
            case '\'': out += "&apos;"; break;
            default: out += c;
        }
    }
    return out;
}

/// FMI 2.0 table of legal (causality, variability, initial) combinations for the causalities we use;
/// Initial::none stands for "initial must not be given" (inputs).
bool legal(Causality c, Variability v, Initial i) {
    switch (c) {
        case Causality::parameter:
            return (v == Variability::fixed || v == Variability::tunable) && i == Initial::exact;
        case Causality::calculatedParameter:
            return (v == Variability::fixed || v == Variability::tunable) &&
                   (i == Initial::calculated || i == Initial::approx);
        case Causality::input:
            return (v == Variability::discrete || v == Variability::continuous) && i == Initial::none;
        case Causality::output:
            if (v == Variability::constant) return i == Initial::exact;
            return (v == Variability::discrete || v == Variability::continuous) && i != Initial::none;
        case Causality::independent:
            return false;  // only kTimeVariable, outside the table
        case Causality::local:
            if (v == Variability::constant) return i == Initial::exact;
            if (v == Variability::fixed || v == Variability::tunable)
                return i == Initial::calculated || i == Initial::approx;
            return i != Initial::none;
    }
    return false;
}

/// Checks that the start text of row v equals the default of its binding; appends problems.
void check_start(const VarInfo& v, Bindings& b, std::vector<std::string>& problems) {
    const std::string start = v.start;
    visit_variable(v.vr, b, [&](auto&& x) {
        using T = std::decay_t<decltype(x)>;
        bool same = false;
        std::ostringstream have;
        if constexpr (std::is_same_v<T, double>) {
            char* end = nullptr;
            const double parsed = std::strtod(start.c_str(), &end);
            same = !start.empty() && *end == '\0' && parsed == x;
            have.precision(17);
            have << x;
        } else if constexpr (std::is_same_v<T, int> || std::is_same_v<T, TerrainKind>) {
            same = start == std::to_string(static_cast<int>(x));
            have << static_cast<int>(x);
        } else if constexpr (std::is_same_v<T, bool>) {
            same = start == (x ? "true" : "false");
            have << (x ? "true" : "false");
        } else if constexpr (std::is_same_v<T, std::string>) {
            same = start == x;
            have << '"' << x << '"';
        } else {
            have << "(no binding)";
        }
        if (!same)
            problems.push_back(std::string(v.name) + ": start \"" + start + "\" differs from the plant default " +
                               have.str());
        return 0;
    });
}

std::vector<std::string> check_table() {
    std::vector<std::string> problems;
    std::set<std::string> names, units;
    for (const Unit& u : kUnits) units.insert(u.name);
    HerParams params;
    TerrainSpec terrain;
    double torque[2] = {0.0, 0.0};
    HerOutputs outputs;
    const double F_hold = 0.0;
    Bindings b{&params, &terrain, torque, &outputs, &F_hold};
    for (const VarInfo& v : kVariables) {
        const std::string name = v.name;
        if (!names.insert(name).second) problems.push_back(name + ": duplicate name");
        if (!legal(v.causality, v.variability, v.initial))
            problems.push_back(name + ": illegal combination causality=" + str(v.causality) +
                               " variability=" + str(v.variability) + " initial=" + str(v.initial));
        if (v.type != VarType::Real && v.variability == Variability::continuous)
            problems.push_back(name + ": only Real variables can be continuous");
        if (*v.unit && v.type != VarType::Real) problems.push_back(name + ": only Real variables have a unit");
        if (*v.unit && !units.count(v.unit)) problems.push_back(name + ": unit " + v.unit + " is not defined");
        const bool needs_start = v.initial == Initial::exact || v.initial == Initial::approx ||
                                 v.causality == Causality::input;
        if (needs_start) check_start(v, b, problems);
        else if (*v.start) problems.push_back(name + ": initial=calculated must not have a start value");
        const bool event = v.vr >= kFirstEventVr && v.vr < kFirstEventVr + kNumEventIndicators;
        if (v.causality == Causality::local && derivative_index(v.vr) < 0 && !event)
            problems.push_back(name + ": a local that is neither a state derivative (HER_STATES) nor an event "
                                      "indicator");
        if (event && std::strncmp(v.name, "event.", 6) != 0)
            problems.push_back(name + ": an event indicator row must be named event.*");
    }
    if (std::strcmp(kVariables[kTerrainKindVr].name, "terrain.kind") != 0)
        problems.push_back("kTerrainKindVr is not the row of terrain.kind");
    for (std::size_t i = 0; i < kNumStates; ++i)
        if (kVariables[kStateVr[i]].initial == Initial::none || kVariables[kDerivativeVr[i]].initial == Initial::none)
            problems.push_back(std::string(kVariables[kDerivativeVr[i]].name) + ": states and derivatives need initial");
    return problems;
}

void write_start(std::ostream& o, const VarInfo& v) {
    const bool has_start = v.initial == Initial::exact || v.initial == Initial::approx || v.causality == Causality::input;
    if (has_start) o << " start=\"" << xml_escape(v.start) << '"';
}

void write_units_and_categories(std::ostream& o) {
    o << "  <UnitDefinitions>\n";
    for (const Unit& u : kUnits) {
        o << "    <Unit name=\"" << xml_escape(u.name) << "\"><BaseUnit";
        if (u.kg) o << " kg=\"" << u.kg << '"';
        if (u.m) o << " m=\"" << u.m << '"';
        if (u.s) o << " s=\"" << u.s << '"';
        if (u.A) o << " A=\"" << u.A << '"';
        if (u.rad) o << " rad=\"" << u.rad << '"';
        o << "/></Unit>\n";
    }
    o << "  </UnitDefinitions>\n\n";

    o << "  <LogCategories>\n";
    for (std::size_t i = 0; i < kNumLogCategories; ++i)
        o << "    <Category name=\"" << kLogCategoryNames[i] << "\" description=\""
          << xml_escape(kLogCategoryDescriptions[i]) << "\"/>\n";
    o << "  </LogCategories>\n\n";

}

void write_xml(std::ostream& o, const std::vector<std::string>& sources) {
    o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
    o << "<!-- Generated by fmu/tools/gen_model_description.cpp from fmu/src/variables.hpp. Do not edit. -->\n";
    o << "<fmiModelDescription\n"
      << "  fmiVersion=\"2.0\"\n"
      << "  modelName=\"" << kModelName << "\"\n"
      << "  guid=\"" << kGuid << "\"\n"
      << "  description=\"" << xml_escape(kModelDescription) << "\"\n"
      << "  generationTool=\"HER gen_model_description (CMake)\"\n"
      << "  variableNamingConvention=\"structured\"\n"
      << "  numberOfEventIndicators=\"" << kNumEventIndicators << "\">\n\n";

    // Model Exchange and Co-Simulation interfaces: one binary, the same variables and sources.
    o << "  <ModelExchange\n"
      << "    modelIdentifier=\"HER\"\n"
      << "    completedIntegratorStepNotNeeded=\"false\"\n"
      << "    canGetAndSetFMUstate=\"true\"\n"
      << "    canSerializeFMUstate=\"true\"\n"
      << "    canNotUseMemoryManagementFunctions=\"true\"\n"
      << "    canBeInstantiatedOnlyOncePerProcess=\"false\"\n"
      << "    providesDirectionalDerivative=\"true\">\n"
      << "    <SourceFiles>\n";
    for (const std::string& s : sources) o << "      <File name=\"" << xml_escape(s) << "\"/>\n";
    o << "    </SourceFiles>\n"
      << "  </ModelExchange>\n\n";
    o << "  <CoSimulation\n"
      << "    modelIdentifier=\"HER\"\n"
      << "    canHandleVariableCommunicationStepSize=\"true\"\n"
      << "    canInterpolateInputs=\"true\"\n"
      << "    canGetAndSetFMUstate=\"true\"\n"
      << "    canSerializeFMUstate=\"true\"\n"
      << "    canNotUseMemoryManagementFunctions=\"true\"\n"
      << "    canBeInstantiatedOnlyOncePerProcess=\"false\">\n"
      << "    <SourceFiles>\n";
    for (const std::string& s : sources) o << "      <File name=\"" << xml_escape(s) << "\"/>\n";
    o << "    </SourceFiles>\n"
      << "  </CoSimulation>\n\n";

    write_units_and_categories(o);

    o << "  <DefaultExperiment startTime=\"0\" stopTime=\"6\" stepSize=\"0.001\"/>\n\n";

    o << "  <ModelVariables>\n";
    for (const VarInfo& v : kVariables) {
        o << "    <!-- index " << v.vr + 1 << " -->\n";
        o << "    <ScalarVariable name=\"" << xml_escape(v.name) << "\" valueReference=\"" << v.vr << '"'
          << " description=\"" << xml_escape(v.description) << '"' << " causality=\"" << str(v.causality) << '"'
          << " variability=\"" << str(v.variability) << '"';
        if (v.initial != Initial::none) o << " initial=\"" << str(v.initial) << '"';
        o << ">\n      <" << str(v.type);
        if (v.type == VarType::Real && *v.unit) o << " unit=\"" << xml_escape(v.unit) << '"';
        if (const int i = derivative_index(v.vr); i >= 0) o << " derivative=\"" << kStateVr[i] + 1 << '"';
        write_start(o, v);
        o << "/>\n    </ScalarVariable>\n";
    }
    o << "  </ModelVariables>\n\n";

    o << "  <ModelStructure>\n    <Outputs>\n";
    for (const VarInfo& v : kVariables)
        if (v.causality == Causality::output) o << "      <Unknown index=\"" << v.vr + 1 << "\"/>\n";
    o << "    </Outputs>\n    <Derivatives>\n";
    for (std::size_t i = 0; i < kNumStates; ++i) o << "      <Unknown index=\"" << kDerivativeVr[i] + 1 << "\"/>\n";
    o << "    </Derivatives>\n    <InitialUnknowns>\n";
    // FMI 2.0: outputs with initial approx/calculated, all calculated parameters, and the continuous states and
    // state derivatives with initial approx/calculated, by ascending index.
    for (const VarInfo& v : kVariables) {
        const bool computed = v.initial == Initial::approx || v.initial == Initial::calculated;
        const bool unknown = v.causality == Causality::calculatedParameter ||
                             (v.causality == Causality::output && computed) ||
                             ((state_index(v.vr) >= 0 || derivative_index(v.vr) >= 0) && computed);
        if (unknown) o << "      <Unknown index=\"" << v.vr + 1 << "\"/>\n";
    }
    o << "    </InitialUnknowns>\n  </ModelStructure>\n\n";
    o << "</fmiModelDescription>\n";
}


/// FMI 3.0 type name of a table type: Real -> Float64, Integer -> Int32.
const char* fmi3_type(VarType t) {
    switch (t) {
        case VarType::Real: return "Float64";
        case VarType::Integer: return "Int32";
        case VarType::Boolean: return "Boolean";
        case VarType::String: return "String";
    }
    return "";
}

void write_xml3(std::ostream& o, const std::vector<std::string>& sources) {
    (void)sources;  // FMI 3.0 has no SourceFiles element; sources/CMakeLists.txt lists them
    o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
    o << "<!-- Generated by fmu/tools/gen_model_description.cpp from fmu/src/variables.hpp. Do not edit. -->\n";
    o << "<fmiModelDescription\n"
      << "  fmiVersion=\"3.0\"\n"
      << "  modelName=\"" << kModelName << "\"\n"
      << "  instantiationToken=\"" << kInstantiationToken << "\"\n"
      << "  description=\"" << xml_escape(kModelDescription3) << "\"\n"
      << "  generationTool=\"HER gen_model_description (CMake)\"\n"
      << "  variableNamingConvention=\"structured\">\n\n";
    o << "  <ModelExchange\n"
      << "    modelIdentifier=\"HER\"\n"
      << "    needsCompletedIntegratorStep=\"true\"\n"
      << "    canGetAndSetFMUState=\"true\"\n"
      << "    canSerializeFMUState=\"true\"\n"
      << "    canBeInstantiatedOnlyOncePerProcess=\"false\"\n"
      << "    providesDirectionalDerivatives=\"true\"\n"
      << "    providesAdjointDerivatives=\"true\"/>\n\n";
    o << "  <CoSimulation\n"
      << "    modelIdentifier=\"HER\"\n"
      << "    canHandleVariableCommunicationStepSize=\"true\"\n"
      << "    canGetAndSetFMUState=\"true\"\n"
      << "    canSerializeFMUState=\"true\"\n"
      << "    canBeInstantiatedOnlyOncePerProcess=\"false\"\n"
      << "    hasEventMode=\"false\"\n"
      << "    canReturnEarlyAfterIntermediateUpdate=\"false\"\n"
      << "    providesIntermediateUpdate=\"false\"/>\n\n";
    write_units_and_categories(o);
    o << "  <DefaultExperiment startTime=\"0\" stopTime=\"6\" stepSize=\"0.001\"/>\n\n";

    o << "  <ModelVariables>\n";
    o << "    <Float64 name=\"" << kTimeVariable.name << "\" valueReference=\"" << kTimeVr << "\" description=\""
      << kTimeVariable.description << "\" causality=\"independent\" variability=\"continuous\" unit=\""
      << kTimeVariable.unit << "\"/>\n";
    for (const VarInfo& v : kVariables) {
        o << "    <" << fmi3_type(v.type) << " name=\"" << xml_escape(v.name) << "\" valueReference=\"" << v.vr << '"'
          << " description=\"" << xml_escape(v.description) << '"' << " causality=\"" << str(v.causality) << '"'
          << " variability=\"" << str(v.variability) << '"';
        if (v.initial != Initial::none) o << " initial=\"" << str(v.initial) << '"';
        if (v.type == VarType::Real && *v.unit) o << " unit=\"" << xml_escape(v.unit) << '"';
        if (const int i = derivative_index(v.vr); i >= 0) o << " derivative=\"" << kStateVr[i] << '"';
        if (v.vr == kTerrainKindVr) o << " min=\"1\" max=\"3\"";
        const bool has_start = v.initial == Initial::exact || v.initial == Initial::approx ||
                               v.causality == Causality::input;
        if (v.type == VarType::String) {
            o << ">\n";
            if (has_start) o << "      <Start value=\"" << xml_escape(v.start) << "\"/>\n";
            o << "    </String>\n";
        } else {
            if (has_start) o << " start=\"" << xml_escape(v.start) << '"';
            o << "/>\n";
        }
    }
    o << "  </ModelVariables>\n\n";

    o << "  <ModelStructure>\n";
    for (const VarInfo& v : kVariables)
        if (v.causality == Causality::output) o << "    <Output valueReference=\"" << v.vr << "\"/>\n";
    for (std::size_t i = 0; i < kNumStates; ++i)
        o << "    <ContinuousStateDerivative valueReference=\"" << kDerivativeVr[i] << "\"/>\n";
    for (const VarInfo& v : kVariables) {
        const bool computed = v.initial == Initial::approx || v.initial == Initial::calculated;
        const bool unknown = v.causality == Causality::calculatedParameter ||
                             (v.causality == Causality::output && computed) ||
                             ((state_index(v.vr) >= 0 || derivative_index(v.vr) >= 0) && computed);
        if (unknown) o << "    <InitialUnknown valueReference=\"" << v.vr << "\"/>\n";
    }
    for (int i = 0; i < kNumEventIndicators; ++i)
        o << "    <EventIndicator valueReference=\"" << kFirstEventVr + static_cast<std::uint32_t>(i) << "\"/>\n";
    o << "  </ModelStructure>\n\n";
    o << "</fmiModelDescription>\n";
}

}  // namespace

int main(int argc, char** argv) {
    const char* usage = "usage: gen_model_description [--fmi 2|3] OUTPUT.xml SOURCE.cpp...\n";
    int first = 1, version = 2;
    if (argc > 2 && std::strcmp(argv[1], "--fmi") == 0) {
        version = std::atoi(argv[2]);
        first = 3;
    }
    if (argc <= first || (version != 2 && version != 3)) {
        std::cerr << usage;
        return 2;
    }
    const std::vector<std::string> problems = check_table();
    if (!problems.empty()) {
        for (const std::string& p : problems) std::cerr << "variables.hpp: " << p << '\n';
        return 1;
    }
    std::vector<std::string> sources(argv + first + 1, argv + argc);
    std::ostringstream xml;
    if (version == 2) write_xml(xml, sources);
    else write_xml3(xml, sources);
    const std::string path = argv[first];
    const std::string tmp = path + ".tmp";
    {
        std::ofstream out(tmp, std::ios::binary);
        out << xml.str();
        if (!out) {
            std::cerr << "cannot write " << tmp << '\n';
            return 1;
        }
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        std::cerr << "cannot rename " << tmp << " to " << path << '\n';
        return 1;
    }
    return 0;
}
