// Small deterministic random helpers for the synthetic sessions.
//
// The synthetic camera must produce the same frames for the same seed on every machine and
// standard library (tests compare against ground truth; docs quote numbers), so it does not
// use <random>'s distributions, whose output is implementation-defined. SplitMix64 drives
// everything; Gaussian samples come from Box-Muller.
#pragma once

#include <cmath>
#include <cstdint>
#include <string_view>

namespace facebox::synth {

// SplitMix64 finaliser: a good 64-bit mix of any input (seeds, frame numbers, hashes).
inline std::uint64_t mix64(std::uint64_t x) {
    x += 0x9E3779B97F4A7C15ULL;
    x = (x ^ (x >> 30U)) * 0xBF58476D1CE4E5B9ULL;
    x = (x ^ (x >> 27U)) * 0x94D049BB133111EBULL;
    return x ^ (x >> 31U);
}

// FNV-1a of a name, mixed with a seed: per-name streams that do not shift when entries are
// added to or removed from a layout.
inline std::uint64_t hashName(std::string_view name, std::uint64_t seed) {
    std::uint64_t h = 0xCBF29CE484222325ULL;
    for (const char c : name) {
        h ^= static_cast<unsigned char>(c);
        h *= 0x100000001B3ULL;
    }
    return mix64(h ^ mix64(seed));
}

class Rng {
public:
    explicit Rng(std::uint64_t seed) : state_(mix64(seed)) {}

    std::uint64_t next() {
        state_ += 0x9E3779B97F4A7C15ULL;
        std::uint64_t z = state_;
        z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
        z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
        return z ^ (z >> 31U);
    }
    // Uniform in [0, 1).
    double uniform() { return static_cast<double>(next() >> 11U) * 0x1.0p-53; }
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    // Standard normal (Box-Muller; one of the pair is dropped, simplicity over speed).
    double gaussian() {
        const double u1 = 1.0 - uniform();  // (0, 1]: log() stays finite
        const double u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
    }

private:
    std::uint64_t state_;
};

}  // namespace facebox::synth
