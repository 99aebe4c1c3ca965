// The DDS forwarding floor of the lockstep's critical path, on the same
// configuration, QoS and sample type: HOPS processes in a ring, each taking
// a sample in its reader's data-available listener and writing the next one
// (what qcar's participants do per step, without the model). With
// --observer a further process reads every topic, as the orchestrator does.
// --window W keeps W tokens in flight (a pipelined lockstep keeps lead + 1
// steps in flight); --batch turns on Cyclone's write batching and flushes
// after each listener call, so what one wake-up writes leaves in one packet.
// --block B makes each token a block of B steps: B sensor samples in one
// SensorRecords sample (what steps in blocks would send), instead of one
// force sample.
//   qcar_dds_ring [--hops N] [--laps L] [--window W] [--block B] [--batch] [--observer]
// Prints the time per token (the mean interval between tokens coming back
// to node 0: the lap for W = 1), its p99, per hop, and with --block per step.
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/grant_server.hpp"
#include "dds/roles.hpp"
#include "dds/wire.hpp"

using namespace qcar::dds;

namespace {

struct Ring {
  int hops = 3;
  long laps = 20000;  // tokens sent round, in all
  long window = 1;    // tokens in flight
  long block = 0;     // steps per token: 0 (no --block), one ForceSample; B, B SensorSamples in a SensorRecords
  bool batch = false;
  bool observer = false;
  std::string partition;
  // Each process writes one byte here once its endpoints have matched; node 0
  // injects only after all have: a node's own matched counts say nothing of
  // its peers' side.
  int ready_read = -1, ready_write = -1;
};

void report_ready(const Ring& ring) {
  const char byte = 1;
  if (write(ring.ready_write, &byte, 1) != 1) std::perror("qcar_dds_ring: ready pipe");
}

// Node 0 waits for the other processes' bytes, up to the deadline.
bool await_others_ready(const Ring& ring, int others, std::chrono::steady_clock::time_point deadline) {
  for (int got = 0; got < others;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return false;
    pollfd fd{ring.ready_read, POLLIN, 0};
    if (poll(&fd, 1, static_cast<int>(left.count())) <= 0) continue;
    char bytes[16];
    const ssize_t n =
        read(ring.ready_read, bytes, std::min<std::size_t>(sizeof bytes, static_cast<std::size_t>(others - got)));
    if (n > 0) got += static_cast<int>(n);
  }
  return true;
}

std::string ring_config(const Ring& ring) {
  return ring.batch ? with_write_batching(select_config("")) : select_config("");
}

std::string topic_name(int i) { return "qcar_ring_" + std::to_string(i); }

// Node i reads topic i-1 and writes topic i; node 0 also injects the
// tokens, times their returns and ends the ring with step -1.
struct Node {
  dds_entity_t reader = 0, writer = 0;
  bool first = false, batch = false;
  long block = 0;
  long laps = 0, sent = 0, returned = 0;
  long taken = 0;  // samples taken from the reader
  std::vector<std::int64_t> return_ns;
  std::int64_t last_return = 0;
  bool done = false;
  bool write_failed = false;  // a token is lost: the ring cannot finish
  ParkedWrites parked;
  std::mutex mutex;  // the listener against this node's thread
  // A listener that parks a write wakes the node's thread at once, as
  // GrantServer's guard condition does, rather than at its next poll.
  std::condition_variable parked_write;
};

// As qcar's nodes write (dds/grant_server.hpp): the writer does not block, and
// a write its history cannot take yet is parked and retried from the node's
// thread. A writer blocking in the listener holds up the receive thread that
// would take the acknowledgements it waits for, until the reliability's
// max_blocking_time: the write then fails and the token is lost (CI on
// e1bac8c: 1999 of 2000 back, then the 120 s timeout).
void write_or_report(Node& n, ParkedWrites::Write write, long token) {
  try {
    n.parked.write_or_park(std::move(write));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qcar_dds_ring: writing token %ld failed: %s\n", token, e.what());
    n.write_failed = true;
  }
}

void write_token(Node& n, const qcar_ForceSample& out) {
  write_or_report(
      n, [writer = n.writer, out] { return dds_write(writer, &out); }, static_cast<long>(out.sample_step));
}

// A block token owns its samples: a parked write runs later.
void write_token(Node& n, std::shared_ptr<const std::vector<qcar_SensorSample>> samples) {
  const long token = samples->empty() ? 0 : static_cast<long>(samples->front().sample_step);
  write_or_report(
      n,
      [writer = n.writer, samples] {
        qcar_SensorRecords records{};
        records.send_time_ns = wall_clock_ns();
        records.samples._maximum = records.samples._length = static_cast<uint32_t>(samples->size());
        records.samples._buffer = const_cast<qcar_SensorSample*>(samples->data());
        records.samples._release = false;
        return dds_write(writer, &records);
      },
      token);
}

// Token `token` (-1: the end), as one force sample or as a block of B steps.
void send(Node& n, std::int32_t token) {
  if (n.block == 0) {
    qcar_ForceSample out{};
    out.sample_step = token;
    out.send_time_ns = wall_clock_ns();
    return write_token(n, out);
  }
  auto samples = std::make_shared<std::vector<qcar_SensorSample>>(static_cast<std::size_t>(n.block));
  for (std::size_t i = 0; i < samples->size(); ++i) {
    qcar_SensorSample& s = (*samples)[i];
    s.sample_step = token < 0 ? -1 : token * n.block + static_cast<std::int64_t>(i);
    s.sim_time_ns = s.sample_step * 1000000;
    for (double& x : s.state) x = 1e-3 * static_cast<double>(i);
  }
  write_token(n, std::move(samples));
}

// The token a sample is (-1: the end), and a copy to pass on.
long token_of(const qcar_ForceSample& s) { return static_cast<long>(s.sample_step); }
long token_of(const qcar_SensorRecords& s) {
  return s.samples._length == 0 || s.samples._buffer[0].sample_step < 0 ? -1 : 0;
}
void pass_on(Node& n, const qcar_ForceSample& s) {
  qcar_ForceSample out = s;
  out.send_time_ns = wall_clock_ns();
  write_token(n, out);
}
void pass_on(Node& n, const qcar_SensorRecords& s) {
  write_token(n, std::make_shared<const std::vector<qcar_SensorSample>>(s.samples._buffer,
                                                                        s.samples._buffer + s.samples._length));
}

template <typename Token>
void forward_tokens(dds_entity_t reader, Node& n) {
  take_all<Token>(reader, [&](const Token& s, const dds_sample_info_t&) {
    ++n.taken;
    if (n.done) return;
    if (!n.first) {
      pass_on(n, s);
      if (token_of(s) < 0) n.done = true;
      return;
    }
    if (token_of(s) < 0) return void(n.done = true);
    const std::int64_t now = wall_clock_ns();
    n.return_ns.push_back(now - n.last_return);
    n.last_return = now;
    ++n.returned;
    if (n.sent < n.laps)
      send(n, static_cast<std::int32_t>(++n.sent));
    else if (n.returned == n.laps)
      send(n, -1);
  });
}

void forward(dds_entity_t reader, void* arg) {
  Node& n = *static_cast<Node*>(arg);
  const std::lock_guard<std::mutex> lock(n.mutex);
  if (n.block == 0)
    forward_tokens<qcar_ForceSample>(reader, n);
  else
    forward_tokens<qcar_SensorRecords>(reader, n);
  if (n.batch) dds_write_flush(n.writer);
  if (!n.parked.empty()) n.parked_write.notify_one();
}

const dds_topic_descriptor_t* token_type(const Ring& ring) {
  return ring.block == 0 ? &qcar_ForceSample_desc : &qcar_SensorRecords_desc;
}

int run_node(const Ring& ring, int index) {
  RunPartition p(0, ring_config(ring), ring.partition);
  const Qos qos = lockstep_qos();
  const int expected_readers = ring.observer ? 2 : 1;
  Node n;
  n.first = index == 0;
  n.batch = ring.batch;
  n.laps = ring.laps;
  n.block = ring.block;
  n.writer = p.writer(p.topic(token_type(ring), topic_name(index).c_str()), nonblocking_lockstep_qos().get());
  n.reader = p.reader(p.topic(token_type(ring), topic_name((index + ring.hops - 1) % ring.hops).c_str()), qos.get());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (publication_matched(n.writer) < expected_readers || subscription_matched(n.reader) < 1) {
    if (std::chrono::steady_clock::now() > deadline) {
      std::fprintf(stderr, "qcar_dds_ring: node %d did not match within 30 s\n", index);
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!n.first) report_ready(ring);
  dds_listener_t* l = dds_create_listener(&n);
  dds_lset_data_available(l, forward);
  dds_set_listener(n.reader, l);
  dds_delete_listener(l);
  if (n.first) {
    const int others = ring.hops - 1 + (ring.observer ? 1 : 0);
    if (!await_others_ready(ring, others, deadline)) {
      std::fprintf(stderr, "qcar_dds_ring: the other %d process(es) did not all match within 30 s\n", others);
      return 1;
    }
    // Under the listener's lock: the first tokens may come back while we inject.
    const std::lock_guard<std::mutex> lock(n.mutex);
    n.last_return = wall_clock_ns();
    for (long i = 0; i < std::min(ring.window, ring.laps); ++i) send(n, static_cast<std::int32_t>(++n.sent));
    if (n.batch) dds_write_flush(n.writer);
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  // A token whose data-available call never came waits in the reader (seen
  // once, under the sanitizers: 1999 of 2000 back, then a 120 s timeout).
  // After a second without progress this thread takes what is there.
  long rescued = 0, taken_before = -1;
  auto last_progress = std::chrono::steady_clock::now();
  for (;;) {
    bool parked = false;
    {
      const std::lock_guard<std::mutex> lock(n.mutex);
      const bool retrying = !n.parked.empty();
      try {
        if (retrying) parked = !n.parked.retry();
      } catch (const std::exception& e) {
        std::fprintf(stderr, "qcar_dds_ring: node %d: a parked write failed: %s\n", index, e.what());
        n.write_failed = true;
      }
      if (n.batch && retrying) dds_write_flush(n.writer);
      if (n.write_failed) return 1;
      if (n.done && !parked) break;
      if (n.taken != taken_before) {
        taken_before = n.taken;
        last_progress = std::chrono::steady_clock::now();
      }
    }
    if (std::chrono::steady_clock::now() - last_progress > std::chrono::seconds(1)) {
      forward(n.reader, &n);
      const std::lock_guard<std::mutex> lock(n.mutex);
      if (n.taken != taken_before) ++rescued;
      last_progress = std::chrono::steady_clock::now();
    }
    if (std::chrono::steady_clock::now() >= end) {
      std::fprintf(stderr, "qcar_dds_ring: node %d timed out after 120 s (%ld of %ld tokens back, %ld taken)\n", index,
                   n.returned, n.laps, n.taken);
      return 1;
    }
    std::unique_lock<std::mutex> lock(n.mutex);
    if (parked)
      n.parked_write.wait_for(lock, std::chrono::microseconds(100));  // for acknowledgements
    else
      n.parked_write.wait_for(lock, std::chrono::milliseconds(10), [&] { return !n.parked.empty() || n.done; });
  }
  dds_set_listener(n.reader, nullptr);
  if (n.parked.parked_count() > 0)
    std::fprintf(stderr, "qcar_dds_ring: node %d parked %ld write(s) its history could not take at once\n", index,
                 static_cast<long>(n.parked.parked_count()));
  if (rescued > 0)
    std::fprintf(stderr, "qcar_dds_ring: node %d took %ld time(s) a sample its listener was not called for\n", index,
                 rescued);
  if (n.first) {
    // Past the first tenth (and the first window): discovery and warm-up.
    const std::size_t skip = std::min<std::size_t>(n.return_ns.size() / 2,
                                                   std::max<std::size_t>(100, n.return_ns.size() / 10) +
                                                       static_cast<std::size_t>(ring.window));
    std::vector<std::int64_t> gaps(n.return_ns.begin() + static_cast<std::ptrdiff_t>(skip), n.return_ns.end());
    std::int64_t total = 0;
    for (std::int64_t g : gaps) total += g;
    std::sort(gaps.begin(), gaps.end());
    const double mean = static_cast<double>(total) / static_cast<double>(gaps.size()) / 1e3;
    const double p99 = static_cast<double>(gaps[gaps.size() * 99 / 100]) / 1e3;
    std::printf("ring of %d hops%s, window %ld%s: per token %.1f us (mean), p99 %.1f us; per hop %.1f us", ring.hops,
                ring.observer ? " + observer" : "", ring.window, ring.batch ? ", batched writes" : "", mean, p99,
                mean / ring.hops);
    if (ring.block > 0)
      std::printf("; blocks of %ld steps: per step %.2f us", ring.block, mean / static_cast<double>(ring.block));
    std::printf("\n");
    std::fflush(stdout);  // the child leaves with _exit
  }
  dds_wait_for_acks(n.writer, DDS_SECS(1));
  return 0;
}

int run_observer(const Ring& ring) {
  RunPartition p(0, ring_config(ring), ring.partition);
  const Qos qos = lockstep_qos();
  std::vector<dds_entity_t> readers;
  for (int i = 0; i < ring.hops; ++i)
    readers.push_back(p.reader(p.topic(token_type(ring), topic_name(i).c_str()), qos.get()));
  static bool done = false;
  dds_listener_t* l = dds_create_listener(const_cast<long*>(&ring.block));
  dds_lset_data_available(l, [](dds_entity_t r, void* block) {
    const auto end = [](const auto& s, const dds_sample_info_t&) {
      if (token_of(s) < 0) done = true;
    };
    if (*static_cast<const long*>(block) == 0)
      take_all<qcar_ForceSample>(r, end);
    else
      take_all<qcar_SensorRecords>(r, end);
  });
  const auto match_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  for (dds_entity_t r : readers)
    while (subscription_matched(r) < 1) {
      if (std::chrono::steady_clock::now() > match_deadline) {
        std::fprintf(stderr, "qcar_dds_ring: the observer did not match within 30 s\n");
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  for (dds_entity_t r : readers) dds_set_listener(r, l);
  dds_delete_listener(l);
  report_ready(ring);
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(150);
  while (!done && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  for (dds_entity_t r : readers) dds_set_listener(r, nullptr);
  return done ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  Ring ring;
  bool given_block = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--hops" && i + 1 < argc) ring.hops = std::atoi(argv[++i]);
    else if (a == "--laps" && i + 1 < argc) ring.laps = std::atol(argv[++i]);
    else if (a == "--window" && i + 1 < argc) ring.window = std::atol(argv[++i]);
    else if (a == "--block" && i + 1 < argc) {
      given_block = true;
      ring.block = std::atol(argv[++i]);
    } else if (a == "--batch")
      ring.batch = true;
    else if (a == "--observer") ring.observer = true;
    else {
      std::fprintf(stderr,
                   "usage: qcar_dds_ring [--hops N] [--laps L] [--window W] [--block B] [--batch] [--observer]\n");
      return 2;
    }
  }
  if (ring.hops < 2 || ring.laps < 10 || ring.window < 1 || ring.window > 10000 || ring.laps > 2000000000 ||
      ring.block < 0 || ring.block > 64 || (ring.block == 0 && given_block)) {
    std::fprintf(stderr,
                 "qcar_dds_ring: --hops must be >= 2, --laps in 10..2e9, --window in 1..10000 and --block in 1..64 "
                 "(a SensorRecords holds 64) (got %d, %ld, %ld, %ld)\n",
                 ring.hops, ring.laps, ring.window, ring.block);
    return 2;
  }
  ring.partition = "qcar.ring-" + std::to_string(getpid());
  int ready[2];
  if (pipe(ready) != 0) {
    std::perror("qcar_dds_ring: pipe");
    return 1;
  }
  ring.ready_read = ready[0];
  ring.ready_write = ready[1];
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
