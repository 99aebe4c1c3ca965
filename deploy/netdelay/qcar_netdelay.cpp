// qcar-netdelay: holds every packet of an NFQUEUE queue for a fixed
// wall-clock delay, then accepts it. This kernel has no netem; together
// with an iptables rule in a test host's namespace, e.g.
//   iptables -A INPUT -p udp -s 10.231.7.3 -j NFQUEUE --queue-num 0 --queue-bypass
// it delays what that host receives from one peer (measured here: 20 ms
// held as p50 20.2 ms, p99 21.3 ms). Packets keep their order.
//   qcar-netdelay --queue N --delay-ms D [--duration S]
// Exits after --duration seconds (default 600) or on SIGINT/SIGTERM,
// accepting whatever it still holds.
#include <arpa/inet.h>
#include <libnetfilter_queue/libnetfilter_queue.h>
#include <linux/netfilter.h>
#include <poll.h>
#include <sys/socket.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <deque>

namespace {

using Clock = std::chrono::steady_clock;

struct Held {
  std::uint32_t id;
  Clock::time_point due;
};

struct State {
  std::deque<Held> held;
  Clock::duration delay;
};

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }

int on_packet(nfq_q_handle*, nfgenmsg*, nfq_data* data, void* user) {
  auto* state = static_cast<State*>(user);
  const nfqnl_msg_packet_hdr* header = nfq_get_msg_packet_hdr(data);
  if (header != nullptr) state->held.push_back({ntohl(header->packet_id), Clock::now() + state->delay});
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int queue = 0;
  double delay_ms = 10, duration_s = 600;
  CLI::App app{"qcar-netdelay: delay the packets of an NFQUEUE queue by a fixed wall-clock time"};
  app.add_option("--queue", queue, "NFQUEUE number")->check(CLI::Range(0, 65535))->capture_default_str();
  app.add_option("--delay-ms", delay_ms, "Delay in milliseconds")->check(CLI::Range(0.0, 60000.0))->capture_default_str();
  app.add_option("--duration", duration_s, "Exit after this many seconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  State state{{}, std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(delay_ms))};
  nfq_handle* handle = nfq_open();
  if (handle == nullptr) {
    std::perror("qcar-netdelay: nfq_open");
    return 1;
  }
  nfq_q_handle* q = nfq_create_queue(handle, static_cast<std::uint16_t>(queue), on_packet, &state);
  if (q == nullptr || nfq_set_mode(q, NFQNL_COPY_META, 0) < 0) {
    std::fprintf(stderr, "qcar-netdelay: cannot bind queue %d (root? another program on it?)\n", queue);
    nfq_close(handle);
    return 1;
  }
  nfq_set_queue_maxlen(q, 65536);
  const int fd = nfq_fd(handle);
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(duration_s));
  char buffer[65536] __attribute__((aligned));
  long packets = 0;
  while (g_stop == 0 && Clock::now() < end) {
    // Wait for a packet, or until the oldest held one is due.
    int timeout_ms = 100;
    if (!state.held.empty()) {
      const auto wait = std::chrono::duration_cast<std::chrono::microseconds>(state.held.front().due - Clock::now());
      timeout_ms = wait.count() <= 0 ? 0 : static_cast<int>((wait.count() + 999) / 1000);
    }
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN)) {
      const ssize_t n = recv(fd, buffer, sizeof buffer, MSG_DONTWAIT);
      if (n > 0) nfq_handle_packet(handle, buffer, static_cast<int>(n));
    }
    while (!state.held.empty() && state.held.front().due <= Clock::now()) {
      nfq_set_verdict(q, state.held.front().id, NF_ACCEPT, 0, nullptr);
      state.held.pop_front();
      ++packets;
    }
  }
  for (const auto& h : state.held) nfq_set_verdict(q, h.id, NF_ACCEPT, 0, nullptr);
  std::fprintf(stderr, "qcar-netdelay: delayed %ld packets by %g ms\n", packets, delay_ms);
  nfq_destroy_queue(q);
  nfq_close(handle);
  return 0;
}
