// Who is behind a DDS endpoint: a participant's GUID, the participant of a
// matched writer or reader, and per-writer verdicts on whether a writer
// belongs to an expected participant. Participants and the orchestrator
// admit samples by these identities (docs/protocol.md, "Identity").
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace qcar::dds {

// A participant's 16-byte GUID as 32 hex digits, as ParticipantStatus.guid
// and summary.json give it; a matched endpoint's participant_key compares
// equal to its participant's status GUID.
std::string hex_guid(const std::uint8_t* v);

// The GUID of the participant behind `writer`, matched by `reader`; empty
// when it is gone.
std::string writer_participant(dds_entity_t reader, dds_instance_handle_t writer);

// Whether `reader` has matched a writer of the participant `guid`; with
// `user_data`, a writer whose QoS carries exactly that user data.
bool hears_writer(dds_entity_t reader, const std::string& guid, const char* user_data = nullptr);
// The wire protocol a matched writer announces in its user data
// ("qcar.protocol=N", dds/config.hpp): 1 when it announces none (qcar
// before versions were announced), -1 for words that are not a version,
// nothing for a writer already gone.
std::optional<int> writer_wire_protocol(dds_entity_t reader, dds_instance_handle_t writer);
// That version in words: "wire protocol 2", or "an unknown wire protocol" for -1.
std::string wire_protocol_words(int version);

// Whether `writer` has matched a reader of every participant in `guids`
// (false if one of them is empty: not known yet).
bool reaches_all(dds_entity_t writer, const std::vector<std::string>& guids);

// Whether `writer` has matched a reader of the participant `guid` whose QoS
// carries exactly `user_data`.
bool reaches_with(dds_entity_t writer, const std::string& guid, const char* user_data);

// The participants of the readers `writer` has matched whose QoS does not
// carry exactly `user_data` (at most 64 readers are looked at).
std::vector<std::string> readers_without(dds_entity_t writer, const char* user_data);

// Whether `writer` has matched a reader of some participant other than
// `guid`: where only the orchestrator's identity is known (an old secure
// PKI), its reader must not pass for the consumer's.
bool reaches_one_besides(dds_entity_t writer, const std::string& guid);

// Per-writer answers to "does this writer belong to the participant
// `expected`?", kept once asked: a writer's participant never changes. An
// answer is not kept while the writer is already gone (its participant
// unknown).
class WriterVerdicts {
 public:
  bool belongs(dds_entity_t reader, dds_instance_handle_t writer, const std::string& expected);
  // Asks now for every writer `reader` has matched (at most 64): the
  // samples of a writer that leaves before its first sample is taken are
  // still its own.
  void learn(dds_entity_t reader, const std::string& expected);

 private:
  std::map<dds_instance_handle_t, bool> answers_;
};

}  // namespace qcar::dds
