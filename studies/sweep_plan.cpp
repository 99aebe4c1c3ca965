// The plan of a sweep: its axes (--vary), their cross product and its
// shards (--shard K/N).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "common/errors.hpp"
#include "common/termination.hpp"
#include "studies/sweep.hpp"

namespace qcar {
namespace {

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::stringstream stream(text);
  std::string part;
  while (std::getline(stream, part, separator)) parts.push_back(part);
  if (!text.empty() && text.back() == separator) parts.emplace_back();
  return parts;
}

bool parse_double(const std::string& text, double& out) {
  char* end = nullptr;
  out = std::strtod(text.c_str(), &end);
  return !text.empty() && end == text.c_str() + text.size() && std::isfinite(out);
}

std::string number_text(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.12g", v);
  return buffer;
}

}  // namespace

SweepAxis parse_vary(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw InputError("--vary " + text + ": expected KEY=START:STOP:STEP or KEY=V1,V2,...");
  SweepAxis axis;
  axis.keys = split(text.substr(0, eq), ',');
  for (const auto& key : axis.keys)
    if (find_key(key) == nullptr) ScenarioValues().set(key, 0.0, "--vary " + text);  // throws, naming the key
  const std::string spec = text.substr(eq + 1);
  const auto range = split(spec, ':');
  std::vector<std::string> values;
  if (range.size() == 3) {
    double start, stop, step;
    if (!parse_double(range[0], start) || !parse_double(range[1], stop) || !parse_double(range[2], step))
      throw InputError("--vary " + text + ": START:STOP:STEP must be three numbers");
    if (!(step > 0) || stop < start)
      throw InputError("--vary " + text + ": needs STEP > 0 and STOP >= START");
    const double count = std::floor((stop - start) / step + 1e-9) + 1;
    if (count > 1e6) throw InputError("--vary " + text + ": more than a million values");
    for (long i = 0; i < static_cast<long>(count) && terminating_signal() == 0; ++i)
      values.push_back(number_text(start + static_cast<double>(i) * step));
  } else if (range.size() == 1) {
    values = split(spec, ',');
    for (const auto& v : values)
      if (v.empty()) throw InputError("--vary " + text + ": empty value in the list");
  } else {
    throw InputError("--vary " + text + ": expected START:STOP:STEP or a comma-separated list");
  }
  // Wrong types fail the whole sweep now; range and cross-key problems become rows.
  ScenarioValues probe;  // one for all: building the key table per value took 16 s for a million
  for (const auto& v : values) {
    if (terminating_signal() != 0) throw Interrupted(terminating_signal());
    for (const auto& key : axis.keys) {
      try {
        apply_override(probe, key + "=" + v);
      } catch (const InputError& e) {
        throw InputError("--vary " + text + ": " + e.what());
      }
    }
    axis.tuples.emplace_back(axis.keys.size(), v);
  }
  return axis;
}

SweepShard parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  const auto whole = [](const std::string& t, long& v) {
    char* end = nullptr;
    v = std::strtol(t.c_str(), &end, 10);
    return !t.empty() && end == t.c_str() + t.size() && t.find_first_not_of("0123456789") == std::string::npos;
  };
  long k = 0, n = 0;
  if (slash == std::string::npos || !whole(text.substr(0, slash), k) || !whole(text.substr(slash + 1), n))
    throw InputError("--shard " + text + ": expected K/N, e.g. 0/4 (K from 0, as SLURM_ARRAY_TASK_ID)");
  if (n < 1 || n > 1000000) throw InputError("--shard " + text + ": N must be 1..1000000");
  if (k >= n) throw InputError("--shard " + text + ": K must be 0.." + std::to_string(n - 1) + " (it counts from 0)");
  return {static_cast<int>(k), static_cast<int>(n)};
}

CrossProduct::CrossProduct(std::vector<SweepAxis> axes) : axes_(std::move(axes)) {
  std::string factors;
  bool over = false;
  double product = 1;
  for (const auto& axis : axes_) {
    factors += (factors.empty() ? "" : " x ") + std::to_string(axis.tuples.size());
    product *= static_cast<double>(axis.tuples.size());
    over = over || product > static_cast<double>(kMaxSweepRuns);
    if (!over) size_ *= axis.tuples.size();
  }
  if (over) {
    char runs[32];
    std::snprintf(runs, sizeof runs, "%.4g", product);
    throw InputError("--vary: the cross product has " + factors + " = " + runs + " runs; a sweep plans at most " +
                     std::to_string(kMaxSweepRuns) + " (split it into several sweeps, or vary fewer values)");
  }
}

SweepPoint CrossProduct::operator[](std::size_t i) const {
  QCAR_DEMAND(i < size_);
  SweepPoint point;
  std::vector<std::size_t> digit(axes_.size());
  for (std::size_t a = axes_.size(); a-- > 0;) {  // mixed radix, the last axis fastest
    digit[a] = i % axes_[a].tuples.size();
    i /= axes_[a].tuples.size();
  }
  for (std::size_t a = 0; a < axes_.size(); ++a) {
    const auto& tuple = axes_[a].tuples[digit[a]];
    QCAR_DEMAND(tuple.size() == axes_[a].keys.size());
    for (std::size_t k = 0; k < tuple.size(); ++k) point.overrides.push_back(axes_[a].keys[k] + "=" + tuple[k]);
  }
  return point;
}

}  // namespace qcar
