// qcar watch --serve: the live view in a browser. LiveServer serves a
// LiveCatalog (live_view.hpp) over HTTP (cpp-httplib) with the page and
// Debian's dygraphs. Read-only: no endpoint changes anything, here or in a
// run.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "orchestrator/live_view.hpp"

namespace qcar::orchestrator {

class LiveServer {
 public:
  static constexpr int kMaxStreams = 4;  // concurrent /api/events clients; more get 503
  static constexpr std::size_t kMaxBodyBytes = 4096;  // a GET needs none; larger is refused unread
  // How long the destructor waits for the server's threads (slow clients).
  static constexpr std::chrono::milliseconds kStopDeadline{300};
  // Listens on host:port (0: any free port). InputError naming the address
  // when it cannot; Error when dygraphs (libjs-dygraphs) is missing.
  // Requests are served only with a Host header of 127.0.0.1, localhost,
  // [::1], `host` (unless 0.0.0.0) or one of `allowed_hosts`, with the port
  // (403 otherwise: DNS rebinding).
  LiveServer(LiveCatalog& catalog, const std::string& host, int port,
             const std::vector<std::string>& allowed_hosts = {});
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
