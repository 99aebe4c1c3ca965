#include "qcar_fastdds.hpp"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <cstdio>
#include <cstring>
#include <memory>

#include "common/run_name.hpp"
#include "common/termination.hpp"

namespace qcar_fastdds {

namespace {

using eprosima::fastrtps::Duration_t;
using eprosima::fastrtps::rtps::IPLocator;
using eprosima::fastrtps::rtps::Locator_t;
using eprosima::fastrtps::types::ReturnCode_t;

// Cyclone's ParticipantIndex auto takes the RTPS well-known unicast ports
// 7400 + 250 domain + 10 + 2 i; these are the indices probed for peers, as
// many as the loopback configuration's MaxAutoParticipantIndex allows.
constexpr std::uint32_t kPeerIndices = 100;

Locator_t loopback(std::uint32_t port) {
  Locator_t locator;
  locator.kind = LOCATOR_KIND_UDPv4;
  IPLocator::setIPv4(locator, 127, 0, 0, 1);
  locator.port = port;  // 0: Fast DDS fills in its well-known port
  return locator;
}

template <typename Qos>
void keep_all(Qos& qos) {
  qos.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  qos.reliability().max_blocking_time = Duration_t(10, 0);
  qos.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
  qos.resource_limits().max_samples = 20000;
  qos.resource_limits().max_instances = 1;
  qos.resource_limits().max_samples_per_instance = 20000;
  qos.data_sharing().off();  // the peers are Cyclone processes
}

}  // namespace

std::int64_t wall_clock_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

void add_options(CLI::App& app, Options& options) {
  app.add_option("--run", options.run_name, "Run name, as given to qcar run --run (DDS partition qcar.NAME)")
      ->check([](const std::string& name) {
        const std::string problem = qcar::run_name_problem(name);
        return problem.empty() ? problem : "the run name " + problem;
      })
      ->capture_default_str();
  app.add_option("--domain", options.domain, "DDS domain id")->check(CLI::Range(0, 230))->capture_default_str();
}

int parse_command_line(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return -1;
}

void line_buffer_stdout() { std::setvbuf(stdout, nullptr, _IOLBF, 0); }

int delete_participant_within(const char* program, int exit_code, const std::function<void()>& teardown,
                              std::chrono::seconds limit) {
  std::fflush(stdout);
  std::fflush(stderr);
  qcar::finish_within(limit,
                      std::string(program) + ": warning: Fast DDS did not finish deleting its participant within " +
                          std::to_string(limit.count()) + " s; exiting anyway",
                      exit_code, teardown);
  return exit_code;
}

Participant::Participant(const Options& options, const char* name) {
  fdds::DomainParticipantQos qos;
  qos.name(name);
  // Loopback only: no built-in transports (they would use every interface
  // and multicast), one UDPv4 transport on 127.0.0.1, unicast locators there.
  qos.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.push_back("127.0.0.1");
  qos.transport().user_transports.push_back(udp);
  auto& builtin = qos.wire_protocol().builtin;
  builtin.metatrafficUnicastLocatorList.push_back(loopback(0));
  qos.wire_protocol().default_unicast_locator_list.push_back(loopback(0));
  for (std::uint32_t i = 0; i < kPeerIndices; ++i)
    builtin.initialPeersList.push_back(loopback(7400 + 250 * options.domain + 10 + 2 * i));
  // Cyclone's participants lease 1 s; a short lease here lets the
  // orchestrator notice a vanished Fast DDS participant as quickly.
  builtin.discovery_config.leaseDuration = Duration_t(2, 0);
  builtin.discovery_config.leaseDuration_announcementperiod = Duration_t(0, 500'000'000);
  participant_ = fdds::DomainParticipantFactory::get_instance()->create_participant(options.domain, qos);
  if (participant_ == nullptr) throw std::runtime_error("cannot create the Fast DDS participant");
  fdds::PublisherQos publisher_qos;
  fdds::SubscriberQos subscriber_qos;
  const std::string partition = "qcar." + options.run_name;
  publisher_qos.partition().push_back(partition.c_str());
  subscriber_qos.partition().push_back(partition.c_str());
  publisher_ = participant_->create_publisher(publisher_qos);
  subscriber_ = participant_->create_subscriber(subscriber_qos);
  if (publisher_ == nullptr || subscriber_ == nullptr) throw std::runtime_error("cannot create publisher/subscriber");
}

Participant::~Participant() {
  participant_->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

fdds::DataReader* Participant::reader(fdds::Topic* topic, const fdds::DataReaderQos& qos) {
  fdds::DataReader* r = subscriber_->create_datareader(topic, qos);
  if (r == nullptr) throw std::runtime_error("cannot create a reader of " + topic->get_name());
  return r;
}

fdds::DataWriter* Participant::writer(fdds::Topic* topic, const fdds::DataWriterQos& qos) {
  fdds::DataWriter* w = publisher_->create_datawriter(topic, qos);
  if (w == nullptr) throw std::runtime_error("cannot create a writer of " + topic->get_name());
  return w;
}

std::array<std::uint8_t, 16> Participant::guid() const {
  const auto& g = participant_->guid();
  std::array<std::uint8_t, 16> out{};
  std::memcpy(out.data(), g.guidPrefix.value, 12);
  std::memcpy(out.data() + 12, g.entityId.value, 4);
  return out;
}

fdds::DataReaderQos lockstep_reader_qos() {
  fdds::DataReaderQos qos;
  keep_all(qos);
  qos.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
  return qos;
}

fdds::DataWriterQos lockstep_writer_qos() {
  fdds::DataWriterQos qos;
  keep_all(qos);
  qos.durability().kind = fdds::VOLATILE_DURABILITY_QOS;  // Fast DDS writers default to transient-local
  // Cyclone readers acknowledge on heartbeats: the default 3 s period would
  // hold acknowledged samples (and a waiting exit) for seconds.
  qos.reliable_writer_qos().times.heartbeatPeriod = Duration_t(0, 50'000'000);
  return qos;
}

fdds::DataReaderQos config_reader_qos() {
  fdds::DataReaderQos qos;
  qos.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  qos.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  qos.history().depth = 1;
  qos.data_sharing().off();
  return qos;
}

fdds::DataReaderQos status_reader_qos() {
  fdds::DataReaderQos qos = lockstep_reader_qos();
  qos.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  qos.resource_limits().max_instances = 8;  // one per role
  qos.resource_limits().max_samples_per_instance = 2000;
  return qos;
}

fdds::DataWriterQos status_writer_qos() {
  fdds::DataWriterQos qos = lockstep_writer_qos();
  qos.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  // EXITING is acknowledged before the orchestrator leaves, which it may
  // do a few ms after reading it.
  qos.reliable_writer_qos().times.heartbeatPeriod = Duration_t(0, 5'000'000);
  return qos;
}

void DataWaiter::attach(fdds::DataReader* reader) {
  fdds::StatusCondition& condition = reader->get_statuscondition();
  condition.set_enabled_statuses(fdds::StatusMask::data_available());
  waitset_.attach_condition(condition);
}

void DataWaiter::wait(std::chrono::milliseconds timeout) {
  fdds::ConditionSeq active;
  const auto ms = timeout.count();
  waitset_.wait(active, Duration_t(static_cast<std::int32_t>(ms / 1000), static_cast<std::uint32_t>(ms % 1000) * 1'000'000));
}

}  // namespace qcar_fastdds
