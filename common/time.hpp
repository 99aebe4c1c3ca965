// Simulation time is an integer count of nanoseconds; it becomes a double
// only at the integrator boundary, so N steps of h land exactly on N*h.
#pragma once

#include <cmath>
#include <cstdint>

namespace qcar {

using TimeNs = std::int64_t;

inline constexpr TimeNs kNanosPerSecond = 1'000'000'000;

// Division, not multiplication by 1e-9: it gives the double nearest to t/1e9.
inline double to_seconds(TimeNs t) { return static_cast<double>(t) / 1e9; }

// Nearest whole nanosecond; the caller validates range and finiteness.
inline TimeNs seconds_to_ns(double seconds) { return static_cast<TimeNs>(std::llround(seconds * 1e9)); }

}  // namespace qcar
