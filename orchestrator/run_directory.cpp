#include "orchestrator/run_directory.hpp"

#include <algorithm>
#include <cstring>

#include "common/run_name.hpp"
#include "dds/roles.hpp"

namespace qcar::orchestrator {

namespace {

constexpr const char* kPartitionPrefix = "qcar.";

std::string key_text(const dds_guid_t& key) { return std::string(reinterpret_cast<const char*>(key.v), sizeof key.v); }

// The run a publication belongs to: a qcar_progress writer in one partition
// qcar.NAME with a valid NAME; empty otherwise (another topic, or not qcar's).
std::string run_of(const dds_builtintopic_endpoint_t& endpoint) {
  if (endpoint.topic_name == nullptr || std::strcmp(endpoint.topic_name, dds::kProgressTopic) != 0) return {};
  uint32_t n = 0;
  char** names = nullptr;
  if (!dds_qget_partition(endpoint.qos, &n, &names)) return {};
  std::string run;
  if (n == 1 && std::strncmp(names[0], kPartitionPrefix, std::strlen(kPartitionPrefix)) == 0) {
    run = names[0] + std::strlen(kPartitionPrefix);
    if (!run_name_problem(run).empty()) run.clear();
  }
  for (uint32_t i = 0; i < n; ++i) dds_free(names[i]);
  dds_free(names);
  return run;
}

}  // namespace

RunDirectory::RunDirectory(const dds::RunPartition& partition)
    : reader_(dds::check(
          dds_create_reader(partition.dds_participant(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr),
          "dds_create_reader(DCPSPublication)")) {}

RunDirectory::~RunDirectory() { dds_delete(reader_); }

void RunDirectory::update(std::int64_t now_ns) {
  // Writers that came: read, and left in the reader, so that a writer that
  // goes later is still known by its last sample.
  dds::detail::each_loaned<dds_builtintopic_endpoint_t>(
      reader_,
      [this](void** s, dds_sample_info_t* i, int n) {
        return dds_read_mask(reader_, s, i, n, n,
                             DDS_NOT_READ_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_ALIVE_INSTANCE_STATE);
      },
      "dds_read_mask(DCPSPublication)",
      [&](const dds_builtintopic_endpoint_t& endpoint, const dds_sample_info_t&) {
        const std::string run = run_of(endpoint);
        if (run.empty()) return;
        writers_[key_text(endpoint.key)] = run;
        RunSeen& seen = runs_[run];
        if (seen.name.empty()) seen = RunSeen{run, true, now_ns, 0};
        seen.present = true;
        seen.ended_ns = 0;
      });
  // Writers that went: taken, so that the reader holds only the living.
  // (Their key is valid in an invalid sample too: the dispose itself.)
  std::vector<std::string> gone;
  for (;;) {
    constexpr int kBatch = 64;
    void* samples[kBatch] = {nullptr};
    dds_sample_info_t infos[kBatch];
    const dds_return_t n =
        dds::check(dds_take_mask(reader_, samples, infos, kBatch, kBatch,
                                 DDS_ANY_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_NOT_ALIVE_DISPOSED_INSTANCE_STATE |
                                     DDS_NOT_ALIVE_NO_WRITERS_INSTANCE_STATE),
                   "dds_take_mask(DCPSPublication)");
    for (dds_return_t i = 0; i < n; ++i)
      gone.push_back(key_text(static_cast<const dds_builtintopic_endpoint_t*>(samples[i])->key));
    if (n > 0) dds_return_loan(reader_, samples, n);
    if (n < kBatch) break;
  }
  for (const std::string& key : gone) {
    const auto it = writers_.find(key);
    if (it == writers_.end()) continue;
    const std::string run = it->second;
    writers_.erase(it);
    const bool still_there =
        std::any_of(writers_.begin(), writers_.end(), [&](const auto& w) { return w.second == run; });
    if (!still_there && runs_.count(run) != 0) {
      runs_[run].present = false;
      runs_[run].ended_ns = now_ns;
    }
  }
  while (runs_.size() > kMaxRuns) {  // forget the run that ended first (only ended ones)
    auto oldest = runs_.end();
    for (auto it = runs_.begin(); it != runs_.end(); ++it)
      if (!it->second.present && (oldest == runs_.end() || it->second.ended_ns < oldest->second.ended_ns)) oldest = it;
    if (oldest == runs_.end()) break;
    runs_.erase(oldest);
  }
}

std::vector<RunSeen> RunDirectory::runs() const {
  std::vector<RunSeen> list;
  for (const auto& [name, seen] : runs_) list.push_back(seen);
  std::sort(list.begin(), list.end(), [](const RunSeen& a, const RunSeen& b) {
    if (a.present != b.present) return a.present;
    return a.present ? a.seen_ns > b.seen_ns : a.ended_ns > b.ended_ns;
  });
  return list;
}

}  // namespace qcar::orchestrator
