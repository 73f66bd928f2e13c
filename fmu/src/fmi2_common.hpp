// What the FMI 2.0 layers of this project's FMUs (HER.so: fmi2_functions.cpp; HERControl.so:
// control/fmi2/fmi2_control.cpp) share on top of fmu_base.hpp: the status conversion, the importer's logger
// as a LogSink, the int bits of an enum argument and the body of an fmi2Get*Status query. Nothing here
// allocates or throws.
#pragma once

#include <cstddef>
#include <cstring>

#include "fmi2/fmi2Functions.h"
#include "fmu_base.hpp"

namespace her::fmi {

static_assert(static_cast<int>(fmi2OK) == kOK && static_cast<int>(fmi2Warning) == kWarning &&
              static_cast<int>(fmi2Discard) == kDiscard && static_cast<int>(fmi2Error) == kError &&
              static_cast<int>(fmi2Fatal) == kFatal, "fmi2Status values");

inline fmi2Status to_fmi2(Status s) noexcept { return static_cast<fmi2Status>(s); }

/// The FMI 2.0 logger takes a printf format: every '%' of our text is doubled.
inline void emit_fmi2(const LogSink& sink, const char* name, Status status, const char* category,
                      const char* message) {
    char escaped[2048];
    std::size_t j = 0;
    for (std::size_t i = 0; message[i] != '\0' && j + 2 < sizeof escaped; ++i) {
        escaped[j++] = message[i];
        if (message[i] == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    const auto logger = reinterpret_cast<fmi2CallbackLogger>(sink.callback);
    logger(sink.env, name, to_fmi2(status), category, escaped);
}

/// The importer's logger of fmi2Instantiate's callbacks (none when `f` or its logger is null).
inline LogSink fmi2_sink(const fmi2CallbackFunctions* f) noexcept {
    LogSink sink;
    if (f != nullptr && f->logger != nullptr) {
        sink.emit = emit_fmi2;
        sink.callback = reinterpret_cast<LogSink::Callback>(f->logger);
        sink.env = f->componentEnvironment;
    }
    return sink;
}

/// The int value of an enum argument. Importers (C code, Python ctypes) may pass any int; reading an
/// out-of-range value through the C++ enum type is undefined behaviour (UBSan: "not a valid value for
/// type 'fmi2StatusKind'"), so enum arguments are copied out as their int bits and only compared as int.
template <class E>
int enum_bits(const E& e) noexcept {
    static_assert(sizeof(E) == sizeof(int), "FMI enums are int-sized");
    int v = 0;
    std::memcpy(&v, &e, sizeof v);
    return v;
}

/// A status kind a fmi2Get*Status function answers, or none (`known` false: every kind is refused).
struct Answered {
    bool known;
    int kind;
};
inline constexpr Answered kNone{false, 0};

/// The body of one fmi2Get*Status query, to run through the instance's call guard: `answered` is the
/// status kind this function answers, with `answer`; every other kind (any int: an importer may pass -1
/// or 99) is kDiscard with the reason `why`; a null `value` is kError.
template <class T>
auto status_answer(const char* fn, const fmi2StatusKind& kind_arg, T* value, Answered answered, T answer,
                   const char* why) noexcept {
    const int kind = enum_bits(kind_arg);
    return [=](InstanceBase& in) {
        if (in.null_pointer(value, fn, "value")) return kError;
        if (answered.known && kind == answered.kind) {
            *value = answer;
            return kOK;
        }
        in.log(kDiscard, "%s: status kind %d is not available%s", fn, kind, why);
        return kDiscard;
    };
}

}  // namespace her::fmi
