#include "dds/identity.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "dds/config.hpp"

namespace qcar::dds {

std::string hex_guid(const std::uint8_t* v) {
  char hex[33];
  for (int i = 0; i < 16; ++i) std::snprintf(hex + 2 * i, 3, "%02x", v[i]);
  return hex;
}

std::string writer_participant(dds_entity_t reader, dds_instance_handle_t writer) {
  std::string guid;
  if (dds_builtintopic_endpoint_t* e = dds_get_matched_publication_data(reader, writer)) {
    guid = hex_guid(e->participant_key.v);
    dds_builtintopic_free_endpoint(e);
  }
  return guid;
}

namespace {

bool carries(const dds_qos_t* qos, const char* user_data) {
  void* value = nullptr;
  size_t size = 0;
  const bool ok = dds_qget_userdata(qos, &value, &size) && size == std::strlen(user_data) &&
                  std::memcmp(value, user_data, size) == 0;
  dds_free(value);
  return ok;
}

enum class Matched { kReadersOfWriter, kWritersOfReader };

// Calls visit(endpoint) for each endpoint (at most 64) that `entity` has
// matched: the readers of a writer, or the writers of a reader.
template <typename Visit>
void for_each_matched(dds_entity_t entity, Matched which, const Visit& visit) {
  const bool readers = which == Matched::kReadersOfWriter;
  dds_instance_handle_t handles[64];
  const dds_return_t n =
      readers ? dds_get_matched_subscriptions(entity, handles, 64) : dds_get_matched_publications(entity, handles, 64);
  for (dds_return_t i = 0; i < std::min<dds_return_t>(n, 64); ++i) {
    dds_builtintopic_endpoint_t* e = readers ? dds_get_matched_subscription_data(entity, handles[i])
                                             : dds_get_matched_publication_data(entity, handles[i]);
    if (e == nullptr) continue;  // gone meanwhile
    visit(*e);
    dds_builtintopic_free_endpoint(e);
  }
}

// The participants of the readers `writer` has matched.
std::vector<std::string> reader_participants(dds_entity_t writer) {
  std::vector<std::string> matched;
  for_each_matched(writer, Matched::kReadersOfWriter,
                   [&](const dds_builtintopic_endpoint_t& e) { matched.push_back(hex_guid(e.participant_key.v)); });
  return matched;
}

}  // namespace

bool hears_writer(dds_entity_t reader, const std::string& guid, const char* user_data) {
  if (guid.empty()) return false;
  bool heard = false;
  for_each_matched(reader, Matched::kWritersOfReader, [&](const dds_builtintopic_endpoint_t& e) {
    heard = heard || (hex_guid(e.participant_key.v) == guid && (user_data == nullptr || carries(e.qos, user_data)));
  });
  return heard;
}

std::string wire_protocol_words(int version) {
  return version < 0 ? "an unknown wire protocol" : "wire protocol " + std::to_string(version);
}

std::optional<int> writer_wire_protocol(dds_entity_t reader, dds_instance_handle_t writer) {
  dds_builtintopic_endpoint_t* e = dds_get_matched_publication_data(reader, writer);
  if (e == nullptr) return std::nullopt;
  void* value = nullptr;
  size_t size = 0;
  int version = 1;
  if (dds_qget_userdata(e->qos, &value, &size) && size > 0) {
    const std::string text(static_cast<const char*>(value), size);
    const std::string prefix = kProtocolUserDataPrefix;
    version = -1;
    if (text.compare(0, prefix.size(), prefix) == 0 && text.size() > prefix.size() &&
        text.size() <= prefix.size() + 6 && text.find_first_not_of("0123456789", prefix.size()) == std::string::npos)
      version = std::stoi(text.substr(prefix.size()));
  }
  dds_free(value);
  dds_builtintopic_free_endpoint(e);
  return version;
}

bool reaches_with(dds_entity_t writer, const std::string& guid, const char* user_data) {
  if (guid.empty()) return false;
  bool reached = false;
  for_each_matched(writer, Matched::kReadersOfWriter, [&](const dds_builtintopic_endpoint_t& e) {
    reached = reached || (hex_guid(e.participant_key.v) == guid && carries(e.qos, user_data));
  });
  return reached;
}

std::vector<std::string> readers_without(dds_entity_t writer, const char* user_data) {
  std::vector<std::string> without;
  for_each_matched(writer, Matched::kReadersOfWriter, [&](const dds_builtintopic_endpoint_t& e) {
    if (!carries(e.qos, user_data)) without.push_back(hex_guid(e.participant_key.v));
  });
  return without;
}

bool reaches_one_besides(dds_entity_t writer, const std::string& guid) {
  const std::vector<std::string> matched = reader_participants(writer);
  return std::any_of(matched.begin(), matched.end(), [&](const std::string& p) { return p != guid; });
}

bool reaches_all(dds_entity_t writer, const std::vector<std::string>& guids) {
  const std::vector<std::string> matched = reader_participants(writer);
  for (const auto& guid : guids)
    if (guid.empty() || std::find(matched.begin(), matched.end(), guid) == matched.end()) return false;
  return true;
}

bool WriterVerdicts::belongs(dds_entity_t reader, dds_instance_handle_t writer, const std::string& expected) {
  const auto known = answers_.find(writer);
  if (known != answers_.end()) return known->second;
  const std::string guid = writer_participant(reader, writer);
  const bool ok = !guid.empty() && guid == expected;
  if (!guid.empty()) answers_[writer] = ok;
  return ok;
}

void WriterVerdicts::learn(dds_entity_t reader, const std::string& expected) {
  dds_instance_handle_t writers[64];
  const dds_return_t n = dds_get_matched_publications(reader, writers, 64);
  for (dds_return_t i = 0; i < n && i < 64; ++i) belongs(reader, writers[i], expected);
}

}  // namespace qcar::dds
