// Fast DDS type support for qcar's wire types, written by hand against
// idl/qcar.idl (Debian ships no fastddsgen). Each struct lists its members
// in IDL order once, in visit(); serialisation, deserialisation and the key
// follow from that list. The bytes are XCDR1 (plain CDR), which is what
// Cyclone DDS writes for these @final types.
#pragma once

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/BadParamException.h>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastrtps/utils/md5.h>

#include <array>
#include <cstdint>
#include <cstring>
#include <string>

namespace qcar_fastdds {

// The constants of idl/qcar.idl.
enum Role : std::int32_t { kRolePlant = 1, kRoleController = 2, kRoleActuator = 3 };
enum Action : std::int32_t { kActionControllerCommand = 2, kActionEnd = 5 };
enum State : std::int32_t { kStateReady = 1, kStateError = 2, kStateExiting = 3, kStateJoined = 4 };

// A string<N> of the IDL: longer ones from the network are refused.
template <std::size_t N>
struct BoundedString {
  std::string value;
};

struct RunConfig {
  static constexpr const char* kTypeName = "qcar::RunConfig";
  std::uint64_t run_id = 0, seq_no = 0;
  std::int64_t send_time_ns = 0, step_ns = 0, last_step = 0;
  std::string scenario_toml;
  template <typename V> void visit(V&& v) { v(run_id), v(seq_no), v(send_time_ns), v(step_ns), v(last_step), v(scenario_toml); }
  template <typename V> void visit_key(V&& v) { v(run_id); }
};

struct StepGrant {
  static constexpr const char* kTypeName = "qcar::StepGrant";
  std::uint64_t run_id = 0;
  std::int64_t grant_step = 0, sim_time_ns = 0;
  std::uint64_t seq_no = 0;
  std::int64_t send_time_ns = 0;
  std::int32_t role = 0, action = 0;
  std::int64_t input_step = -1;
  template <typename V> void visit(V&& v) {
    v(run_id), v(grant_step), v(sim_time_ns), v(seq_no), v(send_time_ns), v(role), v(action), v(input_step);
  }
  template <typename V> void visit_key(V&& v) { v(run_id); }
};

struct SensorSample {
  static constexpr const char* kTypeName = "qcar::SensorSample";
  std::uint64_t run_id = 0;
  std::int64_t sample_step = 0, sim_time_ns = 0;
  std::uint64_t seq_no = 0;
  std::int64_t send_time_ns = 0;
  std::array<double, 4> state{};
  double road_height = 0, road_vertical_speed = 0;
  std::int64_t input_step = -1, input_latency_ns = -1;
  template <typename V> void visit(V&& v) {
    v(run_id), v(sample_step), v(sim_time_ns), v(seq_no), v(send_time_ns), v(state), v(road_height),
        v(road_vertical_speed), v(input_step), v(input_latency_ns);
  }
  template <typename V> void visit_key(V&& v) { v(run_id); }
};

struct ForceSample {
  static constexpr const char* kTypeName = "qcar::ForceSample";
  std::uint64_t run_id = 0;
  std::int64_t sample_step = 0, sim_time_ns = 0;
  std::uint64_t seq_no = 0;
  std::int64_t send_time_ns = 0;
  double force_n = 0;
  std::int64_t input_step = -1, input_latency_ns = -1;
  template <typename V> void visit(V&& v) {
    v(run_id), v(sample_step), v(sim_time_ns), v(seq_no), v(send_time_ns), v(force_n), v(input_step),
        v(input_latency_ns);
  }
  template <typename V> void visit_key(V&& v) { v(run_id); }
};

struct ParticipantStatus {
  static constexpr const char* kTypeName = "qcar::ParticipantStatus";
  std::uint64_t run_id = 0;
  std::int32_t role = 0;
  std::uint64_t seq_no = 0;
  std::int64_t send_time_ns = 0;
  std::int32_t state = 0;
  std::int64_t at_step = -1, pid = 0;
  std::array<std::uint8_t, 16> guid{};
  BoundedString<63> host;
  BoundedString<255> message;
  std::int64_t rejected_wrong_run = 0, rejected_duplicate = 0, rejected_stale = 0, rejected_unexpected = 0;
  template <typename V> void visit(V&& v) {
    v(run_id), v(role), v(seq_no), v(send_time_ns), v(state), v(at_step), v(pid), v(guid), v(host), v(message),
        v(rejected_wrong_run), v(rejected_duplicate), v(rejected_stale), v(rejected_unexpected);
  }
  template <typename V> void visit_key(V&& v) { v(run_id), v(role); }
};

namespace detail {

struct Writer {
  eprosima::fastcdr::Cdr& cdr;
  template <typename T> void operator()(const T& member) const { cdr << member; }
  template <std::size_t N> void operator()(const BoundedString<N>& s) const { cdr << s.value.substr(0, N); }
};

struct Reader {
  eprosima::fastcdr::Cdr& cdr;
  template <typename T> void operator()(T& member) const { cdr >> member; }
  template <std::size_t N> void operator()(BoundedString<N>& s) const {
    cdr >> s.value;
    if (s.value.size() > N) throw eprosima::fastcdr::exception::BadParamException("string longer than its bound");
  }
};

}  // namespace detail

template <typename T>
class CdrTypeSupport : public eprosima::fastdds::dds::TopicDataType {
 public:
  // max_size: the largest serialised sample this side accepts, in bytes.
  explicit CdrTypeSupport(std::uint32_t max_size) {
    setName(T::kTypeName);
    m_typeSize = max_size + 4;  // + the encapsulation header
    m_isGetKeyDefined = true;   // without it Fast DDS does not match a keyed Cyclone topic
  }

  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    using eprosima::fastcdr::Cdr;
    eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(payload->data), payload->max_size);
    Cdr cdr(buffer, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
    payload->encapsulation = cdr.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
    try {
      cdr.serialize_encapsulation();
      static_cast<T*>(data)->visit(detail::Writer{cdr});
    } catch (const eprosima::fastcdr::exception::Exception&) {
      return false;
    }
    payload->length = static_cast<std::uint32_t>(cdr.getSerializedDataLength());
    return true;
  }

  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    using eprosima::fastcdr::Cdr;
    eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(payload->data), payload->length);
    Cdr cdr(buffer, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
    try {
      cdr.read_encapsulation();
      payload->encapsulation = cdr.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
      static_cast<T*>(data)->visit(detail::Reader{cdr});
    } catch (const eprosima::fastcdr::exception::Exception&) {
      return false;  // a truncated or malformed sample is dropped
    }
    return true;
  }

  std::function<std::uint32_t()> getSerializedSizeProvider(void* data) override {
    return [data]() {
      std::size_t size = 4;  // encapsulation
      static_cast<T*>(data)->visit([&size](const auto& member) { size = aligned_end(size, member); });
      return static_cast<std::uint32_t>(size);
    };
  }

  void* createData() override { return new T(); }
  void deleteData(void* data) override { delete static_cast<T*>(data); }

  // The key hash: the key members as big-endian CDR, zero-padded to 16
  // bytes (MD5 of them only when asked to).
  bool getKey(void* data, eprosima::fastrtps::rtps::InstanceHandle_t* handle, bool force_md5) override {
    using eprosima::fastcdr::Cdr;
    std::array<char, 16> key{};
    eprosima::fastcdr::FastBuffer buffer(key.data(), key.size());
    Cdr cdr(buffer, Cdr::BIG_ENDIANNESS, Cdr::CORBA_CDR);
    static_cast<T*>(data)->visit_key(detail::Writer{cdr});
    if (force_md5) {
      MD5 md5;
      md5.init();
      md5.update(key.data(), static_cast<unsigned int>(cdr.getSerializedDataLength()));
      md5.finalize();
      std::memcpy(handle->value, md5.digest, 16);
    } else {
      std::memcpy(handle->value, key.data(), 16);
    }
    return true;
  }

 private:
  // CDR size bookkeeping: where a member ends, given where the last one did
  // (offsets count from the body, after the 4-byte encapsulation).
  static std::size_t align(std::size_t at, std::size_t alignment) {
    const std::size_t body = at - 4;
    return 4 + (body + alignment - 1) / alignment * alignment;
  }
  template <typename M> static std::size_t aligned_end(std::size_t at, const M&) {
    return align(at, sizeof(M)) + sizeof(M);
  }
  template <typename E, std::size_t N> static std::size_t aligned_end(std::size_t at, const std::array<E, N>&) {
    return align(at, sizeof(E)) + N * sizeof(E);
  }
  static std::size_t aligned_end(std::size_t at, const std::string& s) { return align(at, 4) + 4 + s.size() + 1; }
  template <std::size_t N> static std::size_t aligned_end(std::size_t at, const BoundedString<N>& s) {
    return aligned_end(at, s.value.substr(0, N));
  }
};

}  // namespace qcar_fastdds
