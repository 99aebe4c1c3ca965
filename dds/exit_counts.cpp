#include "dds/exit_counts.hpp"

#include <cstdlib>
#include <functional>
#include <map>
#include <sstream>

namespace qcar::dds {
namespace {

constexpr const char* kPrefix = "counts";

// The phrases, each for the counts it names; said in this order.
struct Phrase {
  std::vector<const char*> names;  // the first one present says the phrase
  std::function<std::string(const std::function<std::string(const char*)>&)> say;
};

const std::vector<Phrase>& phrases() {
  static const std::vector<Phrase> table = {
      {{"preview_short", "preview_commands", "preview_horizon"},
       [](const auto& v) {
         return "road preview: " + v("preview_short") + " of " + v("preview_commands") + " commands had less than " +
                v("preview_horizon") + " steps of it arrived (the estimate covered the rest)";
       }},
      {{"relayed", "dropped", "in_flight"},
       [](const auto& v) {
         const std::string in_flight = v("in_flight");
         return "relayed " + v("relayed") + " samples, dropped " + v("dropped") +
                (in_flight == "0" ? "" : ", " + in_flight + " still in flight at the end");
       }},
      {{"records_samples", "records_batch"},
       [](const auto& v) {
         return "recorded in " + v("records_samples") + " records sample(s) of up to " + v("records_batch") + " steps";
       }},
      {{"block_steps"}, [](const auto& v) { return "sent its outputs in blocks of " + v("block_steps") + " steps"; }},
      {{"grant_blocks"}, [](const auto& v) { return "took its grants in " + v("grant_blocks") + " block(s)"; }},
      {{"per_step_readers"},
       [](const auto& v) {
         return "sent each output on its own: " + v("per_step_readers") +
                " reader(s) of its output topic read no blocks (docs/protocol.md, \"Blocks\")";
       }},
      {{"pipeline_lead", "published_ahead"},
       [](const auto& v) {
         return "pipelined with lead " + v("pipeline_lead") + ": published " + v("published_ahead") +
                " output(s) ahead of their grant's input";
       }},
      {{"held_back"},
       [](const auto& v) {
         return "held back " + v("held_back") +
                " output(s) until their readers had acknowledged enough (the writer's history was full)";
       }},
  };
  return table;
}

}  // namespace

std::string encode_exit_counts(const ExitCounts& counts) {
  if (counts.empty()) return "";
  std::string message = kPrefix;
  for (const auto& [name, value] : counts) {
    const std::string word = " " + name + "=" + std::to_string(value);
    if (message.size() + word.size() > kMaxExitMessage) break;
    message += word;
  }
  return message;
}

ExitReport decode_exit_message(const std::string& message) {
  const std::string head = std::string(kPrefix) + " ";
  if (message.compare(0, head.size(), head) != 0) return {{}, message};
  ExitCounts counts;
  std::istringstream words(message.substr(head.size()));
  for (std::string word; words >> word;) {
    const auto eq = word.find('=');
    char* end = nullptr;
    const long long value = eq == std::string::npos ? 0 : std::strtoll(word.c_str() + eq + 1, &end, 10);
    // Not ours after all (a user's message that starts with the word): kept as it came.
    if (eq == 0 || eq == std::string::npos || end == word.c_str() + eq + 1 || *end != '\0') return {{}, message};
    counts.emplace_back(word.substr(0, eq), value);
  }
  if (counts.empty()) return {{}, message};
  return {counts, describe_exit_counts(counts)};
}

std::string describe_exit_counts(const ExitCounts& counts) {
  std::map<std::string, std::int64_t> by_name(counts.begin(), counts.end());
  const auto value = [&](const char* name) {
    const auto it = by_name.find(name);
    return it == by_name.end() ? std::string("?") : std::to_string(it->second);
  };
  std::vector<std::string> said;
  for (const Phrase& phrase : phrases()) {
    bool present = false;
    for (const char* name : phrase.names) present = present || by_name.count(name) > 0;
    if (!present) continue;
    said.push_back(phrase.say(value));
    for (const char* name : phrase.names) by_name.erase(name);
  }
  for (const auto& [name, count] : counts)
    if (by_name.count(name) > 0) said.push_back(name + " " + std::to_string(count));
  std::string message;
  for (const std::string& s : said) message += (message.empty() ? "" : "; ") + s;
  return message;
}

}  // namespace qcar::dds
