// Heap-allocation counters of a whole test process, for the no-allocation checks: g_allocations counts
// operator new (an FMU's operator new resolves to this one), g_mallocs counts malloc/calloc/realloc on glibc,
// except under a sanitizer, which owns malloc (kCountsMalloc is then false and g_mallocs stays 0).
// It replaces the global allocation functions: include it in the one source file of a test executable.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <new>

static long g_allocations = 0;
void* operator new(std::size_t n) {
    ++g_allocations;
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HER_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define HER_TEST_ASAN 1
#endif
#if defined(__GLIBC__) && !defined(HER_TEST_ASAN)
inline constexpr bool kCountsMalloc = true;
static long g_mallocs = 0;
extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);
extern "C" void* malloc(std::size_t n) noexcept {
    ++g_mallocs;
    return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t n, std::size_t size) noexcept {
    ++g_mallocs;
    return __libc_calloc(n, size);
}
extern "C" void* realloc(void* p, std::size_t n) noexcept {
    ++g_mallocs;
    return __libc_realloc(p, n);
}
#else
inline constexpr bool kCountsMalloc = false;
static long g_mallocs = 0;  // not counted
#endif
