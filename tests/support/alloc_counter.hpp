// Counts heap allocations: include in exactly one file of a test binary of its own (it
// replaces malloc and operator new for the whole binary). glibc documents replacing
// malloc/free/calloc/realloc in the executable; these forward to the __libc_* originals.
// Two ways to arm it: per thread (AllocationCount: other threads of the code under test, a
// video encoder, a writer, may allocate meanwhile), or for every thread (g_any_thread_armed,
// the pipeline's hot-path tests). Not under AddressSanitizer, which owns the allocator:
// check FACEBOX_ALLOC_COUNTING before relying on the count.
#pragma once

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define FACEBOX_ALLOC_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FACEBOX_ALLOC_ASAN 1
#endif
#endif

#ifndef FACEBOX_ALLOC_ASAN
#define FACEBOX_ALLOC_COUNTING 1
#endif

namespace facebox::testing {
// Armed on this thread, and the count of its allocations while armed.
inline thread_local bool t_alloc_armed = false;
inline thread_local long t_allocations = 0;
// Armed for every thread, and their allocations while armed.
inline std::atomic<bool> g_any_thread_armed{false};
inline std::atomic<long> g_any_thread_allocations{0};
inline void noteAllocation() {
    if (t_alloc_armed) ++t_allocations;
    if (g_any_thread_armed.load(std::memory_order_relaxed)) g_any_thread_allocations.fetch_add(1);
}
// Counts the calling thread's allocations for as long as it lives.
class AllocationCount {
  public:
    AllocationCount() {
        t_allocations = 0;
        t_alloc_armed = true;
    }
    ~AllocationCount() { t_alloc_armed = false; }
    AllocationCount(const AllocationCount&) = delete;
    AllocationCount& operator=(const AllocationCount&) = delete;
    [[nodiscard]] long count() const { return t_allocations; }
};
}  // namespace facebox::testing

#ifdef FACEBOX_ALLOC_COUNTING
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void __libc_free(void*);
void* __libc_memalign(std::size_t, std::size_t);

void* malloc(std::size_t n) {
    facebox::testing::noteAllocation();
    return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
    facebox::testing::noteAllocation();
    return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
    facebox::testing::noteAllocation();
    return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* aligned_alloc(std::size_t a, std::size_t n) {
    facebox::testing::noteAllocation();
    return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
    facebox::testing::noteAllocation();
    *out = __libc_memalign(a, n);
    return *out != nullptr ? 0 : ENOMEM;
}
}

void* operator new(std::size_t n) {
    facebox::testing::noteAllocation();
    if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#endif
