// The check helpers of the C++ tests: expect() prints each failed check and counts it in failures; Log
// collects the messages an FMU's logger received.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

namespace her::test {

inline int failures = 0;

inline void expect(bool ok, const std::string& what) {
    if (!ok) {
        std::printf("FAIL: %s\n", what.c_str());
        ++failures;
    }
}

/// The messages a test's FMI logger received, in order.
struct Log {
    std::vector<std::string> messages;
    /// True when one message contains `s`.
    bool has(const std::string& s) const {
        for (const auto& m : messages)
            if (m.find(s) != std::string::npos) return true;
        return false;
    }
};

}  // namespace her::test

using her::test::expect;
using her::test::failures;
