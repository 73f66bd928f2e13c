// her-hil: the native bench loop. A plant FMU (HER) and a controller FMU (HERControl) at a fixed step,
// coupled Gauss-Seidel exactly as `her-cosim run` couples them, through the FMI 2.0 C API only: each binary
// is dlopen()ed from its extracted FMU folder and driven with fmi2Instantiate ... fmi2DoStep, the calls a
// HIL bench makes. No Python, no allocation and no I/O inside the loop; results are written after it.
//
//   her-hil CONFIG [KEY=VALUE ...]        (docs/hil.md; `her-cosim hil` writes CONFIG and runs this)
//   her-hil --batch [KEY=VALUE ...]       many runs in one process (sweeps): reads one CONFIG path per line on
//                                         stdin and prints one JSON line per run, flushed; a run that fails prints
//                                         {"error": "<the one-line message>"} and the next one goes on. EOF ends.
//                                         A run whose plant configuration (folder, binary, plant.* keys and the
//                                         version of a file they name, stop_time) is one of the last 4 runs' restores that plant's FMU state taken after
//                                         its initialization (fmi2SetFMUstate) instead of instantiating it again:
//                                         the terrain and the static equilibrium are not rebuilt, the results
//                                         are the same bit for bit (reuse_plant = 0 turns this off).
//
// CONFIG holds KEY = VALUE lines (# comments); the same keys on the command line override it:
//   plant = DIR            extracted plant FMU (modelDescription.xml, binaries/<platform>/<id>.so)
//   controller = DIR       extracted controller FMU
//   plant_binary = FILE    optional: the plant's shared library (default DIR/binaries/<platform>/<id>.so)
//   controller_binary = FILE
//   h = 0.001              communication step, s
//   t_end = 6              stop time, s (the run also ends when the plant discards a step: flip, end of terrain)
//   stop_time = S          optional: passed to fmi2SetupExperiment of both FMUs (stopTimeDefined)
//   realtime = 0|1         pace each step start on CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME);
//                          with 1 also mlockall and SCHED_FIFO (priority rt_priority) where permitted
//   rt_priority = 80       SCHED_FIFO priority
//   spin_us = 300          paced: sleep until spin_us before the due time, then spin on the clock
//   out = FILE.csv         write every step: time, the plant's outputs (Real, then Boolean as 0/1), T1, T2,
//                          ctrl.<diag> (the columns of `her-cosim run --out`)
//   out_npy = FILE.npy     the same table as a NumPy .npy file (float64, rows x columns; the column names are
//                          the JSON's "columns"): no text formatting, for sweeps that compute metrics in Python
//   diag = a,b,...         controller outputs ctrl.<name> to record (default: every ctrl.* output)
//   record = a,b,...       plant outputs to record (default: every one), in the model description's order;
//                          time, T1 and T2 are always recorded
//   timing = 0|1           measure each step's execution time (default 1; exec_* are null with 0; paced runs
//                          always measure)
//   reuse_plant = 0|1      --batch: reuse the plant instance of a recent run with the same plant
//                          configuration (default 1)
//   plant.NAME = VALUE     a plant parameter (or input start) by name; the type comes from its model description
//   controller.NAME = VALUE  a controller parameter or input by name (law, tie_break, mu, Vd, ...)
// Connections: every controller input that is a plant output is fed from it; the controller's T1 and T2
// outputs drive the plant's T1 and T2 inputs.
//
// stdout: one JSON object: end_reason, t_end (s, the last recorded time), steps, wall_s (loop wall time),
// real_time_factor (simulated / wall time), cpu_s and real_time_factor_cpu (the same over the process's CPU
// time: what the loop costs without the time the OS gave to others), timing {exec_* per-step execution
// time, jitter_* step-start lateness (paced), p50/p99/p999/max/mean in us, overruns}, rt {mlockall,
// sched_fifo}, plant ("instantiated", or "restored": --batch reused the previous run's instance), out.
// Errors: one line "her-hil: error: ..." on stderr, exit status 2. Notices (no SCHED_FIFO, ...) one line each.
#include <dlfcn.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "fmi2/fmi2FunctionTypes.h"

namespace {

// ---- errors ---------------------------------------------------------------------------------------------------

/// A failed run: main() prints it as one "her-hil: error:" line and exits 2; --batch reports it and goes on.
struct Failure {
    std::string message;
};

[[noreturn]] void die(const std::string& message) {
    std::string line = message;
    std::replace(line.begin(), line.end(), '\n', ' ');
    throw Failure{line};
}

void notice(const std::string& message) { std::fprintf(stderr, "her-hil: notice: %s\n", message.c_str()); }

// ---- configuration --------------------------------------------------------------------------------------------

std::string trim(const std::string& s) {
    const auto b = s.find_first_not_of(" \t\r\n");
    if (b == std::string::npos) return "";
    const auto e = s.find_last_not_of(" \t\r\n");
    return s.substr(b, e - b + 1);
}

struct Config {
    std::map<std::string, std::string> values;  // plain keys
    std::vector<std::pair<std::string, std::string>> plant, controller;  // NAME, VALUE in order

    void put(const std::string& key, const std::string& value, const std::string& where) {
        if (key.empty()) die(where + ": empty key");
        if (key.rfind("plant.", 0) == 0) {
            plant.emplace_back(key.substr(6), value);
        } else if (key.rfind("controller.", 0) == 0) {
            controller.emplace_back(key.substr(11), value);
        } else {
            static const char* known[] = {"plant", "controller", "plant_binary", "controller_binary", "h", "t_end",
                                          "stop_time", "realtime", "rt_priority", "spin_us", "out", "out_npy", "diag",
                                          "record", "timing", "reuse_plant"};
            bool ok = false;
            for (const char* k : known) ok = ok || key == k;
            if (!ok) die(where + ": unknown key '" + key + "' (docs/hil.md lists the keys)");
            values[key] = value;
        }
    }

    std::string get(const std::string& key, const std::string& fallback = "") const {
        const auto it = values.find(key);
        return it == values.end() ? fallback : it->second;
    }

    double number(const std::string& key, double fallback) const {
        const auto it = values.find(key);
        if (it == values.end()) return fallback;
        char* end = nullptr;
        const double v = std::strtod(it->second.c_str(), &end);
        if (it->second.empty() || *end != '\0' || !std::isfinite(v))
            die("key " + key + ": '" + it->second + "' is not a finite number");
        return v;
    }
};

void parse_line(Config& cfg, const std::string& raw, const std::string& where) {
    const std::string line = trim(raw.substr(0, raw.find('#')));
    if (line.empty()) return;
    const auto eq = line.find('=');
    if (eq == std::string::npos) die(where + ": expected KEY = VALUE, got '" + line + "'");
    cfg.put(trim(line.substr(0, eq)), trim(line.substr(eq + 1)), where);
}

/// CONFIG's lines, then the KEY=VALUE arguments argv[first..] (which override them).
Config read_config(const std::string& path, int argc, char** argv, int first) {
    Config cfg;
    std::ifstream in(path);
    if (!in) die("cannot read the configuration " + path + ": " + std::strerror(errno));
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) parse_line(cfg, line, path + ":" + std::to_string(n));
    for (int i = first; i < argc; ++i) parse_line(cfg, argv[i], "argument " + std::to_string(i - 1));
    return cfg;
}

// ---- modelDescription.xml: the few attributes a bench needs --------------------------------------------------

std::string unescape(std::string s) {
    static const std::pair<const char*, char> entities[] = {{"&lt;", '<'}, {"&gt;", '>'}, {"&quot;", '"'},
                                                            {"&apos;", '\''}, {"&amp;", '&'}};
    for (const auto& [from, to] : entities) {
        for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + 1))
            s.replace(p, std::strlen(from), 1, to);
    }
    return s;
}

/// The value of attribute `name` in the tag text `tag` ("" when absent).
std::string attribute(const std::string& tag, const char* name) {
    const std::string key = std::string(" ") + name + "=\"";
    std::size_t p = tag.find(key);
    if (p == std::string::npos) {
        const std::string alt = std::string("\n") + name + "=\"";  // attribute at a line start
        p = tag.find(alt);
        if (p == std::string::npos) return "";
    }
    p += key.size();
    const std::size_t e = tag.find('"', p);
    return e == std::string::npos ? "" : unescape(tag.substr(p, e - p));
}

struct Variable {
    std::string name, causality, type;
    fmi2ValueReference vr = 0;
};

struct Description {
    std::string guid, model_identifier;
    bool can_get_and_set_state = false;  // CoSimulation canGetAndSetFMUstate="true"
    std::vector<Variable> variables;

    const Variable* find(const std::string& name) const {
        for (const Variable& v : variables)
            if (v.name == name) return &v;
        return nullptr;
    }
};

/// Reads `dir/modelDescription.xml` (an FMI 2.0 Co-Simulation FMU's): guid, modelIdentifier, variables.
Description read_description(const std::string& dir, const std::string& who) {
    const std::string path = dir + "/modelDescription.xml";
    std::ifstream in(path);
    if (!in) die(who + ": cannot read " + path + " (is '" + dir + "' an extracted FMU folder?)");
    std::stringstream buf;
    buf << in.rdbuf();
    const std::string xml = buf.str();
    Description d;
    const std::size_t root = xml.find("<fmiModelDescription");
    if (root == std::string::npos) die(who + ": " + path + " has no fmiModelDescription element");
    const std::string root_tag = xml.substr(root, xml.find('>', root) - root);
    if (attribute(root_tag, "fmiVersion") != "2.0") die(who + ": " + path + " is not an FMI 2.0 model description");
    d.guid = attribute(root_tag, "guid");
    const std::size_t cs = xml.find("<CoSimulation");
    if (cs == std::string::npos) die(who + ": " + path + " has no CoSimulation interface");
    const std::string cs_tag = xml.substr(cs, xml.find('>', cs) - cs);
    d.model_identifier = attribute(cs_tag, "modelIdentifier");
    d.can_get_and_set_state = attribute(cs_tag, "canGetAndSetFMUstate") == "true";
    for (std::size_t p = xml.find("<ScalarVariable"); p != std::string::npos; p = xml.find("<ScalarVariable", p + 1)) {
        const std::string tag = xml.substr(p, xml.find('>', p) - p);
        Variable v;
        v.name = attribute(tag, "name");
        v.causality = attribute(tag, "causality");
        if (v.causality.empty()) v.causality = "local";
        v.vr = static_cast<fmi2ValueReference>(std::strtoul(attribute(tag, "valueReference").c_str(), nullptr, 10));
        const std::size_t t = xml.find('<', xml.find('>', p) + 1);
        const std::size_t te = xml.find_first_of(" />", t + 1);
        v.type = xml.substr(t + 1, te - t - 1);
        d.variables.push_back(v);
    }
    if (d.guid.empty() || d.model_identifier.empty() || d.variables.empty())
        die(who + ": " + path + " lacks a guid, a modelIdentifier or variables");
    return d;
}

// ---- one FMU through the FMI 2.0 C API ---------------------------------------------------------------------

#if defined(__APPLE__)
constexpr const char* kPlatform = "darwin64";
constexpr const char* kSuffix = ".dylib";
#else
constexpr const char* kPlatform = sizeof(void*) == 8 ? "linux64" : "linux32";
constexpr const char* kSuffix = ".so";
#endif

struct LastMessage {
    char text[1024] = "";
};

void logger(fmi2ComponentEnvironment env, fmi2String, fmi2Status status, fmi2String, fmi2String message, ...) {
    if (env == nullptr || status < fmi2Warning) return;  // errors and warnings only: the last one is reported
    auto* last = static_cast<LastMessage*>(env);
    std::va_list args;
    va_start(args, message);
    std::vsnprintf(last->text, sizeof last->text, message, args);
    va_end(args);
}

const char* status_name(fmi2Status s) {
    switch (s) {
        case fmi2OK: return "fmi2OK";
        case fmi2Warning: return "fmi2Warning";
        case fmi2Discard: return "fmi2Discard";
        case fmi2Error: return "fmi2Error";
        case fmi2Fatal: return "fmi2Fatal";
        case fmi2Pending: return "fmi2Pending";
    }
    return "unknown status";
}

struct Fmu {
    std::string who;
    Description md;
    void* lib = nullptr;
    fmi2Component c = nullptr;
    LastMessage last;
    fmi2CallbackFunctions callbacks{};
    fmi2InstantiateTYPE* instantiate = nullptr;
    fmi2FreeInstanceTYPE* free_instance = nullptr;
    fmi2SetupExperimentTYPE* setup = nullptr;
    fmi2EnterInitializationModeTYPE* enter_init = nullptr;
    fmi2ExitInitializationModeTYPE* exit_init = nullptr;
    fmi2TerminateTYPE* terminate = nullptr;
    fmi2GetRealTYPE* get_real = nullptr;
    fmi2SetRealTYPE* set_real = nullptr;
    fmi2GetBooleanTYPE* get_boolean = nullptr;
    fmi2SetBooleanTYPE* set_boolean = nullptr;
    fmi2GetIntegerTYPE* get_integer = nullptr;
    fmi2SetIntegerTYPE* set_integer = nullptr;
    fmi2SetStringTYPE* set_string = nullptr;
    fmi2DoStepTYPE* do_step = nullptr;
    fmi2GetRealStatusTYPE* get_real_status = nullptr;
    fmi2GetFMUstateTYPE* get_state = nullptr;  // optional (canGetAndSetFMUstate)
    fmi2SetFMUstateTYPE* set_state = nullptr;
    fmi2FreeFMUstateTYPE* free_state = nullptr;
    fmi2FMUstate initialized = nullptr;  // --batch: the state right after initialization, restored by reuse

    template <class F>
    void bind(F*& f, const char* name) {
        f = reinterpret_cast<F*>(dlsym(lib, name));
        if (f == nullptr) die(who + ": the binary does not export " + name);
    }

    /// Fails with one line naming the call, its status and the FMU's last message (no allocation unless it fails).
    void check(fmi2Status s, const char* call, double t = NAN) const {
        if (s == fmi2OK || s == fmi2Warning) return;
        char at[48] = "";
        if (std::isfinite(t)) std::snprintf(at, sizeof at, " at t = %.6g s", t);
        die(who + ": " + call + at + " returned " + status_name(s) + (last.text[0] ? std::string(": ") + last.text : ""));
    }

    void load(const std::string& dir, const std::string& binary_override) {
        md = read_description(dir, who);
        const std::string binary = binary_override.empty()
                                       ? dir + "/binaries/" + kPlatform + "/" + md.model_identifier + kSuffix
                                       : binary_override;
        lib = dlopen(binary.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (lib == nullptr) die(who + ": cannot load " + binary + ": " + dlerror());
        bind(instantiate, "fmi2Instantiate");
        bind(free_instance, "fmi2FreeInstance");
        bind(setup, "fmi2SetupExperiment");
        bind(enter_init, "fmi2EnterInitializationMode");
        bind(exit_init, "fmi2ExitInitializationMode");
        bind(terminate, "fmi2Terminate");
        bind(get_real, "fmi2GetReal");
        bind(set_real, "fmi2SetReal");
        bind(get_boolean, "fmi2GetBoolean");
        bind(set_boolean, "fmi2SetBoolean");
        bind(get_integer, "fmi2GetInteger");
        bind(set_integer, "fmi2SetInteger");
        bind(set_string, "fmi2SetString");
        bind(do_step, "fmi2DoStep");
        bind(get_real_status, "fmi2GetRealStatus");
        if (md.can_get_and_set_state) {
            bind(get_state, "fmi2GetFMUstate");
            bind(set_state, "fmi2SetFMUstate");
            bind(free_state, "fmi2FreeFMUstate");
        }
        callbacks = {logger, std::calloc, std::free, nullptr, &last};
        const std::string resources = "file://" + dir + "/resources";
        c = instantiate(who.c_str(), fmi2CoSimulation, md.guid.c_str(), resources.c_str(), &callbacks, fmi2False,
                        fmi2False);
        if (c == nullptr)
            die(who + ": fmi2Instantiate failed" + (last.text[0] ? std::string(": ") + last.text : ""));
    }

    const Variable& variable(const std::string& name, const char* causality = nullptr) const {
        const Variable* v = md.find(name);
        if (v == nullptr || (causality && v->causality != causality))
            die(who + ": no " + (causality ? std::string(causality) + " " : std::string("variable ")) + "'" + name +
                "' in its model description");
        return *v;
    }

    /// Sets a parameter or input from text, converted to its FMI type.
    void set_text(const std::string& name, const std::string& text) {
        const Variable& v = variable(name);
        if (v.causality != "parameter" && v.causality != "input")
            die(who + ": '" + name + "' is a " + v.causality + ", not a parameter or input");
        const std::string what = who + " " + name + " = '" + text + "'";
        char* end = nullptr;
        if (v.type == "Real") {
            const double x = std::strtod(text.c_str(), &end);
            if (text.empty() || *end != '\0') die(what + ": not a number");
            check(set_real(c, &v.vr, 1, &x), ("fmi2SetReal(" + name + ")").c_str());
        } else if (v.type == "Integer" || v.type == "Enumeration") {
            const long x = std::strtol(text.c_str(), &end, 10);
            if (text.empty() || *end != '\0') die(what + ": not an integer");
            const fmi2Integer i = static_cast<fmi2Integer>(x);
            check(set_integer(c, &v.vr, 1, &i), ("fmi2SetInteger(" + name + ")").c_str());
        } else if (v.type == "Boolean") {
            fmi2Boolean b;
            if (text == "1" || text == "true") b = fmi2True;
            else if (text == "0" || text == "false") b = fmi2False;
            else die(what + ": not a Boolean (true/false/1/0)");
            check(set_boolean(c, &v.vr, 1, &b), ("fmi2SetBoolean(" + name + ")").c_str());
        } else if (v.type == "String") {
            const char* s = text.c_str();
            check(set_string(c, &v.vr, 1, &s), ("fmi2SetString(" + name + ")").c_str());
        } else {
            die(what + ": type " + v.type + " cannot be set");
        }
    }

    ~Fmu() { close(); }  // a failed run (--batch goes on) frees its instance too

    void close() {
        if (c && initialized) free_state(c, &initialized);
        initialized = nullptr;
        if (c) {
            terminate(c);
            free_instance(c);
            c = nullptr;
        }
        // The library stays loaded until exit: an FMU may have registered atexit handlers or threads.
    }
};

// ---- timing --------------------------------------------------------------------------------------------------

std::int64_t now_ns() {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

timespec to_timespec(std::int64_t ns) {
    timespec ts;
    ts.tv_sec = static_cast<time_t>(ns / 1000000000);
    ts.tv_nsec = static_cast<long>(ns % 1000000000);
    return ts;
}

/// "p50": ..., "p99": ..., "p999": ..., "max": ..., "mean": ... of ns samples, in us.
std::string quantiles_json(std::vector<std::int64_t> v, const char* prefix) {
    char buf[512];
    if (v.empty()) {
        std::snprintf(buf, sizeof buf, "\"%s_p50_us\": null, \"%s_p99_us\": null, \"%s_p999_us\": null, "
                      "\"%s_max_us\": null, \"%s_mean_us\": null", prefix, prefix, prefix, prefix, prefix);
        return buf;
    }
    std::sort(v.begin(), v.end());
    auto q = [&](double p) { return v[std::min(v.size() - 1, static_cast<std::size_t>(std::llround(p * (v.size() - 1))))] / 1e3; };
    double sum = 0.0;
    for (std::int64_t x : v) sum += static_cast<double>(x);
    std::snprintf(buf, sizeof buf,
                  "\"%s_p50_us\": %.4f, \"%s_p99_us\": %.4f, \"%s_p999_us\": %.4f, \"%s_max_us\": %.4f, "
                  "\"%s_mean_us\": %.4f",
                  prefix, q(0.5), prefix, q(0.99), prefix, q(0.999), prefix, v.back() / 1e3, prefix,
                  sum / v.size() / 1e3);
    return buf;
}

std::string json_string(const std::string& s) {
    std::string out = "\"";
    for (char ch : s) {
        if (ch == '"' || ch == '\\') out += '\\';
        if (static_cast<unsigned char>(ch) < 0x20) {
            char esc[8];
            std::snprintf(esc, sizeof esc, "\\u%04x", ch);
            out += esc;
        } else {
            out += ch;
        }
    }
    return out + "\"";
}

/// Closes a file a failed run leaves open (--batch goes on, so no descriptor may leak).
struct FileGuard {
    std::FILE*& f;
    ~FileGuard() {
        if (f) std::fclose(f);
    }
};

/// What --batch keeps from one run to the next: the plant instances of the last runs of different plant
/// configurations (each with its FMU state taken right after initialization), and the recording buffer.
struct Batch {
    static constexpr std::size_t kPlants = 4;  // enough for a sweep axis of the plant inside one of the controller
    std::vector<std::pair<std::string, std::unique_ptr<Fmu>>> plants;  // plant_key(), instance; most recent first
    std::vector<double> rows;

    /// The cached instance of this configuration (taken out of the cache), or null.
    std::unique_ptr<Fmu> take(const std::string& key) {
        for (auto it = plants.begin(); it != plants.end(); ++it)
            if (it->first == key) {
                std::unique_ptr<Fmu> f = std::move(it->second);
                plants.erase(it);
                return f;
            }
        return nullptr;
    }

    /// Keeps an initialized instance for the next run of its configuration; the least recent one goes.
    void keep(const std::string& key, std::unique_ptr<Fmu> f) {
        plants.emplace(plants.begin(), key, std::move(f));
        if (plants.size() > kPlants) plants.pop_back();
    }
};

/// Everything that makes an initialized plant instance: its folder, binary, experiment and parameters; for a
/// parameter that names a file (terrain.file), that file's inode, size and modification time, so a table
/// rewritten under the same name is read again.
std::string plant_key(const Config& cfg) {
    std::string key = cfg.get("plant") + '\n' + cfg.get("plant_binary") + '\n' + cfg.get("stop_time") + '\n';
    for (const auto& [name, value] : cfg.plant) {
        key += name + '=' + value;
        struct stat st {};
        if (!value.empty() && ::stat(value.c_str(), &st) == 0 && S_ISREG(st.st_mode))
            key += " @" + std::to_string(st.st_ino) + ':' + std::to_string(st.st_size) + ':' +
                   std::to_string(static_cast<long long>(st.st_mtime));
        key += '\n';
    }
    return key;
}

/// The names of a comma-separated list (blanks trimmed, empty entries dropped).
std::vector<std::string> names_of(const std::string& list) {
    std::vector<std::string> names;
    std::stringstream in(list);
    for (std::string name; std::getline(in, name, ',');)
        if (!(name = trim(name)).empty()) names.push_back(name);
    return names;
}

/// One run of the loop; returns its JSON report (one line, no newline). Failures throw (die()). With `batch`
/// (--batch), the plant instance of the previous run is restored when its configuration is the same.
std::string run(const Config& cfg, Batch* batch = nullptr) {
    const double h = cfg.number("h", 1e-3);
    const double t_end = cfg.number("t_end", 6.0);
    const bool realtime = cfg.number("realtime", 0.0) != 0.0;
    const int priority = static_cast<int>(cfg.number("rt_priority", 80.0));
    const double spin_us = cfg.number("spin_us", 300.0);  // her_cosim.names.SPIN_US: run --realtime's too
    const std::int64_t spin_ns = static_cast<std::int64_t>(spin_us * 1e3);
    if (!(h > 0.0) || !(t_end > 0.0)) die("h and t_end must be positive");
    if (!(spin_us >= 0.0)) die("key spin_us: must be >= 0");
    const double n_exact = std::round(t_end / h);  // her_cosim.timegrid.check_steps: refused, not rounded
    if (n_exact < 1.0 || std::fabs(n_exact * h - t_end) > 1e-9 * t_end)
        die("keys h, t_end: h = " + std::to_string(h) + " s does not divide t_end = " + std::to_string(t_end) +
            " s into whole steps");
    if (cfg.get("plant").empty() || cfg.get("controller").empty()) die("the keys plant and controller are required");
    const std::string out_path = cfg.get("out");

    const bool timing = realtime || cfg.number("timing", 1.0) != 0.0;
    const bool stop_defined = !cfg.get("stop_time").empty();
    const double stop_time = cfg.number("stop_time", 0.0);

    // The plant: the previous run's instance restored to its initialized state, or a new one. A cached
    // instance leaves the cache while it runs, so a run that fails frees it.
    const bool reuse = batch != nullptr && cfg.number("reuse_plant", 1.0) != 0.0;
    const std::string key = reuse ? plant_key(cfg) : std::string();
    std::unique_ptr<Fmu> plant_owner;
    if (batch) {
        if (reuse) plant_owner = batch->take(key);
        else batch->plants.clear();
    }
    const bool restored = plant_owner != nullptr;
    if (!restored) {
        plant_owner = std::make_unique<Fmu>();
        plant_owner->who = "plant";
        plant_owner->load(cfg.get("plant"), cfg.get("plant_binary"));
    }
    Fmu& plant = *plant_owner;
    Fmu ctrl;
    ctrl.who = "controller";
    ctrl.load(cfg.get("controller"), cfg.get("controller_binary"));

    if (restored) {
        plant.last.text[0] = '\0';
        plant.check(plant.set_state(plant.c, plant.initialized), "fmi2SetFMUstate");
    } else {
        plant.check(plant.setup(plant.c, fmi2False, 0.0, 0.0, stop_defined ? fmi2True : fmi2False, stop_time),
                    "fmi2SetupExperiment");
        for (const auto& [name, value] : cfg.plant) plant.set_text(name, value);
        plant.check(plant.enter_init(plant.c), "fmi2EnterInitializationMode");
        plant.check(plant.exit_init(plant.c), "fmi2ExitInitializationMode");
        if (reuse && plant.get_state) plant.check(plant.get_state(plant.c, &plant.initialized), "fmi2GetFMUstate");
    }
    ctrl.check(ctrl.setup(ctrl.c, fmi2False, 0.0, 0.0, stop_defined ? fmi2True : fmi2False, stop_time),
               "fmi2SetupExperiment");
    for (const auto& [name, value] : cfg.controller) ctrl.set_text(name, value);
    ctrl.check(ctrl.enter_init(ctrl.c), "fmi2EnterInitializationMode");
    ctrl.check(ctrl.exit_init(ctrl.c), "fmi2ExitInitializationMode");

    // Connections and recorded columns, as value-reference arrays (built once, before the loop).
    std::vector<fmi2ValueReference> meas_real_p, meas_real_c, meas_bool_p, meas_bool_c;
    for (const Variable& v : ctrl.md.variables) {
        if (v.causality != "input") continue;
        const Variable* y = plant.md.find(v.name);
        if (y == nullptr || y->causality != "output") continue;
        if (y->type != v.type) die("plant output " + v.name + " is " + y->type + " but the controller input is " + v.type);
        (v.type == "Boolean" ? meas_bool_p : meas_real_p).push_back(y->vr);
        (v.type == "Boolean" ? meas_bool_c : meas_real_c).push_back(v.vr);
    }
    if (meas_real_p.empty()) die("no controller input is a plant output: nothing connects the two FMUs");
    std::vector<fmi2ValueReference> torque_c = {ctrl.variable("T1", "output").vr, ctrl.variable("T2", "output").vr};
    std::vector<fmi2ValueReference> torque_p = {plant.variable("T1", "input").vr, plant.variable("T2", "input").vr};
    // Recorded plant outputs: every one, or those `record` names (in the model description's order).
    const bool record_all = !cfg.values.count("record");
    const std::vector<std::string> wanted = names_of(cfg.get("record"));
    for (const std::string& name : wanted) {
        const Variable* v = plant.md.find(name);
        if (v == nullptr || v->causality != "output")
            die("record: the plant has no output '" + name + "' (time, T1 and T2 are always recorded)");
        if (v->type != "Real" && v->type != "Boolean")
            die("record: plant output '" + name + "' is " + v->type + "; only Real and Boolean outputs are recorded");
    }
    auto recorded = [&](const Variable& v) {
        return v.causality == "output" &&
               (record_all || std::find(wanted.begin(), wanted.end(), v.name) != wanted.end());
    };
    std::vector<std::string> columns = {"time"};
    std::vector<fmi2ValueReference> rec_real, rec_bool, rec_diag;
    for (const Variable& v : plant.md.variables)
        if (v.type == "Real" && recorded(v)) rec_real.push_back(v.vr), columns.push_back(v.name);
    std::vector<fmi2ValueReference> flag_vr;  // flipped, end_of_terrain: why the plant discarded a step
    std::vector<std::string> flag_names;
    for (const Variable& v : plant.md.variables) {
        if (v.type != "Boolean" || v.causality != "output") continue;
        if (recorded(v)) rec_bool.push_back(v.vr), columns.push_back(v.name);
        if (v.name == "flipped" || v.name == "end_of_terrain") flag_vr.push_back(v.vr), flag_names.push_back(v.name);
    }
    columns.push_back("T1");
    columns.push_back("T2");
    if (cfg.values.count("diag")) {
        for (const std::string& name : names_of(cfg.get("diag"))) {
            rec_diag.push_back(ctrl.variable("ctrl." + name, "output").vr);
            columns.push_back("ctrl." + name);
        }
    } else {
        for (const Variable& v : ctrl.md.variables)
            if (v.causality == "output" && v.type == "Real" && v.name.rfind("ctrl.", 0) == 0)
                rec_diag.push_back(v.vr), columns.push_back(v.name);
    }
    // Controller outputs read per step: T1, T2 and the recorded diagnostics, in one fmi2GetReal.
    std::vector<fmi2ValueReference> ctrl_out = torque_c;
    ctrl_out.insert(ctrl_out.end(), rec_diag.begin(), rec_diag.end());

    const long n_steps = static_cast<long>(std::floor(t_end / h + 1e-9));
    const std::size_t width = columns.size();
    const std::string npy_path = cfg.get("out_npy");
    const bool record = !out_path.empty() || !npy_path.empty();
    std::FILE* out_file = out_path.empty() ? nullptr : std::fopen(out_path.c_str(), "w");  // fail before the run
    if (!out_path.empty() && out_file == nullptr) die("cannot write " + out_path + ": " + std::strerror(errno));
    const FileGuard out_guard{out_file};
    std::FILE* npy_file = npy_path.empty() ? nullptr : std::fopen(npy_path.c_str(), "wb");
    if (!npy_path.empty() && npy_file == nullptr) die("cannot write " + npy_path + ": " + std::strerror(errno));
    const FileGuard npy_guard{npy_file};
    std::vector<double> own_rows;  // --batch keeps one buffer for every run (no page faults per run)
    std::vector<double>& rows = batch ? batch->rows : own_rows;
    if (record && rows.size() < static_cast<std::size_t>(n_steps + 2) * width)
        rows.resize(static_cast<std::size_t>(n_steps + 2) * width);
    std::vector<std::int64_t> exec(timing ? static_cast<std::size_t>(n_steps + 2) : 0, 0), late;
    if (realtime) late.assign(static_cast<std::size_t>(n_steps + 2), 0);
    std::vector<double> meas_real(meas_real_p.size()), ctrl_vals(ctrl_out.size());
    std::vector<fmi2Boolean> meas_bool(meas_bool_p.size()), bools(rec_bool.size()), flags(flag_vr.size());

    // Real-time set-up (paced runs only: an unpaced SCHED_FIFO busy loop would starve the machine).
    bool locked = false, fifo = false;
    if (realtime) {
        locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
        if (!locked) notice(std::string("mlockall refused (") + std::strerror(errno) + "); memory may page");
        sched_param sp{};
        sp.sched_priority = priority;
        fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
        if (!fifo)
            notice("SCHED_FIFO priority " + std::to_string(priority) + " refused (" + std::strerror(errno) +
                   "); running at normal priority");
    }

    std::string reason = "t_end";
    double t_plant = 0.0;  // the plant's time, advanced by h per step as the Python master does
    long k = 0, overruns = 0, row = 0;
    const std::int64_t h_ns = static_cast<std::int64_t>(std::llround(h * 1e9));
    double t_final = 0.0;
    timespec cpu0{}, cpu1{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &cpu0);
    const std::int64_t t0 = now_ns();
    auto put_final = [&](double t) {  // final row: the plant's outputs, no command
        t_final = t;
        if (!record) return;
        double* r = &rows[static_cast<std::size_t>(row) * width];
        r[0] = t;
        plant.check(plant.get_real(plant.c, rec_real.data(), rec_real.size(), r + 1), "fmi2GetReal(outputs)");
        plant.check(plant.get_boolean(plant.c, rec_bool.data(), rec_bool.size(), bools.data()), "fmi2GetBoolean(outputs)");
        for (std::size_t i = 0; i < rec_bool.size(); ++i) r[1 + rec_real.size() + i] = bools[i] ? 1.0 : 0.0;
        std::fill(r + 1 + rec_real.size() + rec_bool.size(), r + width, NAN);  // no command: T1, T2, ctrl.* NaN
        ++row;
    };
    for (;; ++k) {
        const std::int64_t due = t0 + k * h_ns;
        std::int64_t start = timing ? now_ns() : 0;
        if (realtime) {
            if (k > 0 && start > due) ++overruns;  // the previous step did not fit in h
            if (start < due - spin_ns) {
                const timespec ts = to_timespec(due - spin_ns);
                while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
                }
            }
            start = now_ns();
            while (start < due) start = now_ns();
            late[static_cast<std::size_t>(k)] = start - due;
        }
        const double t = k * h;
        plant.check(plant.get_real(plant.c, meas_real_p.data(), meas_real_p.size(), meas_real.data()),
                    "fmi2GetReal(measurements)");
        if (!meas_bool_p.empty())
            plant.check(plant.get_boolean(plant.c, meas_bool_p.data(), meas_bool_p.size(), meas_bool.data()),
                        "fmi2GetBoolean(measurements)");
        if (k >= n_steps) {
            put_final(t);
            break;
        }
        ctrl.check(ctrl.set_real(ctrl.c, meas_real_c.data(), meas_real_c.size(), meas_real.data()), "fmi2SetReal(inputs)");
        if (!meas_bool_c.empty())
            ctrl.check(ctrl.set_boolean(ctrl.c, meas_bool_c.data(), meas_bool_c.size(), meas_bool.data()),
                       "fmi2SetBoolean(inputs)");
        ctrl.check(ctrl.get_real(ctrl.c, ctrl_out.data(), ctrl_out.size(), ctrl_vals.data()), "fmi2GetReal(T1, T2)");
        if (!std::isfinite(ctrl_vals[0]) || !std::isfinite(ctrl_vals[1])) {
            char msg[160];
            std::snprintf(msg, sizeof msg, "controller_error: non-finite torque (T1=%g, T2=%g) at t=%.6g s", ctrl_vals[0],
                          ctrl_vals[1], t);
            reason = msg;
            put_final(t);
            break;
        }
        plant.check(plant.set_real(plant.c, torque_p.data(), 2, ctrl_vals.data()), "fmi2SetReal(T1, T2)");
        if (record) {  // after the torques are set: the row holds y(x_k, u_k), as the Python master records it
            double* r = &rows[static_cast<std::size_t>(row) * width];
            r[0] = t;
            plant.check(plant.get_real(plant.c, rec_real.data(), rec_real.size(), r + 1), "fmi2GetReal(outputs)");
            plant.check(plant.get_boolean(plant.c, rec_bool.data(), rec_bool.size(), bools.data()),
                        "fmi2GetBoolean(outputs)");
            double* tail = r + 1 + rec_real.size();
            for (std::size_t i = 0; i < rec_bool.size(); ++i) tail[i] = bools[i] ? 1.0 : 0.0;
            tail += rec_bool.size();
            for (std::size_t i = 0; i < ctrl_vals.size(); ++i) tail[i] = ctrl_vals[i];
            ++row;
        }
        const fmi2Status s = plant.do_step(plant.c, t_plant, h, fmi2True);
        if (s == fmi2Discard) {  // flip-over or end of terrain: the plant ends the run
            fmi2Real last = t_plant;
            if (plant.get_real_status(plant.c, fmi2LastSuccessfulTime, &last) == fmi2OK && std::isfinite(last) &&
                last >= t_plant)
                t_plant = last;
            reason = "discard";
            if (!flag_vr.empty() && plant.get_boolean(plant.c, flag_vr.data(), flag_vr.size(), flags.data()) == fmi2OK)
                for (std::size_t i = 0; i < flags.size(); ++i)
                    if (flags[i]) {
                        reason = flag_names[i];
                        break;
                    }
            if (reason == "discard") {
                std::string text = plant.last.text;
                std::transform(text.begin(), text.end(), text.begin(), [](unsigned char ch) { return std::tolower(ch); });
                if (text.find("flip") != std::string::npos) reason = "flipped";
                else if (text.find("end of the terrain") != std::string::npos || text.find("end_of_terrain") != std::string::npos)
                    reason = "end_of_terrain";
            }
            ++k;
            put_final(t_plant);
            if (timing) exec[static_cast<std::size_t>(k - 1)] = now_ns() - start;
            break;
        }
        plant.check(s, "fmi2DoStep", t_plant);
        ctrl.check(ctrl.do_step(ctrl.c, t, h, fmi2True), "fmi2DoStep", t);
        t_plant += h;
        if (timing) exec[static_cast<std::size_t>(k)] = now_ns() - start;
    }
    const std::int64_t end = now_ns();
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &cpu1);
    const double cpu_s = (cpu1.tv_sec - cpu0.tv_sec) + (cpu1.tv_nsec - cpu0.tv_nsec) / 1e9;
    const long steps = k;
    const double wall_s = (end - t0) / 1e9;
    if (!(reuse && plant.initialized)) plant.close();
    ctrl.close();

    if (npy_file) {  // NumPy format 1.0: magic, header length, a dict padded so the data start at a multiple of 64
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
        const char* descr = ">f8";
#else
        const char* descr = "<f8";
#endif
        std::string header = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (" +
                             std::to_string(row) + ", " + std::to_string(width) + "), }";
        while ((10 + header.size() + 1) % 64 != 0) header += ' ';
        header += '\n';
        const unsigned char len[2] = {static_cast<unsigned char>(header.size() & 0xff),
                                      static_cast<unsigned char>(header.size() >> 8)};
        const bool ok = std::fwrite("\x93NUMPY\x01\x00", 1, 8, npy_file) == 8 && std::fwrite(len, 1, 2, npy_file) == 2 &&
                        std::fwrite(header.data(), 1, header.size(), npy_file) == header.size() &&
                        std::fwrite(rows.data(), sizeof(double), static_cast<std::size_t>(row) * width, npy_file) ==
                            static_cast<std::size_t>(row) * width;
        const int closed = std::fclose(npy_file);
        npy_file = nullptr;
        if (closed != 0 || !ok) die("cannot write " + npy_path + ": " + std::strerror(errno));
    }
    if (out_file) {
        std::FILE* f = out_file;
        out_file = nullptr;
        for (std::size_t i = 0; i < width; ++i) std::fprintf(f, "%s%s", i ? "," : "", columns[i].c_str());
        std::fputc('\n', f);
        for (long r = 0; r < row; ++r) {
            const double* v = &rows[static_cast<std::size_t>(r) * width];
            for (std::size_t i = 0; i < width; ++i) std::fprintf(f, "%s%.17g", i ? "," : "", v[i]);
            std::fputc('\n', f);
        }
        if (std::fclose(f) != 0) die("cannot write " + out_path + ": " + std::strerror(errno));
    }

    if (timing) exec.resize(static_cast<std::size_t>(std::max(0L, steps)));
    if (realtime) late.resize(static_cast<std::size_t>(steps + 1));
    const double sim_s = steps * h;
    std::string extra = restored ? ", \"plant\": \"restored\"" : ", \"plant\": \"instantiated\"";
    if (!out_path.empty()) extra += ", \"out\": " + json_string(out_path);
    if (!npy_path.empty()) extra += ", \"out_npy\": " + json_string(npy_path);
    if (record) {
        extra += ", \"columns\": [";
        for (std::size_t i = 0; i < width; ++i) extra += (i ? ", " : "") + json_string(columns[i]);
        extra += "]";
    }
    char head[2048];
    std::snprintf(head, sizeof head, "{\"end_reason\": %s, \"t_end\": %.17g, \"steps\": %ld, \"wall_s\": %.9g, \"real_time_factor\": %.6g, "
                "\"timing\": {\"paced\": %s, \"h_s\": %.9g, %s, %s, \"overruns\": %s}, "
                "\"rt\": {\"mlockall\": %s, \"sched_fifo\": %s}, \"cpu_s\": %.9g, \"real_time_factor_cpu\": %.6g",
                json_string(reason).c_str(), t_final,
                steps, wall_s, wall_s > 0 ? sim_s / wall_s : 0.0, realtime ? "true" : "false", h,
                quantiles_json(exec, "exec").c_str(), quantiles_json(late, "jitter").c_str(),
                realtime ? std::to_string(overruns).c_str() : "null", locked ? "true" : "false", fifo ? "true" : "false",
                cpu_s, cpu_s > 0 ? sim_s / cpu_s : 0.0);
    if (reuse && plant.initialized) {  // the next run with this plant configuration restores it
        batch->keep(key, std::move(plant_owner));
    }
    return std::string(head) + extra + "}";
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2 || std::strcmp(argv[1], "-h") == 0 || std::strcmp(argv[1], "--help") == 0) {
        std::fprintf(stderr, "usage: her-hil CONFIG [KEY=VALUE ...]  |  her-hil --batch [KEY=VALUE ...] < CONFIG paths"
                             "   (keys: see docs/hil.md)\n");
        return argc < 2 ? 2 : 0;
    }
    if (std::strcmp(argv[1], "--batch") != 0) {
        try {
            std::printf("%s\n", run(read_config(argv[1], argc, argv, 2)).c_str());
            return 0;
        } catch (const Failure& f) {
            std::fprintf(stderr, "her-hil: error: %s\n", f.message.c_str());
            return 2;
        }
    }
    Batch batch;
    for (std::string path; std::getline(std::cin, path);) {
        path = trim(path);
        if (path.empty()) continue;
        std::string line;
        try {
            line = run(read_config(path, argc, argv, 2), &batch);
        } catch (const Failure& f) {
            line = "{\"error\": " + json_string(f.message) + "}";
        }
        std::printf("%s\n", line.c_str());
        std::fflush(stdout);
    }
    return 0;
}
