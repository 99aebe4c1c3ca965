// A Fast DDS participant in a qcar run: the settings that make eProsima
// Fast DDS 2.9 and Cyclone DDS 0.10 agree on loopback (docs/interop-fastdds.md),
// and the QoS of docs/protocol.md. Shared by fastdds_controller and
// fastdds_observer.
#pragma once

#include <fastdds/dds/core/condition/WaitSet.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <CLI/CLI.hpp>
#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

#include "qcar_types.hpp"

namespace qcar_fastdds {

namespace fdds = eprosima::fastdds::dds;

// Wall-clock time in ns since the Unix epoch, as send_time_ns wants it.
std::int64_t wall_clock_ns();

struct Options {
  std::string run_name = "qcar";  // partition qcar.<run name>
  std::uint32_t domain = 0;
};

// Adds --run NAME and --domain N to a program's command line.
void add_options(CLI::App& app, Options& options);

// Parses the command line; returns the exit code when the program should
// stop now (0 after --help, 2 for bad input), or -1 to go on.
int parse_command_line(CLI::App& app, int argc, char** argv);

// Line-buffers stdout, so that a log shows how far a killed program got.
void line_buffer_stdout();

// Runs teardown (the deletion of the Fast DDS participant) and returns
// exit_code, within limit (qcar::finish_within): Fast DDS 2.9 can hang
// while deleting a participant whose peers leave at the same moment
// (eProsima/Fast-DDS#2500, #6193). The program's result is known by then,
// so past the limit it says so on stderr and exits with exit_code at once.
int delete_participant_within(const char* program, int exit_code, const std::function<void()>& teardown,
                              std::chrono::seconds limit = std::chrono::seconds(5));

// A domain participant on 127.0.0.1 only, with one publisher and one
// subscriber in the run's partition.
class Participant {
 public:
  Participant(const Options& options, const char* name);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  // max_size: the largest serialised sample accepted on this topic.
  template <typename T>
  fdds::Topic* topic(const char* name, std::uint32_t max_size) {
    fdds::TypeSupport type(new CdrTypeSupport<T>(max_size));
    if (participant_->register_type(type) != ReturnCode_t::RETCODE_OK)
      throw std::runtime_error(std::string("cannot register type ") + T::kTypeName);
    fdds::Topic* t = participant_->create_topic(name, T::kTypeName, fdds::TOPIC_QOS_DEFAULT);
    if (t == nullptr) throw std::runtime_error(std::string("cannot create topic ") + name);
    return t;
  }
  fdds::DataReader* reader(fdds::Topic* topic, const fdds::DataReaderQos& qos);
  fdds::DataWriter* writer(fdds::Topic* topic, const fdds::DataWriterQos& qos);

  // The participant's RTPS GUID, as ParticipantStatus.guid carries it.
  std::array<std::uint8_t, 16> guid() const;

 private:
  using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;
  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Publisher* publisher_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
};

// The QoS of docs/protocol.md: lockstep topics reliable, keep-all,
// volatile; the run configuration and the status transient-local.
fdds::DataReaderQos lockstep_reader_qos();
fdds::DataWriterQos lockstep_writer_qos();
fdds::DataReaderQos config_reader_qos();
fdds::DataReaderQos status_reader_qos();
fdds::DataWriterQos status_writer_qos();

// Wakes when one of the attached readers has data, or at the timeout.
class DataWaiter {
 public:
  void attach(fdds::DataReader* reader);
  void wait(std::chrono::milliseconds timeout);

 private:
  fdds::WaitSet waitset_;
};

// Takes the next valid sample; false when there is none.
template <typename T>
bool take_next(fdds::DataReader* reader, T& sample) {
  fdds::SampleInfo info;
  while (reader->take_next_sample(&sample, &info) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK)
    if (info.valid_data) return true;
  return false;
}

}  // namespace qcar_fastdds
