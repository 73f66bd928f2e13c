// The one check helper of the C++ tests: expect() prints each failed check and counts it in failures.
#pragma once

#include <cstdio>
#include <string>

namespace her::test {

inline int failures = 0;

inline void expect(bool ok, const std::string& what) {
    if (!ok) {
        std::printf("FAIL: %s\n", what.c_str());
        ++failures;
    }
}

}  // namespace her::test

using her::test::expect;
using her::test::failures;
