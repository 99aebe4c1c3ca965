// The runs of a DDS domain, as discovery alone tells them: each run's
// orchestrator writes qcar_progress in the run's partition, qcar.NAME, so
// the publications that Cyclone discovers (its built-in DCPSPublication
// topic) name every run without joining any. For qcar watch --serve
// without --run: the page lists them, and a user picks one.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "dds/entities.hpp"

namespace qcar::orchestrator {

struct RunSeen {
  std::string name;
  bool present = false;       // its orchestrator's progress writer is there now
  std::int64_t seen_ns = 0;   // first seen (wall clock)
  std::int64_t ended_ns = 0;  // when the last of its writers went (present: 0)
};

class RunDirectory {
 public:
  static constexpr std::size_t kMaxRuns = 256;  // beyond: the longest ended are forgotten

  explicit RunDirectory(const dds::RunPartition& partition);
  ~RunDirectory();
  RunDirectory(const RunDirectory&) = delete;
  RunDirectory& operator=(const RunDirectory&) = delete;

  dds_entity_t reader() const { return reader_; }  // to attach to a waiter
  // Takes in what discovery said since the last call.
  void update(std::int64_t now_ns);
  // Present runs first, newest first; then ended runs, latest ended first.
  std::vector<RunSeen> runs() const;

 private:
  dds_entity_t reader_;
  std::map<std::string, std::string> writers_;  // each progress writer's key (GUID) -> its run, while alive
  std::map<std::string, RunSeen> runs_;
};

}  // namespace qcar::orchestrator
