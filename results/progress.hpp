// Progress on stderr for long work (a sweep's runs, a long run's steps):
// on a terminal a bar with rate and ETA, redrawn at most every 0.2 s;
// elsewhere (logs, CI) one line every `line_interval_s`, so a log shows
// progress without filling up.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace qcar {

class Progress {
 public:
  enum class Style { kNone, kBar, kLines };
  // `what` names the unit ("runs", "steps").
  Progress(std::int64_t total, std::string what, Style style, double line_interval_s = 10);
  // Style for stderr: a bar on a terminal; lines every `line_interval_s`
  // when that is > 0 and stderr is not a terminal; else none.
  static Style for_stderr(double line_interval_s);
  // Cheap enough to call every step: past 1000 steps in all, it looks at
  // the clock every 256 calls.
  void update(std::int64_t done);
  // Draws the final state (and ends the bar's line).
  void finish(std::int64_t done);

 private:
  using clock = std::chrono::steady_clock;
  void draw(std::int64_t done, bool final);
  std::int64_t total_;
  std::string what_;
  Style style_;
  double interval_s_;
  clock::time_point start_, last_draw_;
  std::uint32_t calls_ = 0;
};

}  // namespace qcar
