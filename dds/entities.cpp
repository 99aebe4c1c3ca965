#include "dds/entities.hpp"

#include <algorithm>
#include <cstring>
#include <map>
#include <mutex>

#include "dds/config.hpp"

namespace qcar::dds {

DdsError::DdsError(const std::string& call, dds_return_t rc) : Error(call + " failed: " + dds_strretcode(-rc)) {}

dds_return_t check(dds_return_t rc, const char* call) {
  if (rc < 0) throw DdsError(call, rc);
  return rc;
}

namespace {

Qos partition_qos(const std::string& partition) {
  Qos q(dds_create_qos());
  dds_qset_partition1(q.get(), partition.c_str());
  return q;
}

// The domain and the one DDS participant of this process on it, created
// with the first RunPartition's configuration and deleted with the last.
// One participant per process: Cyclone DDS 0.10.2 loses a newcomer's
// endpoints for good in a process whose older participant is deleted while
// the newcomer is being discovered (cyclonedds#1874), which is what two runs
// of a parallel sweep ending and starting side by side did.
std::shared_ptr<const dds_entity_t> acquire_participant(dds_domainid_t domain, const std::string& config) {
  static std::mutex mutex;
  static std::map<dds_domainid_t, std::weak_ptr<const dds_entity_t>> participants;
  const std::lock_guard<std::mutex> lock(mutex);
  if (auto existing = participants[domain].lock()) return existing;
  // Creating the domain with an explicit configuration, before the first
  // participant, takes precedence over CYCLONEDDS_URI.
  const dds_entity_t dom = dds_create_domain(domain, config.c_str());
  if (dom < 0 && dom != DDS_RETCODE_PRECONDITION_NOT_MET) {
    if (config != loopback_config_xml())
      throw InputError("the DDS configuration " +
                       (config.rfind("file://", 0) == 0 ? config.substr(7, config.find(",<") - 7)
                                                        : std::string("(inline XML)")) +
                       " was refused by Cyclone DDS (its message is above): " + dds_strretcode(-dom));
    check(dom, "dds_create_domain");
  }
  const dds_entity_t participant = dds_create_participant(domain, nullptr, nullptr);
  if (participant < 0) {
    if (dom > 0) dds_delete(dom);
    check(participant, "dds_create_participant");
  }
  // PRECONDITION_NOT_MET: someone else created the domain; it is theirs to delete.
  std::shared_ptr<const dds_entity_t> handle(new dds_entity_t(participant), [dom](const dds_entity_t* h) {
    dds_delete(*h);
    if (dom > 0) dds_delete(dom);
    delete h;
  });
  participants[domain] = handle;
  return handle;
}

}  // namespace

RunPartition::RunPartition(dds_domainid_t domain, const std::string& config, const std::string& partition)
    : shared_(acquire_participant(domain, config)), participant_(*shared_) {
  const Qos part = partition_qos(partition);
  publisher_ = check(dds_create_publisher(participant_, part.get(), nullptr), "dds_create_publisher");
  subscriber_ = check(dds_create_subscriber(participant_, part.get(), nullptr), "dds_create_subscriber");
}

RunPartition::~RunPartition() {
  // The readers and writers go with their subscriber and publisher.
  if (publisher_ > 0) dds_delete(publisher_);
  if (subscriber_ > 0) dds_delete(subscriber_);
  for (dds_entity_t e : owned_) dds_delete(e);
}

dds_entity_t RunPartition::topic(const dds_topic_descriptor_t* type, const char* name) {
  owned_.push_back(check(dds_create_topic(participant_, type, name, nullptr, nullptr), "dds_create_topic"));
  return owned_.back();
}

dds_entity_t RunPartition::guard_condition() {
  owned_.push_back(check(dds_create_guardcondition(participant_), "dds_create_guardcondition"));
  return owned_.back();
}

dds_entity_t RunPartition::writer(dds_entity_t topic, const dds_qos_t* qos) {
  return check(dds_create_writer(publisher_, topic, qos, nullptr), "dds_create_writer");
}

dds_entity_t RunPartition::reader(dds_entity_t topic, const dds_qos_t* qos) {
  return check(dds_create_reader(subscriber_, topic, qos, nullptr), "dds_create_reader");
}

dds_entity_t RunPartition::optional_writer(const dds_topic_descriptor_t* type, const char* name, const dds_qos_t* qos,
                                          const std::function<void(const char*)>& refused) {
  try {
    return writer(topic(type, name), qos);
  } catch (const DdsError& e) {
    refused(e.what());
    return -1;
  }
}

dds_entity_t RunPartition::optional_reader(dds_entity_t topic, const dds_qos_t* qos,
                                          const std::function<void(const char*)>& refused) {
  try {
    return reader(topic, qos);
  } catch (const DdsError& e) {
    refused(e.what());
    return -1;
  }
}

Waiter::Waiter(const RunPartition& partition)
    : waitset_(check(dds_create_waitset(partition.dds_participant()), "dds_create_waitset")) {}

Waiter::~Waiter() { dds_delete(waitset_); }

void Waiter::attach_data(dds_entity_t reader) {
  const dds_entity_t cond = check(dds_create_readcondition(reader, DDS_ANY_STATE), "dds_create_readcondition");
  conditions_.push_back(cond);
  check(dds_waitset_attach(waitset_, cond, cond), "dds_waitset_attach");
}

void Waiter::detach_data(dds_entity_t reader) {
  for (auto it = conditions_.begin(); it != conditions_.end(); ++it) {
    if (dds_get_parent(*it) != reader) continue;
    check(dds_waitset_detach(waitset_, *it), "dds_waitset_detach");
    dds_delete(*it);
    conditions_.erase(it);
    return;
  }
}

void Waiter::attach_status(dds_entity_t entity, uint32_t mask) {
  check(dds_set_status_mask(entity, mask), "dds_set_status_mask");
  check(dds_waitset_attach(waitset_, entity, entity), "dds_waitset_attach");
}

void Waiter::attach_guard(dds_entity_t guard) { check(dds_waitset_attach(waitset_, guard, guard), "dds_waitset_attach"); }

void Waiter::wait(dds_duration_t timeout) {
  check(dds_waitset_wait(waitset_, nullptr, 0, timeout), "dds_waitset_wait");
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

}  // namespace qcar::dds
