#include "orchestrator/live_server.hpp"

#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <strings.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "common/errors.hpp"
#include "orchestrator/live_page.hpp"
#include "results/json_text.hpp"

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

std::string error_json(const std::string& why) {
  return json_text(nlohmann::json{{"error", why}});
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

// ---- LiveServer ----------------------------------------------------------------

struct LiveServer::Impl {
  LiveCatalog& catalog;
  httplib::Server server;
  std::string host;
  int port = 0;
  std::atomic<int> streams{0};
  std::thread listener;
  std::string dygraph_js, dygraph_css;
  std::vector<std::string> allowed_names;  // Host names without the port
  explicit Impl(LiveCatalog& c) : catalog(c) {}

  // "NAME:PORT" (or "NAME" with port 80) of one of allowed_names.
  bool allows_host(const std::string& header) const {
    std::string name = header;
    std::string port_text = "80";
    const std::size_t colon = header.rfind(':');
    if (colon != std::string::npos && header.find(']', colon) == std::string::npos) {
      name = header.substr(0, colon);
      port_text = header.substr(colon + 1);
    }
    if (port_text != std::to_string(port)) return false;
    for (const std::string& allowed : allowed_names)
      if (strcasecmp(name.c_str(), allowed.c_str()) == 0) return true;
    return false;
  }
  std::string allowed_hosts_text() const {
    std::string text;
    for (const std::string& name : allowed_names) text += (text.empty() ? "" : ", ") + name + ":" + std::to_string(port);
    return text;
  }
};

LiveServer::LiveServer(LiveCatalog& catalog, const std::string& host, int port,
                       const std::vector<std::string>& allowed_hosts)
    : impl_(std::make_unique<Impl>(catalog)) {
  Impl& s = *impl_;
  s.allowed_names = {"127.0.0.1", "localhost", "[::1]"};
  if (host != "0.0.0.0") s.allowed_names.push_back(host);
  s.allowed_names.insert(s.allowed_names.end(), allowed_hosts.begin(), allowed_hosts.end());
  s.dygraph_js = read_whole(std::string(kDygraphsDir) + "dygraph.min.js");
  s.dygraph_css = read_whole(std::string(kDygraphsDir) + "dygraph.min.css");
  s.host = host;
  // A bounded pool: kMaxStreams event streams leave threads for the rest.
  s.server.new_task_queue = [] { return new httplib::ThreadPool(kMaxStreams + 4); };
  s.server.set_keep_alive_max_count(8);
  s.server.set_write_timeout(2, 0);  // a client that stops reading is dropped, never waited on for long
  s.server.set_read_timeout(5, 0);
  s.server.set_payload_max_length(kMaxBodyBytes);  // a larger body is refused (413) before it is read
  // Before any route: the Host a browser sent (DNS rebinding: a page of
  // another site whose name resolves here must not read the live view),
  // the methods of a read-only server, and no multi-part ranges.
  s.server.set_pre_routing_handler([&s](const httplib::Request& req, httplib::Response& res) {
    const auto refuse = [&res](int status, const std::string& why) {
      res.status = status;
      res.set_content(error_json(why), "application/json");
      return httplib::Server::HandlerResponse::Handled;
    };
    if (!s.allows_host(req.get_header_value("Host")))
      return refuse(403, "the Host '" + req.get_header_value("Host").substr(0, 80) +
                             "' is not this server's (" + s.allowed_hosts_text() + "; --allow-host NAME adds one)");
    if (req.method != "GET" && req.method != "HEAD") return refuse(405, "read-only: only GET");
    if (req.get_header_value("Range").find(',') != std::string::npos)
      return refuse(416, "one range at most");
    return httplib::Server::HandlerResponse::Unhandled;
  });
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
  // ?run=NAME: which run's view (without --run, the page names its run so).
  const auto view_of = [&s](const httplib::Request& req, httplib::Response& res) {
    int status = 0;
    std::string why;
    std::shared_ptr<LiveView> view = s.catalog.find(req.get_param_value("run"), status, why);
    if (!view) {
      res.status = status;
      res.set_content(error_json(why), "application/json");
    }
    return view;
  };
  s.server.Get("/api/runs", [&s](const httplib::Request&, httplib::Response& res) {
    res.set_content(s.catalog.runs_json(), "application/json");
  });
  s.server.Get("/api/state", [view_of](const httplib::Request& req, httplib::Response& res) {
    if (const auto view = view_of(req, res)) res.set_content(view->state_json(), "application/json");
  });
  s.server.Get("/api/buckets", [view_of](const httplib::Request& req, httplib::Response& res) {
    std::int64_t since = 0;
    if (req.has_param("since")) {
      const std::string text = req.get_param_value("since");
      char* end = nullptr;
      errno = 0;
      since = std::strtoll(text.c_str(), &end, 10);
      if (text.empty() || end != text.c_str() + text.size() || errno != 0 || since < 0) {
        res.status = 400;
        res.set_content(error_json("since must be a bucket index >= 0, got '" + text.substr(0, 32) + "'"),
                        "application/json");
        return;
      }
    }
    if (const auto view = view_of(req, res)) res.set_content(view->buckets_json(since), "application/json");
  });
  // Server-sent events: the version of the state, whenever it changes (at
  // most ten times a second), and a comment every second otherwise.
  s.server.Get("/api/events", [&s, view_of](const httplib::Request& req, httplib::Response& res) {
    const std::shared_ptr<LiveView> view = view_of(req, res);
    if (!view) return;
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
        [view, seen](std::size_t, httplib::DataSink& sink) {
          const std::uint64_t now = view->wait_for_change(*seen, 1000);
          if (view->closed()) return false;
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
    res.set_content(error_json(what.substr(0, 200)), "application/json");
  });
  // Only GET: a read-only server.
  const auto read_only = [](const httplib::Request&, httplib::Response& res) {
    res.status = 405;
    res.set_content("{\"error\":\"read-only: only GET\"}", "application/json");
  };
  s.server.Options(".*", read_only);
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
  impl_->catalog.close();
  impl_->server.stop();
  if (!impl_->listener.joinable()) return;
  // httplib's stop() joins its workers, and a client that sends a header
  // line now and then holds one for good (it reads with a per-read
  // timeout). The process is leaving: past a deadline the server is left to
  // the exit, so that SIGINT and --linger end it in bounded time.
  auto done = std::make_shared<std::promise<void>>();
  std::future<void> joined = done->get_future();
  std::thread joiner([listener = std::move(impl_->listener), done]() mutable {
    listener.join();
    done->set_value();
  });
  if (joined.wait_for(kStopDeadline) == std::future_status::ready) {
    joiner.join();
    return;
  }
  std::fprintf(stderr, "qcar watch: a client still holds the live view's server; leaving it to the exit\n");
  joiner.detach();
  static_cast<void>(impl_.release());  // its threads still use it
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
