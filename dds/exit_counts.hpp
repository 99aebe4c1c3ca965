// What a participant counted over its run, for summary.json and for people
// (docs/protocol.md, "Exit counts"). Its EXITING status carries them in its
// message as "counts NAME=VALUE ...", within the message's 255 characters;
// the orchestrator reads them back and says them in words. A message
// without that prefix (a participant from before, or one of the user's own)
// is kept as it was, with no counts.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace qcar::dds {

// In the order they are said.
using ExitCounts = std::vector<std::pair<std::string, std::int64_t>>;

// qcar_ParticipantStatus.message is a string<255>.
constexpr std::size_t kMaxExitMessage = 255;

// The status message for `counts` ("" for none): at most kMaxExitMessage
// characters, so a count that would not fit whole is left out with the
// ones after it (qcar's own come to about 200 at their largest).
std::string encode_exit_counts(const ExitCounts& counts);

struct ExitReport {
  ExitCounts counts;    // empty for a message without them
  std::string message;  // in words: the counts, or the message as it came
};
ExitReport decode_exit_message(const std::string& message);

// The counts in words, as the summary prints them. A count this version
// does not know is said as "NAME VALUE".
std::string describe_exit_counts(const ExitCounts& counts);

}  // namespace qcar::dds
