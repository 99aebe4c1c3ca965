#include "dds/dds_support.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>

namespace qcar::dds {

DdsError::DdsError(const std::string& call, dds_return_t rc)
    : std::runtime_error(call + " failed: " + dds_strretcode(-rc)) {}

dds_return_t check(dds_return_t rc, const char* call) {
  if (rc < 0) throw DdsError(call, rc);
  return rc;
}

const char* loopback_config_xml() {
  return R"(<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface name="lo"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>
    <Peers><Peer address="127.0.0.1"/></Peers>
    <LeaseDuration>1s</LeaseDuration>
  </Discovery>
</Domain></CycloneDDS>)";
}

std::string select_config(const std::string& option) {
  std::string chosen = option;
  if (chosen.empty()) {
    const char* env = std::getenv("QCAR_DDS_CONFIG");
    if (env != nullptr) chosen = env;
  }
  if (chosen.empty()) return loopback_config_xml();
  if (chosen.front() == '<' || chosen.rfind("file://", 0) == 0) return chosen;
  return "file://" + chosen;
}

std::string partition_for(const std::string& run_name) { return "qcar." + run_name; }

Qos lockstep_qos() {
  Qos q(dds_create_qos());
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q.get(), 1, &xcdr1);
  return q;
}

Qos run_config_qos() {
  Qos q(dds_create_qos());
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_durability_service(q.get(), 0, DDS_HISTORY_KEEP_LAST, 1, -1, -1, -1);
  dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q.get(), 1, &xcdr1);
  return q;
}

Qos status_qos() {
  Qos q(dds_create_qos());
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_durability(q.get(), DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_durability_service(q.get(), 0, DDS_HISTORY_KEEP_LAST, 16, -1, -1, -1);
  dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q.get(), 1, &xcdr1);
  return q;
}

Qos partition_qos(const std::string& partition) {
  Qos q(dds_create_qos());
  dds_qset_partition1(q.get(), partition.c_str());
  return q;
}

Participant::Participant(dds_domainid_t domain, const std::string& config, const std::string& partition) {
  // Creating the domain with an explicit configuration, before the first
  // participant, takes precedence over CYCLONEDDS_URI.
  const dds_entity_t dom = dds_create_domain(domain, config.c_str());
  if (dom < 0 && dom != DDS_RETCODE_PRECONDITION_NOT_MET) check(dom, "dds_create_domain");
  participant_ = check(dds_create_participant(domain, nullptr, nullptr), "dds_create_participant");
  const Qos part = partition_qos(partition);
  publisher_ = check(dds_create_publisher(participant_, part.get(), nullptr), "dds_create_publisher");
  subscriber_ = check(dds_create_subscriber(participant_, part.get(), nullptr), "dds_create_subscriber");
}

Participant::~Participant() {
  if (participant_ > 0) dds_delete(participant_);
}

std::string Participant::guid() const {
  dds_guid_t g;
  check(dds_get_guid(participant_, &g), "dds_get_guid");
  char hex[33];
  for (int i = 0; i < 16; ++i) std::snprintf(hex + 2 * i, 3, "%02x", g.v[i]);
  return hex;
}

dds_entity_t Participant::topic(const dds_topic_descriptor_t* type, const char* name) {
  return check(dds_create_topic(participant_, type, name, nullptr, nullptr), "dds_create_topic");
}

dds_entity_t Participant::writer(dds_entity_t topic, const dds_qos_t* qos) {
  return check(dds_create_writer(publisher_, topic, qos, nullptr), "dds_create_writer");
}

dds_entity_t Participant::reader(dds_entity_t topic, const dds_qos_t* qos) {
  return check(dds_create_reader(subscriber_, topic, qos, nullptr), "dds_create_reader");
}

Waiter::Waiter(const Participant& participant)
    : waitset_(check(dds_create_waitset(participant.handle()), "dds_create_waitset")) {}

Waiter::~Waiter() { dds_delete(waitset_); }

void Waiter::attach_data(dds_entity_t reader) {
  const dds_entity_t cond = check(dds_create_readcondition(reader, DDS_ANY_STATE), "dds_create_readcondition");
  conditions_.push_back(cond);
  check(dds_waitset_attach(waitset_, cond, cond), "dds_waitset_attach");
}

void Waiter::attach_status(dds_entity_t entity, uint32_t mask) {
  check(dds_set_status_mask(entity, mask), "dds_set_status_mask");
  check(dds_waitset_attach(waitset_, entity, entity), "dds_waitset_attach");
}

void Waiter::attach_guard(dds_entity_t guard) { check(dds_waitset_attach(waitset_, guard, guard), "dds_waitset_attach"); }

bool Waiter::wait(dds_duration_t timeout) {
  const dds_return_t n = check(dds_waitset_wait(waitset_, nullptr, 0, timeout), "dds_waitset_wait");
  return n > 0;
}

int32_t publication_matched(dds_entity_t writer) {
  dds_publication_matched_status_t s;
  check(dds_get_publication_matched_status(writer, &s), "dds_get_publication_matched_status");
  return static_cast<int32_t>(s.current_count);
}

int32_t subscription_matched(dds_entity_t reader) {
  dds_subscription_matched_status_t s;
  check(dds_get_subscription_matched_status(reader, &s), "dds_get_subscription_matched_status");
  return static_cast<int32_t>(s.current_count);
}

std::string host_name() {
  char name[256] = {0};
  if (gethostname(name, sizeof name - 1) != 0) return "unknown";
  return name;
}

}  // namespace qcar::dds
