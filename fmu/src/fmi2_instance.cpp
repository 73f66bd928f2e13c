// Implementation of one FMI 2.0 instance (see fmi2_instance.hpp): logging, state machine, table-driven
// variable access, stepping (CS), continuous states and (directional) derivatives (ME), FMU state copies and
// their byte layout.
// Nothing here allocates on the success path of do_step; messages are formatted into stack buffers.
#include "fmi2_instance.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <new>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

namespace her::fmi {
namespace {

constexpr unsigned kAllCategories = (1u << kNumLogCategories) - 1u;

LogCategory category_of(fmi2Status s) {
    switch (s) {
        case fmi2Warning: return LogCategory::StatusWarning;
        case fmi2Discard: return LogCategory::StatusDiscard;
        case fmi2Error: return LogCategory::StatusError;
        case fmi2Fatal: return LogCategory::StatusFatal;
        default: return LogCategory::Events;
    }
}

/// The logger's message is a printf format: every '%' of our text must be doubled.
void escape_percent(const char* in, char* out, std::size_t cap) {
    std::size_t j = 0;
    for (std::size_t i = 0; in[i] != '\0' && j + 2 < cap; ++i) {
        out[j++] = in[i];
        if (in[i] == '%') out[j++] = '%';
    }
    out[j] = '\0';
}

void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char* name, fmi2Status status,
          const char* fmt, std::va_list args) noexcept {
    char text[1024];
    std::vsnprintf(text, sizeof text, fmt, args);
    char escaped[2 * sizeof text];
    escape_percent(text, escaped, sizeof escaped);
    logger(env, name, status, kLogCategoryNames[static_cast<unsigned>(category_of(status))], escaped);
}

bool is_hex(char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F'); }
int hex_value(char c) { return c <= '9' ? c - '0' : (c | 0x20) - 'a' + 10; }

bool starts_with_nocase(const char* s, const char* prefix) {
    for (; *prefix; ++s, ++prefix)
        if (*s == '\0' || (*s | 0x20) != (*prefix | 0x20)) return false;
    return true;
}

// ---- byte layout of a serialized FMU state --------------------------------------------------------
// offset  size  field
//  0       8    magic "HERFMUST"
//  8       4    format version (kFormatVersion)
// 12       4    byte-order mark 0x01020304 (native order)
// 16       8    layout hash: FNV-1a of the GUID and every variable's name and type
// 24       8    total size in bytes, checksum included
// 32       ..   payload: phase u32, flags 4 x u8 (plant_ready, stop_time_defined, terminated, 0),
//               (flag 2: 1 for a Model Exchange instance's state; flag 3 is the stop reason: 0 none, else
//               the StepStatus of the discarded step),
//               f64 time, start_time, stop_time, last_successful_time, T1, T2,
//               HerState f64 time_s, q[6], energy_J, energy_cmd_J, damper_J, d_guess_m[2],
//               every parameter in table order: Real f64, Integer i32, Boolean u8, String u32 length + bytes
// end-8    8    FNV-1a checksum of all preceding bytes
constexpr char kMagic[8] = {'H', 'E', 'R', 'F', 'M', 'U', 'S', 'T'};
constexpr std::uint32_t kFormatVersion = 1;
constexpr std::uint32_t kByteOrderMark = 0x01020304u;
constexpr std::size_t kHeaderSize = 32;

// Guard: the serializer writes HerState field by field; a new field must be added to it.
struct HerStateLayout {
    double time_s;
    Eigen::Matrix<double, 6, 1> q;
    double energy_J, energy_cmd_J, damper_J;
    double d_guess_m[2];
};
static_assert(sizeof(HerState) == sizeof(HerStateLayout),
              "HerState changed: update the FMU state serializer in fmi2_instance.cpp");

constexpr std::uint64_t kFnvOffset = 1469598103934665603ull;
constexpr std::uint64_t kFnvPrime = 1099511628211ull;

std::uint64_t fnv1a(const void* data, std::size_t n, std::uint64_t h = kFnvOffset) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * kFnvPrime;
    return h;
}

std::uint64_t layout_hash() {
    std::uint64_t h = fnv1a(kGuid, std::strlen(kGuid));
    for (const VarInfo& v : kVariables) {
        h = fnv1a(v.name, std::strlen(v.name) + 1, h);
        const auto t = static_cast<unsigned char>(v.type);
        h = fnv1a(&t, 1, h);
    }
    return h;
}

class Writer {
public:
    explicit Writer(unsigned char* out) : out_(out) {}
    template <class T> void put(const T& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        if (out_) std::memcpy(out_ + n_, &v, sizeof v);
        n_ += sizeof v;
    }
    void bytes(const void* p, std::size_t k) {
        if (out_ && k) std::memcpy(out_ + n_, p, k);
        n_ += k;
    }
    std::size_t size() const { return n_; }
    unsigned char* data() const { return out_; }

private:
    unsigned char* out_;
    std::size_t n_ = 0;
};

class Reader {
public:
    Reader(const unsigned char* in, std::size_t n) : in_(in), n_(n) {}
    template <class T> bool get(T& v) {
        if (n_ - pos_ < sizeof v) return false;
        std::memcpy(&v, in_ + pos_, sizeof v);
        pos_ += sizeof v;
        return true;
    }
    bool real(double& v) { return get(v) && std::isfinite(v); }
    bool flag(bool& v) {
        std::uint8_t b = 0;
        if (!get(b) || b > 1) return false;
        v = b == 1;
        return true;
    }
    bool string(std::string& s, std::size_t max_len) {
        std::uint32_t len = 0;
        if (!get(len) || len > max_len || n_ - pos_ < len) return false;
        s.assign(reinterpret_cast<const char*>(in_ + pos_), len);
        pos_ += len;
        return true;
    }
    std::size_t pos() const { return pos_; }

private:
    const unsigned char* in_;
    std::size_t n_, pos_ = 0;
};

/// Writes or sizes (out == nullptr) the serialized form of s.
std::size_t write_snapshot(const Snapshot& s, unsigned char* out) {
    Writer w(out);
    w.bytes(kMagic, sizeof kMagic);
    w.put(kFormatVersion);
    w.put(kByteOrderMark);
    w.put(layout_hash());
    const std::size_t total_at = w.size();
    w.put(std::uint64_t{0});  // total size, patched below
    w.put(static_cast<std::uint32_t>(s.phase));
    const std::uint8_t flags[4] = {s.plant_ready, s.stop_time_defined, s.model_exchange, s.stop_reason};
    w.bytes(flags, sizeof flags);
    for (double v : {s.time, s.start_time, s.stop_time, s.last_successful_time, s.torque[0], s.torque[1]}) w.put(v);
    const HerState& st = s.plant_state;
    w.put(st.time_s);
    for (int i = 0; i < 6; ++i) w.put(st.q[i]);
    for (double v : {st.energy_J, st.energy_cmd_J, st.damper_J, st.d_guess_m[0], st.d_guess_m[1]}) w.put(v);
    HerParams params = s.params;
    TerrainSpec terrain = s.terrain;
    double torque[2] = {0.0, 0.0};
    const double F_hold = 0.0;
    HerOutputs outputs;
    Bindings b{&params, &terrain, torque, &outputs, &F_hold};
    for (const VarInfo& v : kVariables) {
        if (v.causality != Causality::parameter) continue;
        visit_variable(v.vr, b, [&](auto&& x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, double>) w.put(x);
            else if constexpr (std::is_same_v<T, TerrainKind> || std::is_same_v<T, int>) w.put(static_cast<std::int32_t>(x));
            else if constexpr (std::is_same_v<T, bool>) w.put(static_cast<std::uint8_t>(x ? 1 : 0));
            else if constexpr (std::is_same_v<T, std::string>) {
                w.put(static_cast<std::uint32_t>(x.size()));
                w.bytes(x.data(), x.size());
            }
            return 0;
        });
    }
    const std::uint64_t total = w.size() + sizeof(std::uint64_t);
    if (out) {
        std::memcpy(out + total_at, &total, sizeof total);
        const std::uint64_t sum = fnv1a(out, w.size());
        w.put(sum);
    } else {
        w.put(std::uint64_t{0});
    }
    return w.size();
}

bool known_phase(std::uint32_t p) {
    switch (p) {
        case kInstantiated: case kInitializationMode: case kStepComplete: case kStepFailed:
        case kStepCanceled: case kTerminated: case kError: case kEventMode: case kContinuousTimeMode:
            return true;
        default:
            return false;
    }
}

/// Same parameter values (compared through the table).
bool same_parameters(const HerParams& pa, const TerrainSpec& ta, const HerParams& pb, const TerrainSpec& tb) {
    HerParams a_params = pa, b_params = pb;
    TerrainSpec a_terrain = ta, b_terrain = tb;
    double torque[2] = {0.0, 0.0};
    const double F_hold = 0.0;
    HerOutputs outputs;
    Bindings a{&a_params, &a_terrain, torque, &outputs, &F_hold};
    Bindings b{&b_params, &b_terrain, torque, &outputs, &F_hold};
    for (const VarInfo& v : kVariables) {
        if (v.causality != Causality::parameter) continue;
        const bool same = visit_variable(v.vr, a, [&](auto&& x) {
            return visit_variable(v.vr, b, [&](auto&& y) {
                if constexpr (std::is_same_v<std::decay_t<decltype(x)>, std::decay_t<decltype(y)>>) return x == y;
                else return false;
            });
        });
        if (!same) return false;
    }
    return true;
}

}  // namespace

// ---- serialization --------------------------------------------------------------------------------

std::size_t serialized_size(const Snapshot& s) { return write_snapshot(s, nullptr); }

void serialize(const Snapshot& s, unsigned char* out) { write_snapshot(s, out); }

std::string deserialize(const unsigned char* in, std::size_t size, Snapshot& s) {
    if (in == nullptr) return "the serialized state is a null pointer";
    if (size < kHeaderSize + sizeof(std::uint64_t))
        return "the serialized state is truncated (" + std::to_string(size) + " bytes, less than the header)";
    Reader r(in, size);
    char magic[8];
    std::uint32_t version = 0, bom = 0;
    std::uint64_t hash = 0, total = 0;
    r.get(magic);
    r.get(version);
    r.get(bom);
    r.get(hash);
    r.get(total);
    if (std::memcmp(magic, kMagic, sizeof kMagic) != 0) return "the serialized state was not made by the HER FMU (bad magic)";
    if (bom != kByteOrderMark) return "the serialized state comes from a platform with another byte order";
    if (version != kFormatVersion)
        return "the serialized state has format version " + std::to_string(version) + ", this FMU reads version " +
               std::to_string(kFormatVersion);
    if (hash != layout_hash()) return "the serialized state belongs to another version of the HER FMU (GUID or variables differ)";
    if (total > size)
        return "the serialized state is truncated (" + std::to_string(size) + " bytes, its header says " +
               std::to_string(total) + ")";
    if (total < kHeaderSize + sizeof(std::uint64_t)) return "the serialized state is corrupted (impossible size)";
    std::uint64_t sum = 0;
    std::memcpy(&sum, in + total - sizeof sum, sizeof sum);
    if (sum != fnv1a(in, total - sizeof sum)) return "the serialized state is corrupted (checksum mismatch)";

    Reader p(in, total - sizeof sum);
    Snapshot out;
    for (std::size_t k = 0; k < kHeaderSize; ++k) {
        std::uint8_t skip = 0;
        p.get(skip);
    }
    std::uint32_t phase = 0;
    std::uint8_t flags[4] = {0, 0, 0, 0};
    bool ok = p.get(phase) && p.get(flags);
    if (!ok || !known_phase(phase)) return "the serialized state is corrupted (bad instance state)";
    if (flags[0] > 1 || flags[1] > 1 || flags[2] > 1 || flags[3] > static_cast<std::uint8_t>(StepStatus::Diverged))
        return "the serialized state is corrupted (bad flag)";
    out.phase = phase;
    out.plant_ready = flags[0] == 1;
    out.stop_time_defined = flags[1] == 1;
    out.model_exchange = flags[2] == 1;
    out.stop_reason = flags[3];
    HerState& st = out.plant_state;
    ok = p.real(out.time) && p.real(out.start_time) && p.real(out.stop_time) && p.real(out.last_successful_time) &&
         p.real(out.torque[0]) && p.real(out.torque[1]) && p.real(st.time_s);
    for (int i = 0; i < 6 && ok; ++i) ok = p.real(st.q[i]);
    ok = ok && p.real(st.energy_J) && p.real(st.energy_cmd_J) && p.real(st.damper_J) && p.real(st.d_guess_m[0]) &&
         p.real(st.d_guess_m[1]);
    if (!ok) return "the serialized state is corrupted (a time, input or plant state is missing or not finite)";
    double torque[2] = {0.0, 0.0};
    const double F_hold = 0.0;
    HerOutputs outputs;
    Bindings b{&out.params, &out.terrain, torque, &outputs, &F_hold};
    for (const VarInfo& v : kVariables) {
        if (v.causality != Causality::parameter) continue;
        const bool good = visit_variable(v.vr, b, [&](auto&& x) {
            using T = std::remove_reference_t<decltype(x)>;
            if constexpr (std::is_same_v<T, double>) {
                return p.real(x);
            } else if constexpr (std::is_same_v<T, TerrainKind>) {
                std::int32_t k = 0;
                if (!p.get(k) || k < 1 || k > 3) return false;
                x = static_cast<TerrainKind>(k);
                return true;
            } else if constexpr (std::is_same_v<T, int>) {
                std::int32_t k = 0;
                if (!p.get(k)) return false;
                x = k;
                return true;
            } else if constexpr (std::is_same_v<T, bool>) {
                return p.flag(x);
            } else if constexpr (std::is_same_v<T, std::string>) {
                return p.string(x, total);
            } else {
                return false;
            }
        });
        if (!good) return std::string("the serialized state is corrupted (parameter ") + v.name + ")";
    }
    if (p.pos() != total - sizeof sum) return "the serialized state is corrupted (unexpected trailing bytes)";
    s = std::move(out);
    return "";
}

// ---- resource location ----------------------------------------------------------------------------

std::string resource_directory(const char* location, std::string& dir) {
    dir.clear();
    if (location == nullptr || *location == '\0') return "";
    const char* path = location;
    if (starts_with_nocase(location, "file:")) {
        path = location + 5;
        if (path[0] == '/' && path[1] == '/') {  // authority: empty or localhost
            const char* host = path + 2;
            const char* slash = std::strchr(host, '/');
            const std::size_t host_len = slash ? static_cast<std::size_t>(slash - host) : std::strlen(host);
            if (host_len != 0 && !(host_len == 9 && starts_with_nocase(host, "localhost")))
                return std::string("fmuResourceLocation '") + location + "' names a remote host; only local file: URIs are supported";
            path = slash ? slash : host + host_len;
        }
    } else {
        for (const char* p = location; *p && *p != '/'; ++p)
            if (p[0] == ':' && p[1] == '/' && p[2] == '/')
                return std::string("fmuResourceLocation '") + location + "' is not a file: URI";
    }
    std::string out;
    for (const char* p = path; *p; ++p) {
        if (*p != '%') {
            out.push_back(*p);
            continue;
        }
        if (!is_hex(p[1]) || !is_hex(p[2]))
            return std::string("fmuResourceLocation '") + location + "' has a bad percent-encoding";
        const char c = static_cast<char>(hex_value(p[1]) * 16 + hex_value(p[2]));
        if (c == '\0') return std::string("fmuResourceLocation '") + location + "' encodes a NUL character";
        out.push_back(c);
        p += 2;
    }
    // "/C:/dir" (a Windows drive in a file URI) -> "C:/dir"
    if (out.size() >= 3 && out[0] == '/' && out[2] == ':' && ((out[1] | 0x20) >= 'a' && (out[1] | 0x20) <= 'z'))
        out.erase(0, 1);
    while (out.size() > 1 && out.back() == '/') out.pop_back();
    dir = std::move(out);
    return "";
}

// ---- instance -------------------------------------------------------------------------------------

Instance::Instance(const char* name, const fmi2CallbackFunctions& callbacks, bool logging_on, std::string resource_dir,
                   bool model_exchange)
    : name_(name ? name : "HER"),
      logger_(callbacks.logger),
      env_(callbacks.componentEnvironment),
      logging_on_(logging_on),
      categories_on_(kAllCategories),
      resource_dir_(std::move(resource_dir)),
      model_exchange_(model_exchange) {
    set_defaults();
}

Instance::~Instance() {
    free_owned_states();
    tag_ = 0;
}

Instance* Instance::from(fmi2Component c) noexcept {
    auto* inst = static_cast<Instance*>(c);
    if (inst == nullptr || inst->tag_ != kTag) return nullptr;
    return inst;
}

void Instance::set_defaults() {
    params_ = HerParams{};
    terrain_ = TerrainSpec{};
    torque_[0] = torque_[1] = 0.0;
    plant_ready_ = false;
    time_ = start_time_ = stop_time_ = last_successful_time_ = 0.0;
    stop_time_defined_ = false;
    stop_reason_ = StepStatus::Ok;
}

Bindings Instance::bindings(const double* F_hold, const double* der) noexcept {
    static_assert(std::is_same_v<fmi2ValueReference, unsigned int> && sizeof(unsigned int) == sizeof(std::uint32_t));
    // Outputs are only bound (and lazily recomputed by the plant) when the plant is initialized.
    const HerOutputs* out = !plant_ready_ ? &blank_outputs_ : stop_reason_ != StepStatus::Ok ? &final_outputs_
                                                                                              : &plant_.outputs();
    Bindings b{&params_, &terrain_, torque_, out, F_hold ? F_hold : &blank_F_hold_};
    if (der) b.der = der;
    return b;
}

bool Instance::reads_derivatives(const fmi2ValueReference vr[], std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i)
        if (derivative_index(vr[i]) >= 0) return true;
    return false;
}

// ---- logging --------------------------------------------------------------------------------------

void Instance::log(fmi2Status status, const char* fmt, ...) const noexcept {
    if (logger_ == nullptr) return;
    const unsigned bit = 1u << static_cast<unsigned>(category_of(status));
    const bool on = (categories_on_ & bit) != 0 && (status >= fmi2Discard || logging_on_);
    if (!on) return;
    std::va_list args;
    va_start(args, fmt);
    emit(logger_, env_, name_.c_str(), status, fmt, args);
    va_end(args);
}

bool Instance::event_logging() const noexcept {
    return logger_ != nullptr && logging_on_ && (categories_on_ & (1u << static_cast<unsigned>(LogCategory::Events)));
}

void Instance::log_event(const char* fmt, ...) const noexcept {
    if (!event_logging()) return;
    std::va_list args;
    va_start(args, fmt);
    emit(logger_, env_, name_.c_str(), fmi2OK, fmt, args);
    va_end(args);
}

fmi2Status Instance::set_debug_logging(bool on, std::size_t n, const fmi2String categories[]) {
    if (n > 0 && categories == nullptr) return error("fmi2SetDebugLogging", "categories[] is a null pointer");
    if (n == 0) {
        logging_on_ = on;
        categories_on_ = kAllCategories;
        return fmi2OK;
    }
    unsigned bits = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const char* c = categories[i];
        if (c == nullptr) return error("fmi2SetDebugLogging", "a category is a null pointer");
        std::size_t k = 0;
        while (k < kNumLogCategories && std::strcmp(c, kLogCategoryNames[k]) != 0) ++k;
        if (k == kNumLogCategories) {
            log(fmi2Error, "fmi2SetDebugLogging: unknown log category '%s' (known: logEvents, logStatusWarning, "
                           "logStatusDiscard, logStatusError, logStatusFatal, logAll)", c);
            return fmi2Error;
        }
        bits |= static_cast<LogCategory>(k) == LogCategory::All ? kAllCategories : (1u << k);
    }
    if (on) {
        categories_on_ |= bits;
        logging_on_ = true;
    } else {
        categories_on_ &= ~bits;
    }
    return fmi2OK;
}

fmi2Status Instance::error(const char* fn, const char* what) const noexcept {
    log(fmi2Error, "%s: %s", fn, what);
    return fmi2Error;
}

// ---- state machine --------------------------------------------------------------------------------

const char* Instance::phase_name(unsigned phase) noexcept {
    switch (phase) {
        case kInstantiated: return "Instantiated";
        case kInitializationMode: return "InitializationMode";
        case kStepComplete: return "StepComplete";
        case kStepInProgress: return "StepInProgress";
        case kStepFailed: return "StepFailed";
        case kStepCanceled: return "StepCanceled";
        case kTerminated: return "Terminated";
        case kError: return "Error";
        case kFatal: return "Fatal";
        case kEventMode: return "EventMode";
        case kContinuousTimeMode: return "ContinuousTimeMode";
        default: return "?";
    }
}

bool Instance::allowed(unsigned legal, const char* fn) const noexcept {
    if (phase_ & legal) return true;
    log(fmi2Error, "%s: illegal call in state %s", fn, phase_name(phase_));
    return false;
}

void Instance::after_call(fmi2Status status) noexcept {
    if (status == fmi2Fatal) phase_ = kFatal;
    else if (status == fmi2Error && phase_ != kFatal) phase_ = kError;
}

// ---- lifecycle ------------------------------------------------------------------------------------

fmi2Status Instance::setup_experiment(bool, double, double start, bool stop_defined, double stop) {
    const char* fn = "fmi2SetupExperiment";
    if (!std::isfinite(start)) {
        log(fmi2Error, "%s: startTime = %g is not finite", fn, start);
        return fmi2Error;
    }
    if (stop_defined && !(std::isfinite(stop) && stop >= start)) {
        log(fmi2Error, "%s: stopTime = %g must be finite and >= startTime = %g", fn, stop, start);
        return fmi2Error;
    }
    start_time_ = start;
    time_ = last_successful_time_ = start;
    stop_time_defined_ = stop_defined;
    stop_time_ = stop_defined ? stop : 0.0;
    return fmi2OK;
}

fmi2Status Instance::enter_initialization_mode() {
    phase_ = kInitializationMode;
    return fmi2OK;
}

fmi2Status Instance::ensure_plant(const char* fn) {
    if (plant_ready_) return fmi2OK;
    const std::string bad = validate(params_);
    if (!bad.empty()) {
        log(fmi2Error, "%s: %s", fn, bad.c_str());
        return fmi2Error;
    }
    const std::string err = plant_.initialize(params_, terrain_, resource_dir_);
    if (!err.empty()) {
        log(fmi2Error, "%s: plant initialization failed: %s", fn, err.c_str());
        return fmi2Error;
    }
    plant_.set_torques(torque_[0], torque_[1]);
    plant_ready_ = true;
    log_event("%s: plant initialized at x0 = %g m, F_hold = %g N", fn, params_.x0_m, plant_.holding_force_N());
    return fmi2OK;
}

fmi2Status Instance::exit_initialization_mode() {
    const fmi2Status s = ensure_plant("fmi2ExitInitializationMode");
    if (s != fmi2OK) return s;
    time_ = last_successful_time_ = start_time_;
    stop_reason_ = StepStatus::Ok;
    phase_ = model_exchange_ ? kEventMode : kStepComplete;
    return fmi2OK;
}

fmi2Status Instance::terminate() {
    phase_ = kTerminated;
    return fmi2OK;
}

fmi2Status Instance::reset() {
    set_defaults();
    phase_ = kInstantiated;
    return fmi2OK;
}

// ---- variables ------------------------------------------------------------------------------------

const VarInfo* Instance::readable(fmi2ValueReference vr, VarType type, const char* fn) const {
    if (vr >= kNumVariables) {
        log(fmi2Error, "%s: unknown value reference %u (this FMU has 0..%u)", fn, vr,
            static_cast<unsigned>(kNumVariables - 1));
        return nullptr;
    }
    const VarInfo& v = kVariables[vr];
    if (v.type != type) {
        log(fmi2Error, "%s: value reference %u (%s) is a %s, not a %s", fn, vr, v.name, str(v.type),
            str(type));
        return nullptr;
    }
    return &v;
}

const VarInfo* Instance::settable(fmi2ValueReference vr, VarType type, const char* fn) {
    const VarInfo* v = readable(vr, type, fn);
    if (v == nullptr) return nullptr;
    if (v->causality == Causality::parameter) {
        if (!(phase_ & (kInstantiated | kInitializationMode))) {
            log(fmi2Error, "%s: parameter %s (variability fixed) can only be set before fmi2ExitInitializationMode "
                           "(state is %s)", fn, v->name, phase_name(phase_));
            return nullptr;
        }
        return v;
    }
    if (v->causality == Causality::input) return v;
    log(fmi2Error, "%s: %s (causality %s) cannot be set", fn, v->name, str(v->causality));
    return nullptr;
}

fmi2Status Instance::prepare_read(const fmi2ValueReference vr[], std::size_t n, const char* fn) {
    bool needs_plant = false;
    for (std::size_t i = 0; i < n && !needs_plant; ++i)
        needs_plant = vr[i] < kNumVariables && (kVariables[vr[i]].causality == Causality::output ||
                                                kVariables[vr[i]].causality == Causality::local ||
                                                kVariables[vr[i]].causality == Causality::calculatedParameter);
    if (!needs_plant || plant_ready_) return fmi2OK;
    if (phase_ == kInitializationMode) return ensure_plant(fn);
    log(fmi2Error, "%s: outputs are not available, the plant was never initialized (state %s)", fn, phase_name(phase_));
    return fmi2Error;
}

namespace {

/// Copies the binding of vr into out when its C++ type belongs to FMI type V; false otherwise.
template <VarType V, class Out>
bool read_binding(std::uint32_t vr, Bindings& b, Out& out) {
    return visit_variable(vr, b, [&](auto&& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (V == VarType::Real && std::is_same_v<T, double>) {
            out = x;
            return true;
        } else if constexpr (V == VarType::Integer && (std::is_same_v<T, int> || std::is_same_v<T, TerrainKind>)) {
            out = static_cast<fmi2Integer>(x);
            return true;
        } else if constexpr (V == VarType::Boolean && std::is_same_v<T, bool>) {
            out = x ? fmi2True : fmi2False;
            return true;
        } else if constexpr (V == VarType::String && std::is_same_v<T, std::string>) {
            out = x.c_str();
            return true;
        } else {
            return false;
        }
    });
}

}  // namespace

#define HER_GETTER(method, Out, vtype, fn)                                                                    \
    fmi2Status Instance::method(const fmi2ValueReference vr[], std::size_t n, Out value[]) {                 \
        if (n == 0) return fmi2OK;                                                                            \
        if (vr == nullptr) return error(fn, "vr[] is a null pointer");                                       \
        if (value == nullptr) return error(fn, "value[] is a null pointer");                                 \
        const fmi2Status s = prepare_read(vr, n, fn);                                                         \
        if (s != fmi2OK) return s;                                                                            \
        const double F_hold = plant_ready_ ? plant_.holding_force_N() : 0.0;                                 \
        Eigen::Matrix<double, 6, 1> der = Eigen::Matrix<double, 6, 1>::Zero();                               \
        if (plant_ready_ && reads_derivatives(vr, n)) der = plant_.derivative(plant_.state());               \
        Bindings b = bindings(&F_hold, der.data());                                                           \
        for (std::size_t i = 0; i < n; ++i) {                                                                 \
            if (readable(vr[i], vtype, fn) == nullptr) return fmi2Error;                                     \
            if (!read_binding<vtype>(vr[i], b, value[i])) return error(fn, "internal error: binding type");  \
        }                                                                                                     \
        return fmi2OK;                                                                                        \
    }

HER_GETTER(get_real, fmi2Real, VarType::Real, "fmi2GetReal")
HER_GETTER(get_integer, fmi2Integer, VarType::Integer, "fmi2GetInteger")
HER_GETTER(get_boolean, fmi2Boolean, VarType::Boolean, "fmi2GetBoolean")
HER_GETTER(get_string, fmi2String, VarType::String, "fmi2GetString")
#undef HER_GETTER

fmi2Status Instance::set_real(const fmi2ValueReference vr[], std::size_t n, const fmi2Real value[], const char* fn) {
    if (n == 0) return fmi2OK;
    if (vr == nullptr) return error(fn, "vr[] is a null pointer");
    if (value == nullptr) return error(fn, "value[] is a null pointer");
    Bindings b = bindings(nullptr);
    bool inputs_changed = false;
    for (std::size_t i = 0; i < n; ++i) {
        const VarInfo* v = settable(vr[i], VarType::Real, fn);
        if (v == nullptr) return fmi2Error;
        if (!std::isfinite(value[i])) {
            log(fmi2Error, "%s: %s = %g is not finite", fn, v->name, value[i]);
            return fmi2Error;
        }
        visit_variable(vr[i], b, [&](auto&& x) {
            if constexpr (std::is_same_v<decltype(x), double&>) x = value[i];
            return 0;
        });
        if (v->causality == Causality::input) inputs_changed = true;
        else plant_ready_ = false;
    }
    if (inputs_changed && plant_ready_) plant_.set_torques(torque_[0], torque_[1]);
    return fmi2OK;
}

fmi2Status Instance::set_integer(const fmi2ValueReference vr[], std::size_t n, const fmi2Integer value[]) {
    const char* fn = "fmi2SetInteger";
    if (n == 0) return fmi2OK;
    if (vr == nullptr) return error(fn, "vr[] is a null pointer");
    if (value == nullptr) return error(fn, "value[] is a null pointer");
    Bindings b = bindings(nullptr);
    for (std::size_t i = 0; i < n; ++i) {
        const VarInfo* v = settable(vr[i], VarType::Integer, fn);
        if (v == nullptr) return fmi2Error;
        const bool ok = visit_variable(vr[i], b, [&](auto&& x) {
            using T = std::remove_reference_t<decltype(x)>;
            if constexpr (std::is_same_v<T, TerrainKind>) {
                if (value[i] < 1 || value[i] > 3) return false;
                x = static_cast<TerrainKind>(value[i]);
            } else if constexpr (std::is_same_v<T, int>) {
                x = value[i];
            }
            return true;
        });
        if (!ok) {
            log(fmi2Error, "%s: %s = %d is not a terrain kind (1 slope, 2 sine, 3 table)", fn, v->name, value[i]);
            return fmi2Error;
        }
        plant_ready_ = false;
    }
    return fmi2OK;
}

fmi2Status Instance::set_boolean(const fmi2ValueReference vr[], std::size_t n, const fmi2Boolean value[]) {
    const char* fn = "fmi2SetBoolean";
    if (n == 0) return fmi2OK;
    if (vr == nullptr) return error(fn, "vr[] is a null pointer");
    if (value == nullptr) return error(fn, "value[] is a null pointer");
    Bindings b = bindings(nullptr);
    for (std::size_t i = 0; i < n; ++i) {
        if (settable(vr[i], VarType::Boolean, fn) == nullptr) return fmi2Error;
        visit_variable(vr[i], b, [&](auto&& x) {
            if constexpr (std::is_same_v<decltype(x), bool&>) x = value[i] != fmi2False;
            return 0;
        });
        plant_ready_ = false;
    }
    return fmi2OK;
}

fmi2Status Instance::set_string(const fmi2ValueReference vr[], std::size_t n, const fmi2String value[]) {
    const char* fn = "fmi2SetString";
    if (n == 0) return fmi2OK;
    if (vr == nullptr) return error(fn, "vr[] is a null pointer");
    if (value == nullptr) return error(fn, "value[] is a null pointer");
    Bindings b = bindings(nullptr);
    for (std::size_t i = 0; i < n; ++i) {
        const VarInfo* v = settable(vr[i], VarType::String, fn);
        if (v == nullptr) return fmi2Error;
        if (value[i] == nullptr) {
            log(fmi2Error, "%s: the value of %s is a null pointer", fn, v->name);
            return fmi2Error;
        }
        visit_variable(vr[i], b, [&](auto&& x) {
            if constexpr (std::is_same_v<decltype(x), std::string&>) x = value[i];
            return 0;
        });
        plant_ready_ = false;
    }
    return fmi2OK;
}

// ---- co-simulation --------------------------------------------------------------------------------

fmi2Status Instance::do_step(double t, double h) {
    const char* fn = "fmi2DoStep";
    if (!(std::isfinite(h) && h > 0.0)) {
        log(fmi2Error, "%s: communicationStepSize = %g must be positive and finite", fn, h);
        return fmi2Error;
    }
    const double tol = 1e-9 * std::fmax(1.0, std::fabs(time_));
    if (!(std::fabs(t - time_) <= tol)) {
        log(fmi2Error, "%s: currentCommunicationPoint = %.17g does not match the FMU time %.17g", fn, t, time_);
        return fmi2Error;
    }
    if (stop_time_defined_ && t + h > stop_time_ + 1e-9 * std::fmax(1.0, std::fabs(stop_time_))) {
        log(fmi2Error, "%s: the step to %.17g goes beyond stopTime = %.17g", fn, t + h, stop_time_);
        return fmi2Error;
    }
    plant_.set_torques(torque_[0], torque_[1]);
    const double t0 = plant_.state().time_s;
    const StepStatus status = plant_.step(h);
    if (status == StepStatus::Ok) {
        time_ = last_successful_time_ = t + h;
        if (event_logging()) log_event("%s: t = %.17g", fn, time_);
        return fmi2OK;
    }
    time_ = last_successful_time_ = t + (plant_.state().time_s - t0);
    phase_ = kStepFailed;
    latch_stop(status);
    switch (status) {
        case StepStatus::Flipped:
            log(fmi2Discard, "%s: the robot flipped over (|alpha| > 90 deg) at t = %.17g s; the run ends", fn, time_);
            break;
        case StepStatus::EndOfTerrain:
            log(fmi2Discard, "%s: a wheel reached the end of the terrain at t = %.17g s; the run ends", fn, time_);
            break;
        default:
            log(fmi2Discard, "%s: the plant state diverged (not finite) after t = %.17g s; restore an FMU state "
                             "or reduce solver.max_step", fn, time_);
            break;
    }
    return fmi2Discard;
}

void Instance::latch_stop(StepStatus reason) noexcept {
    final_outputs_ = plant_.outputs();
    if (reason == StepStatus::Flipped) final_outputs_.flipped = true;
    if (reason == StepStatus::EndOfTerrain) final_outputs_.end_of_terrain = true;
    stop_reason_ = reason;
}

fmi2Status Instance::get_status(int kind, fmi2Status* value) {
    if (value == nullptr) return error("fmi2GetStatus", "value is a null pointer");
    log(fmi2Discard, "fmi2GetStatus: status kind %d is not available (fmi2DoStep never returns fmi2Pending)",
        kind);
    return fmi2Discard;
}

fmi2Status Instance::get_real_status(int kind, fmi2Real* value) {
    if (value == nullptr) return error("fmi2GetRealStatus", "value is a null pointer");
    if (kind == static_cast<int>(fmi2LastSuccessfulTime)) {
        *value = last_successful_time_;
        return fmi2OK;
    }
    log(fmi2Discard, "fmi2GetRealStatus: status kind %d is not available (only fmi2LastSuccessfulTime)",
        kind);
    return fmi2Discard;
}

fmi2Status Instance::get_integer_status(int kind, fmi2Integer* value) {
    if (value == nullptr) return error("fmi2GetIntegerStatus", "value is a null pointer");
    log(fmi2Discard, "fmi2GetIntegerStatus: status kind %d is not available", kind);
    return fmi2Discard;
}

fmi2Status Instance::get_boolean_status(int kind, fmi2Boolean* value) {
    if (value == nullptr) return error("fmi2GetBooleanStatus", "value is a null pointer");
    if (kind == static_cast<int>(fmi2Terminated)) {
        *value = terminated() ? fmi2True : fmi2False;
        return fmi2OK;
    }
    log(fmi2Discard, "fmi2GetBooleanStatus: status kind %d is not available (only fmi2Terminated)",
        kind);
    return fmi2Discard;
}

fmi2Status Instance::get_string_status(int kind, fmi2String* value) {
    if (value == nullptr) return error("fmi2GetStringStatus", "value is a null pointer");
    log(fmi2Discard, "fmi2GetStringStatus: status kind %d is not available (fmi2DoStep is synchronous)",
        kind);
    return fmi2Discard;
}

// ---- model exchange -------------------------------------------------------------------------------

fmi2Status Instance::need_plant(const char* fn) {
    if (plant_ready_) return fmi2OK;
    if (phase_ == kInitializationMode) return ensure_plant(fn);
    log(fmi2Error, "%s: the plant was never initialized (state %s)", fn, phase_name(phase_));
    return fmi2Error;
}

fmi2Status Instance::enter_event_mode() {
    phase_ = kEventMode;
    return fmi2OK;
}

fmi2Status Instance::new_discrete_states(fmi2EventInfo* info) {
    if (info == nullptr) return error("fmi2NewDiscreteStates", "fmi2eventInfo is a null pointer");
    // No discrete states, no event indicators, no time events: nothing changes at an event.
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = terminated() ? fmi2True : fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status Instance::enter_continuous_time_mode() {
    phase_ = kContinuousTimeMode;
    return fmi2OK;
}

fmi2Status Instance::completed_integrator_step(fmi2Boolean* enter_event_mode, fmi2Boolean* terminate_simulation) {
    const char* fn = "fmi2CompletedIntegratorStep";
    if (enter_event_mode == nullptr || terminate_simulation == nullptr)
        return error(fn, "enterEventMode or terminateSimulation is a null pointer");
    *enter_event_mode = fmi2False;
    *terminate_simulation = fmi2False;
    if (terminated()) {
        *terminate_simulation = fmi2True;
        return fmi2OK;
    }
    const HerState& st = plant_.state();
    if (!st.q.allFinite()) {
        log(fmi2Discard, "%s: the plant state is not finite at t = %.17g s", fn, time_);
        *terminate_simulation = fmi2True;
        return fmi2Discard;
    }
    const HerOutputs& o = plant_.outputs();
    StepStatus reason = StepStatus::Ok;
    if (o.flipped) reason = StepStatus::Flipped;
    else if (o.end_of_terrain) reason = StepStatus::EndOfTerrain;
    if (reason == StepStatus::Ok) return fmi2OK;
    last_successful_time_ = time_;
    latch_stop(reason);
    *terminate_simulation = fmi2True;
    log(fmi2Warning, "%s: %s at t = %.17g s; terminateSimulation", fn,
        reason == StepStatus::Flipped ? "the robot flipped over (|alpha| > 90 deg)" : "a wheel reached the end of the terrain",
        time_);
    return fmi2OK;
}

fmi2Status Instance::set_time(double t) {
    if (!std::isfinite(t)) {
        log(fmi2Error, "fmi2SetTime: time = %g is not finite", t);
        return fmi2Error;
    }
    time_ = t;
    if (plant_ready_) {
        HerState s = plant_.state();
        s.time_s = t;
        plant_.set_state(s);
    }
    return fmi2OK;
}

namespace {

fmi2Status check_state_array(const Instance& in, const void* p, std::size_t nx, const char* fn, const char* what) {
    if (nx != kNumStates) {
        char text[160];
        std::snprintf(text, sizeof text, "nx = %zu, this FMU has %zu continuous states", nx, kNumStates);
        return in.error(fn, text);
    }
    if (p == nullptr) return in.error(fn, what);
    return fmi2OK;
}

}  // namespace

fmi2Status Instance::set_continuous_states(const fmi2Real x[], std::size_t nx) {
    const char* fn = "fmi2SetContinuousStates";
    fmi2Status st = check_state_array(*this, x, nx, fn, "x[] is a null pointer");
    if (st != fmi2OK) return st;
    for (std::size_t i = 0; i < nx; ++i) {
        if (!std::isfinite(x[i])) {
            log(fmi2Error, "%s: %s = %g is not finite", fn, kVariables[kStateVr[i]].name, x[i]);
            return fmi2Error;
        }
    }
    HerState s = plant_.state();  // keeps the internal warm start of the wheel-position solve
    for (std::size_t i = 0; i < nx; ++i) s.q[static_cast<Eigen::Index>(i)] = x[i];
    plant_.set_state(s);
    return fmi2OK;
}

fmi2Status Instance::get_derivatives(fmi2Real dx[], std::size_t nx) {
    const char* fn = "fmi2GetDerivatives";
    fmi2Status st = check_state_array(*this, dx, nx, fn, "derivatives[] is a null pointer");
    if (st != fmi2OK) return st;
    st = need_plant(fn);  // legal in the Error state, reachable before (or after a reset of) the initialization
    if (st != fmi2OK) return st;
    const Eigen::Matrix<double, 6, 1> d = plant_.derivative(plant_.state());
    for (std::size_t i = 0; i < nx; ++i) dx[i] = d[static_cast<Eigen::Index>(i)];
    if (!terminated() && plant_.outputs().end_of_terrain) {
        log(fmi2Discard, "%s: a wheel is outside the terrain at t = %.17g s", fn, time_);
        return fmi2Discard;
    }
    if (!d.allFinite()) {
        log(fmi2Discard, "%s: the derivatives are not finite at t = %.17g s", fn, time_);
        return fmi2Discard;
    }
    return fmi2OK;
}

fmi2Status Instance::get_event_indicators(fmi2Real z[], std::size_t nz) {
    (void)z;
    if (nz != 0) {
        log(fmi2Error, "fmi2GetEventIndicators: ni = %zu, this FMU has no event indicators", nz);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status Instance::get_continuous_states(fmi2Real x[], std::size_t nx) {
    const char* fn = "fmi2GetContinuousStates";
    fmi2Status st = check_state_array(*this, x, nx, fn, "x[] is a null pointer");
    if (st != fmi2OK) return st;
    st = need_plant(fn);
    if (st != fmi2OK) return st;
    for (std::size_t i = 0; i < nx; ++i) x[i] = plant_.state().q[static_cast<Eigen::Index>(i)];
    return fmi2OK;
}

fmi2Status Instance::get_nominals_of_continuous_states(fmi2Real x_nominal[], std::size_t nx) {
    fmi2Status st = check_state_array(*this, x_nominal, nx, "fmi2GetNominalsOfContinuousStates",
                                      "x_nominal[] is a null pointer");
    if (st != fmi2OK) return st;
    for (std::size_t i = 0; i < nx; ++i) x_nominal[i] = 1.0;
    return fmi2OK;
}

fmi2Status Instance::get_directional_derivative(const fmi2ValueReference unknown[], std::size_t n_unknown,
                                                const fmi2ValueReference known[], std::size_t n_known,
                                                const fmi2Real dv_known[], fmi2Real dv_unknown[]) {
    const char* fn = "fmi2GetDirectionalDerivative";
    if (!model_exchange_)
        return error(fn, "directional derivatives are provided by Model Exchange instances only "
                         "(CoSimulation providesDirectionalDerivative=false)");
    if (n_unknown == 0) return fmi2OK;
    if (unknown == nullptr || dv_unknown == nullptr) return error(fn, "vUnknown_ref[] or dvUnknown[] is a null pointer");
    if (n_known > 0 && (known == nullptr || dv_known == nullptr))
        return error(fn, "vKnown_ref[] or dvKnown[] is a null pointer");
    // Knowns: states (index 0..5 of p) and inputs T1, T2 (index 6, 7).
    constexpr std::uint32_t kT1 = 27, kT2 = 28;
    static_assert(kVariables[kT1].causality == Causality::input && kVariables[kT2].causality == Causality::input,
                  "T1, T2 rows moved: update get_directional_derivative");
    int where[2 * kNumStates + 2];
    const std::size_t nk = std::min<std::size_t>(n_known, sizeof where / sizeof where[0]);
    if (n_known > nk) return error(fn, "too many knowns (a state or input may appear once)");
    for (std::size_t k = 0; k < n_known; ++k) {
        const int i = state_index(known[k]);
        where[k] = i >= 0 ? i : known[k] == kT1 ? 6 : known[k] == kT2 ? 7 : -1;
        if (where[k] < 0) {
            log(fmi2Error, "%s: known value reference %u (%s) is neither a continuous state nor an input", fn,
                known[k], known[k] < kNumVariables ? kVariables[known[k]].name : "unknown");
            return fmi2Error;
        }
        if (!std::isfinite(dv_known[k])) {
            log(fmi2Error, "%s: dvKnown[%zu] = %g is not finite", fn, k, dv_known[k]);
            return fmi2Error;
        }
    }
    for (std::size_t u = 0; u < n_unknown; ++u) {
        const fmi2ValueReference vr = unknown[u];
        const bool ok = vr < kNumVariables && kVariables[vr].type == VarType::Real &&
                        (kVariables[vr].causality == Causality::output || derivative_index(vr) >= 0);
        if (!ok) {
            log(fmi2Error, "%s: unknown value reference %u (%s) is neither a state derivative nor a Real output", fn,
                vr, vr < kNumVariables ? kVariables[vr].name : "unknown");
            return fmi2Error;
        }
    }
    fmi2Status st = need_plant(fn);
    if (st != fmi2OK) return st;

    const HerState saved = plant_.state();
    double p0[kNumStates + 2];
    for (std::size_t i = 0; i < kNumStates; ++i) p0[i] = saved.q[static_cast<Eigen::Index>(i)];
    p0[6] = torque_[0];
    p0[7] = torque_[1];
    std::vector<double> plus(n_unknown), minus(n_unknown);
    // Evaluates every unknown at the plant state/inputs p (the warm start stays the saved one).
    auto evaluate = [&](const double* p, std::vector<double>& out) {
        HerState s = saved;
        for (std::size_t i = 0; i < kNumStates; ++i) s.q[static_cast<Eigen::Index>(i)] = p[i];
        plant_.set_state(s);
        plant_.set_torques(p[6], p[7]);
        const Eigen::Matrix<double, 6, 1> der = plant_.derivative(plant_.state());
        const double F_hold = plant_.holding_force_N();
        Bindings b{&params_, &terrain_, torque_, &plant_.outputs(), &F_hold, der.data()};
        for (std::size_t u = 0; u < n_unknown; ++u) {
            visit_variable(unknown[u], b, [&](auto&& x) {
                if constexpr (std::is_same_v<std::decay_t<decltype(x)>, double>) out[u] = x;
                return 0;
            });
        }
    };
    for (std::size_t u = 0; u < n_unknown; ++u) dv_unknown[u] = 0.0;
    for (std::size_t k = 0; k < n_known; ++k) {
        if (dv_known[k] == 0.0) continue;
        const int j = where[k];
        const double step = 1e-6 * std::fmax(1.0, std::fabs(p0[j]));
        double p[kNumStates + 2];
        std::copy(p0, p0 + kNumStates + 2, p);
        p[j] = p0[j] + step;
        evaluate(p, plus);
        p[j] = p0[j] - step;
        evaluate(p, minus);
        const double scale = dv_known[k] / ((p0[j] + step) - (p0[j] - step));
        for (std::size_t u = 0; u < n_unknown; ++u) dv_unknown[u] += scale * (plus[u] - minus[u]);
    }
    plant_.set_state(saved);
    plant_.set_torques(torque_[0], torque_[1]);
    for (std::size_t u = 0; u < n_unknown; ++u) {
        if (!std::isfinite(dv_unknown[u])) {
            log(fmi2Discard, "%s: the derivative of %s is not finite at t = %.17g s", fn, kVariables[unknown[u]].name,
                time_);
            return fmi2Discard;
        }
    }
    return fmi2OK;
}

// ---- FMU state ------------------------------------------------------------------------------------

namespace {

/// Every live FMU state of this library with the instance that made it. A handle is looked up here
/// before it is dereferenced, so a freed, foreign or garbage pointer is refused without being read
/// (checking a tag inside the pointee read freed memory). States stay usable by every instance of the
/// library (FMI importers may restore one instance's state in another); fmi2FreeInstance frees those
/// its instance still owns. The one process-wide table of the FMU; a mutex guards it for instances
/// used from several threads.
struct StateRegistry {
    std::mutex mutex;
    std::unordered_map<const Snapshot*, const Instance*> owner;
};

StateRegistry& state_registry() {
    static StateRegistry r;
    return r;
}

bool is_live_state(const Snapshot* s) {
    StateRegistry& r = state_registry();
    const std::lock_guard<std::mutex> lock(r.mutex);
    return r.owner.count(s) != 0;
}

/// Takes ownership of a new state; registers it or throws std::bad_alloc (then it is deleted).
Snapshot* register_state(std::unique_ptr<Snapshot> s, const Instance* owner) {
    StateRegistry& r = state_registry();
    const std::lock_guard<std::mutex> lock(r.mutex);
    r.owner.emplace(s.get(), owner);
    return s.release();
}

void release_state(Snapshot* s) {
    {
        StateRegistry& r = state_registry();
        const std::lock_guard<std::mutex> lock(r.mutex);
        r.owner.erase(s);
    }
    s->tag = 0;
    delete s;
}

}  // namespace

void Instance::free_owned_states() noexcept {
    StateRegistry& r = state_registry();
    const std::lock_guard<std::mutex> lock(r.mutex);
    for (auto it = r.owner.begin(); it != r.owner.end();) {
        if (it->second == this) {
            Snapshot* s = const_cast<Snapshot*>(it->first);
            it = r.owner.erase(it);
            s->tag = 0;
            delete s;
        } else {
            ++it;
        }
    }
}

Snapshot* Instance::snapshot_from(fmi2FMUstate state, const char* fn) const {
    auto* s = static_cast<Snapshot*>(state);
    if (s == nullptr) {
        error(fn, "FMUstate is a null pointer");
        return nullptr;
    }
    if (!is_live_state(s)) {
        error(fn, "FMUstate was not made by this FMU (or was already freed)");
        return nullptr;
    }
    return s;
}

void Instance::take(Snapshot& s) const {
    s.phase = phase_;
    s.params = params_;
    s.terrain = terrain_;
    s.torque[0] = torque_[0];
    s.torque[1] = torque_[1];
    s.plant_ready = plant_ready_;
    s.plant_state = plant_ready_ ? plant_.state() : HerState{};
    s.time = time_;
    s.start_time = start_time_;
    s.stop_time = stop_time_;
    s.last_successful_time = last_successful_time_;
    s.stop_time_defined = stop_time_defined_;
    s.stop_reason = static_cast<std::uint8_t>(stop_reason_);
    s.model_exchange = model_exchange_;
}

fmi2Status Instance::restore(const Snapshot& s) {
    const char* fn = "fmi2SetFMUstate";
    if (s.model_exchange != model_exchange_)
        return error(fn, s.model_exchange ? "the FMU state was made by a Model Exchange instance, this one is Co-Simulation"
                                          : "the FMU state was made by a Co-Simulation instance, this one is Model Exchange");
    if (s.plant_ready) {
        if (!plant_ready_ || !same_parameters(params_, terrain_, s.params, s.terrain)) {
            params_ = s.params;
            terrain_ = s.terrain;
            plant_ready_ = false;
            const fmi2Status st = ensure_plant(fn);
            if (st != fmi2OK) return st;
        }
        plant_.set_state(s.plant_state);
        plant_.set_torques(s.torque[0], s.torque[1]);
    } else {
        plant_ready_ = false;
    }
    params_ = s.params;
    terrain_ = s.terrain;
    torque_[0] = s.torque[0];
    torque_[1] = s.torque[1];
    time_ = s.time;
    start_time_ = s.start_time;
    stop_time_ = s.stop_time;
    last_successful_time_ = s.last_successful_time;
    stop_time_defined_ = s.stop_time_defined;
    stop_reason_ = StepStatus::Ok;
    if (s.plant_ready && s.stop_reason != 0) latch_stop(static_cast<StepStatus>(s.stop_reason));
    phase_ = s.phase;
    return fmi2OK;
}

fmi2Status Instance::get_fmu_state(fmi2FMUstate* state) {
    const char* fn = "fmi2GetFMUstate";
    if (state == nullptr) return error(fn, "FMUstate is a null pointer");
    Snapshot* s = nullptr;
    if (*state != nullptr) {
        s = snapshot_from(*state, fn);
        if (s == nullptr) return fmi2Error;
    } else {
        s = register_state(std::make_unique<Snapshot>(), this);
    }
    take(*s);
    *state = s;
    return fmi2OK;
}

fmi2Status Instance::set_fmu_state(fmi2FMUstate state) {
    const Snapshot* s = snapshot_from(state, "fmi2SetFMUstate");
    if (s == nullptr) return fmi2Error;
    return restore(*s);
}

fmi2Status Instance::free_fmu_state(fmi2FMUstate* state) {
    if (state == nullptr || *state == nullptr) return fmi2OK;
    Snapshot* s = snapshot_from(*state, "fmi2FreeFMUstate");
    if (s == nullptr) return fmi2Error;
    release_state(s);
    *state = nullptr;
    return fmi2OK;
}

fmi2Status Instance::serialized_fmu_state_size(fmi2FMUstate state, std::size_t* size) {
    const char* fn = "fmi2SerializedFMUstateSize";
    if (size == nullptr) return error(fn, "size is a null pointer");
    const Snapshot* s = snapshot_from(state, fn);
    if (s == nullptr) return fmi2Error;
    *size = serialized_size(*s);
    return fmi2OK;
}

fmi2Status Instance::serialize_fmu_state(fmi2FMUstate state, fmi2Byte out[], std::size_t size) {
    const char* fn = "fmi2SerializeFMUstate";
    const Snapshot* s = snapshot_from(state, fn);
    if (s == nullptr) return fmi2Error;
    if (out == nullptr) return error(fn, "serializedState is a null pointer");
    const std::size_t need = serialized_size(*s);
    if (size < need) {
        log(fmi2Error, "%s: the buffer holds %zu bytes, the state needs %zu (fmi2SerializedFMUstateSize)", fn, size,
            need);
        return fmi2Error;
    }
    serialize(*s, reinterpret_cast<unsigned char*>(out));
    return fmi2OK;
}

fmi2Status Instance::deserialize_fmu_state(const fmi2Byte in[], std::size_t size, fmi2FMUstate* state) {
    const char* fn = "fmi2DeSerializeFMUstate";
    if (state == nullptr) return error(fn, "FMUstate is a null pointer");
    Snapshot* target = nullptr;
    if (*state != nullptr) {
        target = snapshot_from(*state, fn);
        if (target == nullptr) return fmi2Error;
    }
    Snapshot parsed;
    const std::string bad = deserialize(reinterpret_cast<const unsigned char*>(in), size, parsed);
    if (!bad.empty()) return error(fn, bad.c_str());
    if (target == nullptr) target = register_state(std::make_unique<Snapshot>(), this);
    *target = std::move(parsed);
    *state = target;
    return fmi2OK;
}

}  // namespace her::fmi
