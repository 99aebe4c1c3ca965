// qcar watch --serve: the live view of one run in a browser. LiveView is
// what the page shows, fed by the watcher's DDS loop (watch.cpp);
// LiveServer serves it over HTTP (cpp-httplib) with the page and Debian's
// dygraphs. Read-only: no endpoint changes anything, here or in the run.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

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

class LiveServer {
 public:
  static constexpr int kMaxStreams = 4;  // concurrent /api/events clients; more get 503
  // Listens on host:port (0: any free port). InputError naming the address
  // when it cannot; Error when dygraphs (libjs-dygraphs) is missing.
  LiveServer(LiveView& view, const std::string& host, int port);
  ~LiveServer();
  LiveServer(const LiveServer&) = delete;
  LiveServer& operator=(const LiveServer&) = delete;
  std::string url() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// "[ADDR:]PORT" -> address (127.0.0.1 when none) and port; InputError
// naming the value otherwise.
std::pair<std::string, int> parse_listen_address(const std::string& text);

}  // namespace qcar::orchestrator
