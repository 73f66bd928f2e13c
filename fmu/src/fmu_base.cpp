// The model-independent instance layer (see fmu_base.hpp): logging, state machine, argument checks and the
// resource location. Messages are formatted into stack buffers: logging never allocates.
#include "fmu_base.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <utility>

namespace her::fmi {
namespace {

constexpr unsigned kAllCategories = (1u << kNumLogCategories) - 1u;

LogCategory category_of(Status s) {
    switch (s) {
        case kWarning: return LogCategory::StatusWarning;
        case kDiscard: return LogCategory::StatusDiscard;
        case kError: return LogCategory::StatusError;
        case kFatal: return LogCategory::StatusFatal;
        default: return LogCategory::Events;
    }
}

void vemit(const LogSink& sink, const char* name, Status status, const char* fmt, std::va_list args) noexcept {
    if (sink.emit == nullptr) return;
    char text[1024];
    std::vsnprintf(text, sizeof text, fmt, args);
    sink.emit(sink, name, status, kLogCategoryNames[static_cast<unsigned>(category_of(status))], text);
}

bool is_hex(char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F'); }
int hex_value(char c) { return c <= '9' ? c - '0' : (c | 0x20) - 'a' + 10; }

bool starts_with_nocase(const char* s, const char* prefix) {
    for (; *prefix; ++s, ++prefix)
        if (*s == '\0' || (*s | 0x20) != (*prefix | 0x20)) return false;
    return true;
}

}  // namespace

bool known_phase(std::uint32_t p) noexcept {
    switch (p) {
        case kInstantiated: case kInitializationMode: case kStepComplete: case kStepFailed:
        case kStepCanceled: case kTerminated: case kErrorState: case kEventMode: case kContinuousTimeMode:
            return true;
        default:
            return false;
    }
}

void emit_message(const LogSink& sink, const char* instance_name, Status status, const char* fmt, ...) noexcept {
    std::va_list args;
    va_start(args, fmt);
    vemit(sink, instance_name, status, fmt, args);
    va_end(args);
}

// ---- instance -------------------------------------------------------------------------------------

InstanceBase::InstanceBase(std::uint64_t tag, const char* name, LogSink sink, bool logging_on, int fmi_version)
    : tag_(tag),
      name_(name ? name : "HER"),
      sink_(sink),
      logging_on_(logging_on),
      categories_on_(kAllCategories),
      fmi_version_(fmi_version) {}

InstanceBase::~InstanceBase() { tag_ = 0; }

// ---- logging --------------------------------------------------------------------------------------

void InstanceBase::vlog(Status status, const char* fmt, std::va_list args) const noexcept {
    vemit(sink_, name_.c_str(), status, fmt, args);
}

void InstanceBase::log(Status status, const char* fmt, ...) const noexcept {
    if (sink_.emit == nullptr) return;
    const unsigned bit = 1u << static_cast<unsigned>(category_of(status));
    const bool on = (categories_on_ & bit) != 0 && (status >= kDiscard || logging_on_);
    if (!on) return;
    std::va_list args;
    va_start(args, fmt);
    vlog(status, fmt, args);
    va_end(args);
}

bool InstanceBase::event_logging() const noexcept {
    return sink_.emit != nullptr && logging_on_ &&
           (categories_on_ & (1u << static_cast<unsigned>(LogCategory::Events)));
}

void InstanceBase::log_event(const char* fmt, ...) const noexcept {
    if (!event_logging()) return;
    std::va_list args;
    va_start(args, fmt);
    vlog(kOK, fmt, args);
    va_end(args);
}

Status InstanceBase::set_debug_logging(bool on, std::size_t n, const char* const categories[], const char* fn) {
    if (n > 0 && null_pointer(categories, fn, "categories[]")) return kError;
    if (n == 0) {
        logging_on_ = on;
        categories_on_ = kAllCategories;
        return kOK;
    }
    unsigned bits = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const char* c = categories[i];
        if (null_pointer(c, fn, "a category")) return kError;
        std::size_t k = 0;
        while (k < kNumLogCategories && std::strcmp(c, kLogCategoryNames[k]) != 0) ++k;
        if (k == kNumLogCategories) {
            log(kError, "%s: unknown log category '%s' (known: logEvents, logStatusWarning, "
                        "logStatusDiscard, logStatusError, logStatusFatal, logAll)", fn, c);
            return kError;
        }
        bits |= static_cast<LogCategory>(k) == LogCategory::All ? kAllCategories : (1u << k);
    }
    if (on) {
        categories_on_ |= bits;
        logging_on_ = true;
    } else {
        categories_on_ &= ~bits;
    }
    return kOK;
}

// ---- argument checks ------------------------------------------------------------------------------

Status InstanceBase::error(const char* fn, const char* what) const noexcept {
    log(kError, "%s: %s", fn, what);
    return kError;
}

bool InstanceBase::null_pointer(const void* p, const char* fn, const char* what) const noexcept {
    if (p != nullptr) return false;
    log(kError, "%s: %s is a null pointer", fn, what);
    return true;
}

bool InstanceBase::invalid_number(double v, const char* fn, const char* what) const noexcept {
    if (std::isfinite(v)) return false;
    log(kError, "%s: %s = %g is not finite", fn, what, v);
    return true;
}

bool InstanceBase::wrong_size(std::size_t n, std::size_t expected, const char* fn, const char* what,
                              const char* of_what) const noexcept {
    if (n == expected) return false;
    log(kError, "%s: %s = %zu, this FMU has %zu %s", fn, what, n, expected, of_what);
    return true;
}

// ---- state machine --------------------------------------------------------------------------------

const char* InstanceBase::phase_name(unsigned phase) const noexcept {
    switch (phase) {
        case kInstantiated: return "Instantiated";
        case kInitializationMode: return "InitializationMode";
        case kStepComplete: return fmi_version_ >= 3 ? "StepMode" : "StepComplete";
        case kStepInProgress: return "StepInProgress";
        case kStepFailed: return fmi_version_ >= 3 ? "StepMode (after a discarded step)" : "StepFailed";
        case kStepCanceled: return "StepCanceled";
        case kTerminated: return "Terminated";
        case kErrorState: return "Error";
        case kFatalState: return "Fatal";
        case kEventMode: return "EventMode";
        case kContinuousTimeMode: return "ContinuousTimeMode";
        default: return "?";
    }
}

bool InstanceBase::refuse_illegal_call(const char* fn) const noexcept {
    log(kError, "%s: illegal call in state %s", fn, phase_name(phase_));
    return false;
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

std::string resource_path(const char* path, std::string& dir) {
    dir.clear();
    if (path == nullptr || *path == '\0') return "";
    dir = path;
    while (dir.size() > 1 && (dir.back() == '/' || dir.back() == '\\')) dir.pop_back();
    return "";
}

}  // namespace her::fmi
