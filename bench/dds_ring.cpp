// The DDS forwarding floor of the lockstep's critical path, on the same
// configuration, QoS and sample type: HOPS processes in a ring, each taking
// a sample in its reader's data-available listener and writing the next one
// (what qcar's participants do per step, without the model). With
// --observer a further process reads every topic, as the orchestrator does.
//   qcar_dds_ring [--hops N] [--laps L] [--observer]
// Prints the time per lap and per hop (median, p99).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/roles.hpp"
#include "dds/wire.hpp"

using namespace qcar::dds;

namespace {

struct Ring {
  int hops = 3;
  long laps = 20000;
  bool observer = false;
  std::string partition;
};

std::string topic_name(int i) { return "qcar_ring_" + std::to_string(i); }

// Node i reads topic i-1 and writes topic i; node 0 also times the laps.
struct Node {
  dds_entity_t reader = 0, writer = 0;
  bool first = false;
  long laps = 0, lap = 0;
  std::vector<std::int64_t> lap_ns;
  std::int64_t lap_start = 0;
  bool done = false;
};

void forward(dds_entity_t reader, void* arg) {
  Node& n = *static_cast<Node*>(arg);
  take_all<qcar_ForceSample>(reader, [&](const qcar_ForceSample& s, const dds_sample_info_t&) {
    qcar_ForceSample out = s;
    if (n.first) {
      const std::int64_t now = wall_clock_ns();
      n.lap_ns.push_back(now - n.lap_start);
      n.lap_start = now;
      out.sample_step = ++n.lap < n.laps ? n.lap : -1;
    }
    if (s.sample_step < 0 && !n.first) n.done = true;
    if (s.sample_step < 0 && n.first) { n.done = true; return; }
    out.send_time_ns = wall_clock_ns();
    dds_write(n.writer, &out);
  });
}

int run_node(const Ring& ring, int index) {
  Participant p(0, select_config(""), ring.partition);
  const Qos qos = lockstep_qos();
  const int expected_readers = ring.observer ? 2 : 1;
  Node n;
  n.first = index == 0;
  n.laps = ring.laps;
  n.writer = p.writer(p.topic(&qcar_ForceSample_desc, topic_name(index).c_str()), qos.get());
  n.reader = p.reader(p.topic(&qcar_ForceSample_desc, topic_name((index + ring.hops - 1) % ring.hops).c_str()), qos.get());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (publication_matched(n.writer) < expected_readers || subscription_matched(n.reader) < 1) {
    if (std::chrono::steady_clock::now() > deadline) {
      std::fprintf(stderr, "qcar_dds_ring: node %d did not match within 30 s\n", index);
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  dds_listener_t* l = dds_create_listener(&n);
  dds_lset_data_available(l, forward);
  dds_set_listener(n.reader, l);
  dds_delete_listener(l);
  if (n.first) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the others have matched too
    qcar_ForceSample s{};
    n.lap_start = wall_clock_ns();
    dds_write(n.writer, &s);
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!n.done && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  dds_set_listener(n.reader, nullptr);
  if (!n.done) return 1;
  if (n.first) {
    std::vector<std::int64_t> laps(n.lap_ns.begin() + std::min<long>(100, n.lap_ns.size() / 10), n.lap_ns.end());
    std::sort(laps.begin(), laps.end());
    const double median = static_cast<double>(laps[laps.size() / 2]) / 1e3;
    const double p99 = static_cast<double>(laps[laps.size() * 99 / 100]) / 1e3;
    std::printf("ring of %d hops%s: lap median %.1f us, p99 %.1f us; per hop %.1f us\n", ring.hops,
                ring.observer ? " + observer" : "", median, p99, median / ring.hops);
    std::fflush(stdout);  // the child leaves with _exit
  }
  dds_wait_for_acks(n.writer, DDS_SECS(1));
  return 0;
}

int run_observer(const Ring& ring) {
  Participant p(0, select_config(""), ring.partition);
  const Qos qos = lockstep_qos();
  std::vector<dds_entity_t> readers;
  for (int i = 0; i < ring.hops; ++i)
    readers.push_back(p.reader(p.topic(&qcar_ForceSample_desc, topic_name(i).c_str()), qos.get()));
  static bool done = false;
  dds_listener_t* l = dds_create_listener(nullptr);
  dds_lset_data_available(l, [](dds_entity_t r, void*) {
    take_all<qcar_ForceSample>(r, [](const qcar_ForceSample& s, const dds_sample_info_t&) {
      if (s.sample_step < 0) done = true;
    });
  });
  for (dds_entity_t r : readers) dds_set_listener(r, l);
  dds_delete_listener(l);
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(150);
  while (!done && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  for (dds_entity_t r : readers) dds_set_listener(r, nullptr);
  return done ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  Ring ring;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--hops" && i + 1 < argc) ring.hops = std::atoi(argv[++i]);
    else if (a == "--laps" && i + 1 < argc) ring.laps = std::atol(argv[++i]);
    else if (a == "--observer") ring.observer = true;
    else {
      std::fprintf(stderr, "usage: qcar_dds_ring [--hops N] [--laps L] [--observer]\n");
      return 2;
    }
  }
  if (ring.hops < 2 || ring.laps < 10) {
    std::fprintf(stderr, "qcar_dds_ring: --hops must be >= 2 and --laps >= 10\n");
    return 2;
  }
  ring.partition = "qcar.ring-" + std::to_string(getpid());
  // One process per node, forked before any DDS entity exists.
  std::vector<pid_t> children;
  const int processes = ring.hops + (ring.observer ? 1 : 0);
  for (int i = 0; i < processes; ++i) {
    const pid_t pid = fork();
    if (pid == 0) _exit(i < ring.hops ? run_node(ring, i) : run_observer(ring));
    children.push_back(pid);
  }
  int failures = 0;
  for (pid_t c : children) {
    int status = 0;
    waitpid(c, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) ++failures;
  }
  if (failures > 0) std::fprintf(stderr, "qcar_dds_ring: %d process(es) failed\n", failures);
  return failures > 0 ? 1 : 0;
}
