// The model-independent part of an FMU instance, shared by the FMI 2.0 and FMI 3.0 layers and usable
// by any model of this CMake project: the instance tag, logging through the importer's callback with
// the log categories, the lifecycle state machine (a bitmask of legal states per call, as in the
// modelica Reference-FMUs) and small argument checks (Reference-FMUs' nullPointer(), invalidNumber()).
// It knows neither the model nor the FMI standard's C types: statuses are `Status` (the numeric values
// of fmi2Status and fmi3Status), and the standard's logger is reached through a `LogSink` adapter.
#pragma once

#include <cstdarg>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <new>
#include <string>

#if defined(__MINGW32__) && defined(__GNUC__)
// MinGW-w64 with __USE_MINGW_ANSI_STDIO=1 (fmu/cmake/x86_64-w64-mingw32.cmake): C99 vsnprintf (%zu)
#define HER_PRINTF_FORMAT(fmt, args) __attribute__((format(gnu_printf, fmt, args)))
#elif defined(__GNUC__) || defined(__clang__)
#define HER_PRINTF_FORMAT(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define HER_PRINTF_FORMAT(fmt, args)
#endif

namespace her::fmi {

/// Status of a call; the values of fmi2Status and fmi3Status (OK 0 ... Fatal 4).
enum Status : int { kOK = 0, kWarning = 1, kDiscard = 2, kError = 3, kFatal = 4 };

/// The FMI 2.0 Co-Simulation (4.2.4), Model Exchange (3.2.3) and FMI 3.0 (3.2, 4.2) states, one bit each.
/// FMI 3.0's Step Mode is kStepComplete; kStepFailed is the Step Mode after a step that discarded.
/// A CS instance never enters the ME-only states and vice versa, so one mask per call serves both.
enum Phase : unsigned {
    kInstantiated = 1u << 0,
    kInitializationMode = 1u << 1,
    kStepComplete = 1u << 2,
    kStepInProgress = 1u << 3,  ///< never entered: DoStep is synchronous
    kStepFailed = 1u << 4,
    kStepCanceled = 1u << 5,    ///< never entered
    kTerminated = 1u << 6,
    kErrorState = 1u << 7,
    kFatalState = 1u << 8,
    kEventMode = 1u << 9,           ///< Model Exchange only
    kContinuousTimeMode = 1u << 10, ///< Model Exchange only
};
/// True for one of the Phase values (a single bit).
bool known_phase(std::uint32_t p) noexcept;

/// Log categories of modelDescription.xml, in this order (the same names in FMI 2.0 and 3.0).
enum class LogCategory : unsigned { Events, StatusWarning, StatusDiscard, StatusError, StatusFatal, All };
inline constexpr const char* kLogCategoryNames[] = {"logEvents", "logStatusWarning", "logStatusDiscard",
                                                    "logStatusError", "logStatusFatal", "logAll"};
inline constexpr const char* kLogCategoryDescriptions[] = {
    "lifecycle and debug messages", "messages with status Warning", "messages with status Discard",
    "messages with status Error", "messages with status Fatal", "all categories"};
inline constexpr std::size_t kNumLogCategories = sizeof(kLogCategoryNames) / sizeof(kLogCategoryNames[0]);

/// Where messages go: the importer's logger of one FMI standard behind a plain adapter function.
struct LogSink {
    using Callback = void (*)();  ///< the importer's logger, stored as a generic function pointer
    using Emit = void (*)(const LogSink& sink, const char* instance_name, Status status, const char* category,
                          const char* message);
    Emit emit = nullptr;          ///< null: no logger
    Callback callback = nullptr;
    void* env = nullptr;          ///< the importer's component/instance environment
};

/// Formats `fmt` and sends it to `sink` with the category of `status` (for messages before an instance exists).
void emit_message(const LogSink& sink, const char* instance_name, Status status, const char* fmt, ...) noexcept
    HER_PRINTF_FORMAT(4, 5);

/// One FMU instance without its model: tag, name, logging, state machine and argument checks.
class InstanceBase {
public:
    InstanceBase(std::uint64_t tag, const char* name, LogSink sink, bool logging_on, int fmi_version);
    ~InstanceBase();
    InstanceBase(const InstanceBase&) = delete;
    InstanceBase& operator=(const InstanceBase&) = delete;

    /// True when `p` points to a live instance of a model tagged `tag` (non-null and tagged).
    static bool is_instance(const void* p, std::uint64_t tag) noexcept {
        return p != nullptr && static_cast<const InstanceBase*>(p)->tag_ == tag;
    }

    const char* name() const noexcept { return name_.c_str(); }
    int fmi_version() const noexcept { return fmi_version_; }

    // --- logging -----------------------------------------------------------------------------------
    /// Sends a printf-formatted message through the logger when its category is enabled:
    /// Discard/Error/Fatal messages unless their category was switched off, others only with debug logging on.
    void log(Status status, const char* fmt, ...) const noexcept HER_PRINTF_FORMAT(3, 4);
    void log_event(const char* fmt, ...) const noexcept HER_PRINTF_FORMAT(2, 3);
    bool event_logging() const noexcept;
    Status set_debug_logging(bool on, std::size_t n, const char* const categories[], const char* fn);

    // --- argument checks ---------------------------------------------------------------------------
    /// A status-only error: logs "fn: what" with Error and returns kError.
    Status error(const char* fn, const char* what) const noexcept;
    /// True (after logging "fn: what is a null pointer") when p is null.
    bool null_pointer(const void* p, const char* fn, const char* what) const noexcept;
    /// True (after logging which) when the value-reference array or the value array of a get/set is null.
    bool null_arrays(const void* vr, const void* value, const char* fn) const noexcept {
        return null_pointer(vr, fn, "vr[]") || null_pointer(value, fn, "value[]");
    }
    /// True (after logging "fn: what = v is not finite") when v is NaN or infinite.
    bool invalid_number(double v, const char* fn, const char* what) const noexcept;
    /// True (after logging) when an array argument of n elements has n != expected.
    bool wrong_size(std::size_t n, std::size_t expected, const char* fn, const char* what,
                    const char* of_what) const noexcept;

    // --- state machine -----------------------------------------------------------------------------
    unsigned phase() const noexcept { return phase_; }
    /// Checks the current state against `legal`; logs "fn: illegal call in state X" and returns false otherwise.
    bool allowed(unsigned legal, const char* fn) const noexcept {
        return (phase_ & legal) != 0 || refuse_illegal_call(fn);
    }
    /// Records the outcome of a call: Error moves to the Error state, Fatal to Fatal.
    void after_call(Status status) noexcept {
        if (status == kFatal) phase_ = kFatalState;
        else if (status == kError && phase_ != kFatalState) phase_ = kErrorState;
    }
    /// The state's name in this instance's standard (FMI 3.0 calls StepComplete "StepMode").
    const char* phase_name(unsigned phase) const noexcept;

private:
    std::uint64_t tag_;  // first member, see is_instance()

protected:
    unsigned phase_ = kInstantiated;

private:
    void vlog(Status status, const char* fmt, std::va_list args) const noexcept;
    /// Logs "fn: illegal call in state X"; returns false.
    bool refuse_illegal_call(const char* fn) const noexcept;

    std::string name_;
    LogSink sink_;
    bool logging_on_ = false;
    unsigned categories_on_ = 0;  ///< bit i: LogCategory i enabled
    int fmi_version_ = 2;
};

/// One exported call: runs body(*in) when the instance `in` (of a class derived from InstanceBase) may make
/// call `fn` in its state (`legal`: a mask of Phase bits), and records the outcome (after_call). A null `in`
/// (no handle or a foreign one) is kError, with nobody to log to. Built with exceptions, nothing crosses the
/// C boundary: std::bad_alloc and std::exception are logged as kError, anything else as kFatal.
template <class I, class Body>
Status guarded_call(I* in, const char* fn, unsigned legal, Body&& body) noexcept {
    if (in == nullptr) return kError;
    Status status = kError;
    if (in->allowed(legal, fn)) {
#if defined(__cpp_exceptions)
        try {
            status = body(*in);
        } catch (const std::bad_alloc&) {
            in->log(kError, "%s: out of memory", fn);
            status = kError;
        } catch (const std::exception& e) {
            in->log(kError, "%s: %s", fn, e.what());
            status = kError;
        } catch (...) {
            in->log(kFatal, "%s: unknown exception", fn);
            status = kFatal;
        }
#else
        status = body(*in);
#endif
    }
    in->after_call(status);
    return status;
}

/// Decodes a resource location (FMI 2.0 fmuResourceLocation: a file:// URI with percent-encoding, or FMI 3.0
/// resourcePath: a plain path) into a directory without trailing separator. Returns "" on success,
/// otherwise what is wrong; a null or empty location gives an empty directory.
std::string resource_directory(const char* location, std::string& dir);
/// FMI 3.0 resourcePath (a plain path, ending with a separator) into a directory without trailing separator.
std::string resource_path(const char* path, std::string& dir);

}  // namespace her::fmi
