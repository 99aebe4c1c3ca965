#include "results/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace qcar {

Progress::Progress(std::int64_t total, std::string what, Style style, double line_interval_s)
    : total_(std::max<std::int64_t>(total, 1)),
      what_(std::move(what)),
      style_(style),
      interval_s_(style == Style::kBar ? 0.2 : line_interval_s),
      start_(clock::now()),
      last_draw_(start_) {}

Progress::Style Progress::for_stderr(double line_interval_s) {
  if (isatty(STDERR_FILENO) != 0) return Style::kBar;
  return line_interval_s > 0 ? Style::kLines : Style::kNone;
}

void Progress::update(std::int64_t done) {
  if (style_ == Style::kNone || ((++calls_ & 255u) != 0 && total_ > 1000)) return;
  const auto now = clock::now();
  if (std::chrono::duration<double>(now - last_draw_).count() < interval_s_) return;
  last_draw_ = now;
  draw(done, false);
}

void Progress::finish(std::int64_t done) {
  if (style_ != Style::kNone) draw(done, true);
}

void Progress::draw(std::int64_t done, bool final) {
  const double elapsed = std::chrono::duration<double>(clock::now() - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
  const double eta = rate > 0 ? static_cast<double>(total_ - done) / rate : 0.0;
  const double percent = 100.0 * static_cast<double>(done) / static_cast<double>(total_);
  if (style_ == Style::kBar) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(kWidth * std::min<std::int64_t>(done, total_) / total_);
    std::fprintf(stderr, "\r[%.*s%*s] %lld/%lld %s  %.0f %s/s  elapsed %.0f s  ETA %.0f s ", filled,
                 "##############################", kWidth - filled, "", static_cast<long long>(done),
                 static_cast<long long>(total_), what_.c_str(), rate, what_.c_str(), elapsed, eta);
    if (final) std::fprintf(stderr, "\n");
  } else {
    std::fprintf(stderr, "progress: %lld of %lld %s (%.1f %%), %.0f %s/s, elapsed %.1f s, ETA %.0f s\n",
                 static_cast<long long>(done), static_cast<long long>(total_), what_.c_str(), percent, rate,
                 what_.c_str(), elapsed, eta);
  }
  std::fflush(stderr);
}

}  // namespace qcar
