#include "orchestrator/live_server.hpp"

#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "common/errors.hpp"
#include "orchestrator/live_page.hpp"

namespace qcar::orchestrator {

namespace {

constexpr const char* kDygraphsDir = "/usr/share/javascript/dygraphs/";  // Debian's libjs-dygraphs

std::string read_whole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw Error("qcar watch --serve needs Debian's dygraphs (" + path +
                " is missing): apt-get install libjs-dygraphs, or bash deploy/install-deps.sh paper");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

const char* progress_state(std::int32_t state) {
  switch (state) {
    case qcar_PROGRESS_RUNNING:
      return "running";
    case qcar_PROGRESS_COMPLETE:
      return "complete";
    case qcar_PROGRESS_FAILED:
      return "failed";
    default:
      return "waiting";
  }
}

// Why host:port cannot be listened on, as the kernel says it.
std::string bind_error(const std::string& host, int port) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &address.sin_addr) != 1) return "not an IPv4 address";
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return std::strerror(errno);
  const int yes = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  const int rc = bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address);
  const int error = errno;
  close(fd);
  return rc == 0 ? "the server could not listen" : std::strerror(error);
}

}  // namespace

// ---- LiveView ----------------------------------------------------------------

void LiveView::changed() {
  ++version_;
  change_.notify_all();
}

void LiveView::set_headline(const std::string& headline) {
  const std::lock_guard<std::mutex> lock(mutex_);
  headline_ = headline;
  if (state_ == "waiting") message_.clear();  // the run appeared
  changed();
}

void LiveView::set_waiting(const std::string& message) {
  const std::lock_guard<std::mutex> lock(mutex_);
  message_ = message;
  changed();
}

void LiveView::set_progress(const qcar_RunProgress& p) {
  const std::lock_guard<std::mutex> lock(mutex_);
  progress_ = p;
  has_progress_ = true;
  state_ = progress_state(p.state);
  message_ = p.message;
  for (auto& [role, q] : participants_)  // what qcar run said of it
    if (q.state == "lost" && q.message.empty()) q.message = message_;
  changed();
}

void LiveView::set_participant(const std::string& role, const LiveParticipant& p) {
  const std::lock_guard<std::mutex> lock(mutex_);
  participants_[role] = p;
  changed();
}

void LiveView::mark_lost(const std::string& role) {
  const std::lock_guard<std::mutex> lock(mutex_);
  auto it = participants_.find(role);
  if (it == participants_.end() || it->second.state == "exiting") return;  // it left as it should
  it->second.state = "lost";
  if (state_ == "failed") it->second.message = message_;
  changed();
}

void LiveView::set_orchestrator_gone(const std::string& message) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (state_ == "complete" || state_ == "failed") return;
  state_ = "failed";
  message_ = message;
  changed();
}

void LiveView::add(const qcar_LiveRows& live) {
  const std::lock_guard<std::mutex> lock(mutex_);
  bucket_ns_ = live.bucket_ns;
  modelled_delay_s_ = live.modelled_delay_s;
  for (std::uint32_t i = 0; i < live.buckets._length; ++i) {
    const qcar_LiveBucket& b = live.buckets._buffer[i];
    // The run's own buckets are bounded; a stranger's indices are not kept past that.
    if (b.index < 0 || (buckets_.size() > 4096 && buckets_.count(b.index) == 0)) continue;
    buckets_[b.index] = b;
  }
  latency_edges_us_.assign(live.latency_edges_us._buffer,
                           live.latency_edges_us._buffer + live.latency_edges_us._length);
  links_.clear();
  for (std::uint32_t i = 0; i < live.links._length; ++i) {
    const qcar_LiveLink& l = live.links._buffer[i];
    links_.emplace_back(l.name, std::vector<std::int64_t>(l.counts._buffer, l.counts._buffer + l.counts._length));
  }
  changed();
}

std::string LiveView::state_json() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::ordered_json j;
  j["run"] = run_name_;
  j["headline"] = headline_;
  j["state"] = state_;
  j["message"] = message_;
  j["version"] = version_;
  if (has_progress_) {
    const qcar_RunProgress& p = progress_;
    const double elapsed_s = static_cast<double>(p.wall_elapsed_ns) * 1e-9;
    const double rate = elapsed_s > 0 ? static_cast<double>(p.rows) / elapsed_s : 0;
    j["progress"] = {{"rows", p.rows},
                     {"total_rows", p.total_rows},
                     {"sim_time_s", static_cast<double>(p.sim_time_ns) * 1e-9},
                     {"wall_elapsed_s", elapsed_s},
                     {"steps_per_s", rate},
                     {"eta_s", rate > 0 ? static_cast<double>(p.total_rows - p.rows) / rate : -1.0},
                     {"body_disp", p.body_disp},
                     {"susp_travel", p.susp_travel},
                     {"force_cmd", p.force_cmd},
                     {"force_applied", p.force_applied},
                     {"rms_body_acc", p.rms_body_acc},
                     {"peak_body_disp", p.peak_body_disp},
                     {"peak_susp_travel", p.peak_susp_travel},
                     {"rms_tire_load", p.rms_tire_load}};
  } else {
    j["progress"] = nullptr;
  }
  auto& participants = j["participants"] = nlohmann::ordered_json::array();
  for (const auto& [role, p] : participants_)
    participants.push_back({{"role", role},
                            {"state", p.state},
                            {"host", p.host},
                            {"pid", p.pid},
                            {"at_step", p.at_step},
                            {"message", p.message}});
  j["modelled_delay_s"] = modelled_delay_s_;
  j["bucket_s"] = static_cast<double>(bucket_ns_) * 1e-9;
  j["buckets"] = buckets_.size();
  j["latency_edges_us"] = latency_edges_us_;
  auto& links = j["links"] = nlohmann::ordered_json::array();
  for (const auto& [name, counts] : links_) links.push_back({{"name", name}, {"counts", counts}});
  return j.dump();
}

std::string LiveView::buckets_json(std::int64_t since) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  const double bucket_s = static_cast<double>(bucket_ns_) * 1e-9;
  for (auto it = buckets_.lower_bound(since); it != buckets_.end(); ++it) {
    const qcar_LiveBucket& b = it->second;
    rows.push_back({b.index, static_cast<double>(b.index) * bucket_s, b.body_min, b.body_max, b.susp_min, b.susp_max,
                    b.command_min, b.command_max, b.applied_min, b.applied_max, b.delay_min, b.delay_max});
  }
  nlohmann::ordered_json j;
  j["columns"] = {"index",       "t_s",         "body_min",    "body_max",    "susp_min",  "susp_max",
                  "command_min", "command_max", "applied_min", "applied_max", "delay_min", "delay_max"};
  j["rows"] = rows;
  return j.dump();
}

std::uint64_t LiveView::wait_for_change(std::uint64_t seen, int timeout_ms) const {
  std::unique_lock<std::mutex> lock(mutex_);
  change_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return closed_ || version_ != seen; });
  return version_;
}

void LiveView::close() {
  const std::lock_guard<std::mutex> lock(mutex_);
  closed_ = true;
  change_.notify_all();
}

bool LiveView::closed() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return closed_;
}

// ---- LiveServer ----------------------------------------------------------------

struct LiveServer::Impl {
  LiveView& view;
  httplib::Server server;
  std::string host;
  int port = 0;
  std::atomic<int> streams{0};
  std::thread listener;
  std::string dygraph_js, dygraph_css;
  explicit Impl(LiveView& v) : view(v) {}
};

LiveServer::LiveServer(LiveView& view, const std::string& host, int port) : impl_(std::make_unique<Impl>(view)) {
  Impl& s = *impl_;
  s.dygraph_js = read_whole(std::string(kDygraphsDir) + "dygraph.min.js");
  s.dygraph_css = read_whole(std::string(kDygraphsDir) + "dygraph.min.css");
  s.host = host;
  // A bounded pool: kMaxStreams event streams leave threads for the rest.
  s.server.new_task_queue = [] { return new httplib::ThreadPool(kMaxStreams + 4); };
  s.server.set_keep_alive_max_count(8);
  s.server.set_write_timeout(2, 0);  // a client that stops reading is dropped, never waited on for long
  s.server.set_read_timeout(5, 0);
  // SO_REUSEADDR alone: httplib's default adds SO_REUSEPORT, with which a
  // second server would share a port in use instead of failing.
  s.server.set_socket_options([](int sock) {
    const int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  s.server.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(kLivePageHtml, "text/html; charset=utf-8");
  });
  s.server.Get("/dygraph.min.js", [&s](const httplib::Request&, httplib::Response& res) {
    res.set_content(s.dygraph_js, "application/javascript");
  });
  s.server.Get("/dygraph.min.css",
               [&s](const httplib::Request&, httplib::Response& res) { res.set_content(s.dygraph_css, "text/css"); });
  s.server.Get("/api/state", [&s](const httplib::Request&, httplib::Response& res) {
    res.set_content(s.view.state_json(), "application/json");
  });
  s.server.Get("/api/buckets", [&s](const httplib::Request& req, httplib::Response& res) {
    std::int64_t since = 0;
    if (req.has_param("since")) {
      const std::string text = req.get_param_value("since");
      char* end = nullptr;
      errno = 0;
      since = std::strtoll(text.c_str(), &end, 10);
      if (text.empty() || *end != '\0' || errno != 0 || since < 0) {
        res.status = 400;
        res.set_content("{\"error\":\"since must be a bucket index >= 0, got '" + text.substr(0, 32) + "'\"}",
                        "application/json");
        return;
      }
    }
    res.set_content(s.view.buckets_json(since), "application/json");
  });
  // Server-sent events: the version of the state, whenever it changes (at
  // most ten times a second), and a comment every second otherwise.
  s.server.Get("/api/events", [&s](const httplib::Request&, httplib::Response& res) {
    if (s.streams.fetch_add(1) >= kMaxStreams) {
      s.streams.fetch_sub(1);
      res.status = 503;
      res.set_content("{\"error\":\"too many live clients (at most " + std::to_string(kMaxStreams) + ")\"}",
                      "application/json");
      return;
    }
    auto seen = std::make_shared<std::uint64_t>(0);
    res.set_header("Cache-Control", "no-cache");
    res.set_chunked_content_provider(
        "text/event-stream",
        [&s, seen](std::size_t, httplib::DataSink& sink) {
          const std::uint64_t now = s.view.wait_for_change(*seen, 1000);
          if (s.view.closed()) return false;
          const std::string event =
              now != *seen ? "data: {\"version\":" + std::to_string(now) + "}\n\n" : std::string(": idle\n\n");
          *seen = now;
          if (!sink.write(event.data(), event.size())) return false;
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
          return true;
        },
        [&s](bool) { s.streams.fetch_sub(1); });
  });
  s.server.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler's own error
    const std::string what = res.status == 404 ? "no such page: " + req.path : "bad request";
    res.set_content("{\"error\":\"" + what.substr(0, 200) + "\"}", "application/json");
  });
  // Only GET: a read-only server.
  const auto read_only = [](const httplib::Request&, httplib::Response& res) {
    res.status = 405;
    res.set_content("{\"error\":\"read-only: only GET\"}", "application/json");
  };
  s.server.Post(".*", read_only);
  s.server.Put(".*", read_only);
  s.server.Delete(".*", read_only);
  s.server.Patch(".*", read_only);
  if (port == 0) {
    s.port = s.server.bind_to_any_port(host);
    if (s.port < 0) throw InputError("--serve " + host + ":0: cannot listen: " + bind_error(host, 0));
  } else {
    if (!s.server.bind_to_port(host, port))
      throw InputError("--serve " + host + ":" + std::to_string(port) + ": cannot listen: " + bind_error(host, port));
    s.port = port;
  }
  s.listener = std::thread([&s] { s.server.listen_after_bind(); });
}

LiveServer::~LiveServer() {
  impl_->view.close();
  impl_->server.stop();
  if (impl_->listener.joinable()) impl_->listener.join();
}

std::string LiveServer::url() const { return "http://" + impl_->host + ":" + std::to_string(impl_->port) + "/"; }

std::pair<std::string, int> parse_listen_address(const std::string& text) {
  const std::size_t colon = text.rfind(':');
  const std::string host = colon == std::string::npos ? "127.0.0.1" : text.substr(0, colon);
  const std::string port_text = colon == std::string::npos ? text : text.substr(colon + 1);
  char* end = nullptr;
  errno = 0;
  const long port = std::strtol(port_text.c_str(), &end, 10);
  if (port_text.empty() || *end != '\0' || errno != 0 || port < 0 || port > 65535)
    throw InputError("--serve " + text + ": the port must be 0..65535 (0: any free one), as [ADDR:]PORT");
  in_addr probe{};
  if (host.empty() || inet_pton(AF_INET, host.c_str(), &probe) != 1)
    throw InputError("--serve " + text + ": '" + host + "' is not an IPv4 address (e.g. 127.0.0.1)");
  return {host, static_cast<int>(port)};
}

}  // namespace qcar::orchestrator
