// What the live view shows (qcar watch --serve): LiveView, one run's state
// as the watcher's DDS loop (watch.cpp) feeds it, read by the HTTP threads
// of LiveServer (live_server.hpp); LiveCatalog, the views a server serves:
// one run's, or, without --run, those of the domain's runs a page asked for.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "orchestrator/run_directory.hpp"
#include "qcar.h"

namespace qcar::orchestrator {

struct LiveParticipant {
  std::string state;  // joined, ready, exiting, error, lost
  std::string host, message;
  std::int64_t pid = 0, at_step = -1;
};

class LiveView {
 public:
  explicit LiveView(std::string run_name) : run_name_(std::move(run_name)) {}
  void set_headline(const std::string& headline);
  void set_waiting(const std::string& message);  // what the page says before the run appears
  void set_progress(const qcar_RunProgress& p);
  void set_participant(const std::string& role, const LiveParticipant& p);
  void mark_lost(const std::string& role);
  void add(const qcar_LiveRows& live);
  // The orchestrator left without reporting the end.
  void set_orchestrator_gone(const std::string& message);

  // GET /api/state and /api/buckets?since=INDEX (JSON).
  std::string state_json() const;
  std::string buckets_json(std::int64_t since) const;
  // Waits up to timeout_ms for a version after `seen`; the version now.
  std::uint64_t wait_for_change(std::uint64_t seen, int timeout_ms) const;
  void close();  // wakes every waiter for good (the server stops)
  bool closed() const;
  std::string state() const;  // waiting, running, complete, failed

 private:
  void changed();  // with mutex_ held

  mutable std::mutex mutex_;
  mutable std::condition_variable change_;
  std::uint64_t version_ = 1;
  bool closed_ = false;
  const std::string run_name_;
  std::string headline_, state_ = "waiting", message_;
  qcar_RunProgress progress_{};
  bool has_progress_ = false;
  std::map<std::string, LiveParticipant> participants_;
  std::int64_t bucket_ns_ = 0;
  double modelled_delay_s_ = 0;
  std::map<std::int64_t, qcar_LiveBucket> buckets_;  // by index; at most LiveStream::kMaxBuckets + 1
  std::vector<double> latency_edges_us_;
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> links_;
};

class LiveCatalog {
 public:
  static constexpr std::size_t kMaxFollowed = 8;  // runs followed at once; more get 503
  static constexpr std::int64_t kIdleNs = 60'000'000'000;  // a run nobody asked about this long may be dropped

  // `only_run`: the one run served; empty: the runs of the domain, each
  // followed once a page asks for it.
  explicit LiveCatalog(std::string only_run);
  bool lists_runs() const { return only_run_.empty(); }

  // HTTP threads. The view of `run` ("" with one run: that one), made when
  // a listing catalog is first asked for it; nullptr with an HTTP status
  // and the reason when there is none.
  std::shared_ptr<LiveView> find(const std::string& run, int& status, std::string& why);
  std::string runs_json() const;  // GET /api/runs
  void close();                   // every view's waiters woken for good

  // The DDS thread. The views to follow now, by run; a view dropped from it
  // is no longer followed.
  std::map<std::string, std::shared_ptr<LiveView>> followed() const;
  // The runs of the domain now. Those present are followed while there is
  // room, so that a page opened late still finds their state, to the end.
  void set_runs(std::vector<RunSeen> runs);

 private:
  struct Followed {
    std::shared_ptr<LiveView> view;
    std::int64_t asked_ns;  // the last request for it
  };
  const std::string only_run_;
  mutable std::mutex mutex_;
  bool closed_ = false;
  std::map<std::string, Followed> views_;
  std::vector<RunSeen> runs_;
};

}  // namespace qcar::orchestrator
