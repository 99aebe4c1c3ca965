// GrantServer's contract with its node thread, on a real participant (the
// compiled-in loopback configuration): what a listener leaves to the node's
// thread is done at once, not at the next grant or the grant timeout.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "dds/config.hpp"
#include "dds/grant_server.hpp"
#include "dds/roles.hpp"
#include "qcar.h"

namespace qcar::dds {
namespace {

NodeOptions options_for(const std::string& what) {
  NodeOptions options;
  options.run_name = what + "-" + std::to_string(getpid());
  options.grant_timeout_s = 8;
  return options;
}

// Parks one write after its second grant, in send_records_if_due() as the
// records do: the history "cannot take it" once, then can. The run ends
// when that write has gone. (The first grant only lets the wake-ups of
// matching pass.)
class ParkingServer : public GrantServer {
 public:
  ParkingServer() : GrantServer(qcar_ROLE_CONTROLLER, options_for("grant-server-test")) {}

  using GrantServer::serve;
  std::atomic<int> attempts{0};

 private:
  void prepare() override {}
  void await_matches() override {}
  std::string unmatched() override { return ""; }
  std::vector<dds_entity_t> listened_readers() const override { return {grant_reader_}; }
  void act_while_ready() override {
    take_all<qcar_StepGrant>(grant_reader_, [&](const qcar_StepGrant&, const dds_sample_info_t&) { ++grants_; });
    if (written_) ended_ = true;
  }
  void send_records_if_due() override {
    if (grants_ < 2 || parked_once_) return;
    parked_once_ = true;
    parked_.write_or_park([this] {
      if (++attempts == 1) return DDS_RETCODE_TIMEOUT;
      written_ = true;
      return DDS_RETCODE_OK;
    });
  }
  void send_records_now() override {}
  void flush_stalled_block() override {}

  int grants_ = 0;
  bool parked_once_ = false, written_ = false;
};

TEST(GrantServer, AWriteParkedInTheListenerIsRetriedWithoutWaitingForAnotherGrant) {
  ParkingServer server;
  std::chrono::steady_clock::time_point started_parking;
  std::atomic<bool> served{false};
  std::thread granting([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // serve() is asleep by now
    RunPartition orchestrator(0, select_config(""), partition_for("grant-server-test-" + std::to_string(getpid())));
    const dds_entity_t writer = orchestrator.writer(
        orchestrator.topic(&qcar_StepGrant_desc, role_info(qcar_ROLE_CONTROLLER).grant_topic), lockstep_qos().get());
    qcar_StepGrant grant{};
    grant.role = qcar_ROLE_CONTROLLER;
    grant.action = qcar_ACTION_CONTROLLER_COMMAND;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (publication_matched(writer) == 0 && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    dds_write(writer, &grant);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    started_parking = std::chrono::steady_clock::now();
    dds_write(writer, &grant);
    // The participant stays until serve() is done (its leaving would wake it).
    for (int i = 0; i < 1000 && !served; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  });
  server.serve();
  const auto ended = std::chrono::steady_clock::now();
  served = true;
  granting.join();
  const double seconds = std::chrono::duration<double>(ended - started_parking).count();
  EXPECT_EQ(server.attempts, 2);
  // The retry is due within a millisecond of the park. Before the fix it
  // waited for the next wake-up: here the grant writer leaving (10 s), in a
  // run the grant timeout, as the orchestrator waited for those records.
  EXPECT_LT(seconds, 2.0) << "the parked write waited for the node's next wake-up";
}

}  // namespace
}  // namespace qcar::dds
