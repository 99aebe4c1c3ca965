#include "orchestrator/live_view.hpp"

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>

#include "common/run_name.hpp"
#include "dds/entities.hpp"
#include "results/json_text.hpp"

namespace qcar::orchestrator {

namespace {

const char* progress_state(std::int32_t state) {
  switch (state) {
    case qcar_PROGRESS_RUNNING:
      return "running";
    case qcar_PROGRESS_COMPLETE:
      return "complete";
    case qcar_PROGRESS_FAILED:
      return "failed";
    default:
      return "waiting";
  }
}

}  // namespace

// ---- LiveView ----------------------------------------------------------------

void LiveView::changed() {
  ++version_;
  change_.notify_all();
}

void LiveView::set_headline(const std::string& headline) {
  const std::lock_guard<std::mutex> lock(mutex_);
  headline_ = headline;
  if (state_ == "waiting") message_.clear();  // the run appeared
  changed();
}

void LiveView::set_waiting(const std::string& message) {
  const std::lock_guard<std::mutex> lock(mutex_);
  message_ = message;
  changed();
}

void LiveView::set_progress(const qcar_RunProgress& p) {
  const std::lock_guard<std::mutex> lock(mutex_);
  progress_ = p;
  has_progress_ = true;
  state_ = progress_state(p.state);
  message_ = p.message;
  for (auto& [role, q] : participants_)  // what qcar run said of it
    if (q.state == "lost" && q.message.empty()) q.message = message_;
  changed();
}

void LiveView::set_participant(const std::string& role, const LiveParticipant& p) {
  const std::lock_guard<std::mutex> lock(mutex_);
  participants_[role] = p;
  changed();
}

void LiveView::mark_lost(const std::string& role) {
  const std::lock_guard<std::mutex> lock(mutex_);
  auto it = participants_.find(role);
  if (it == participants_.end() || it->second.state == "exiting") return;  // it left as it should
  it->second.state = "lost";
  if (state_ == "failed") it->second.message = message_;
  changed();
}

void LiveView::set_orchestrator_gone(const std::string& message) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (state_ == "complete" || state_ == "failed") return;
  state_ = "failed";
  message_ = message;
  changed();
}

void LiveView::add(const qcar_LiveRows& live) {
  const std::lock_guard<std::mutex> lock(mutex_);
  bucket_ns_ = live.bucket_ns;
  modelled_delay_s_ = live.modelled_delay_s;
  for (std::uint32_t i = 0; i < live.buckets._length; ++i) {
    const qcar_LiveBucket& b = live.buckets._buffer[i];
    // The run's own buckets are bounded; a stranger's indices are not kept past that.
    if (b.index < 0 || (buckets_.size() > 4096 && buckets_.count(b.index) == 0)) continue;
    buckets_[b.index] = b;
  }
  latency_edges_us_.assign(live.latency_edges_us._buffer,
                           live.latency_edges_us._buffer + live.latency_edges_us._length);
  links_.clear();
  for (std::uint32_t i = 0; i < live.links._length; ++i) {
    const qcar_LiveLink& l = live.links._buffer[i];
    links_.emplace_back(l.name, std::vector<std::int64_t>(l.counts._buffer, l.counts._buffer + l.counts._length));
  }
  changed();
}

std::string LiveView::state_json() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::ordered_json j;
  j["run"] = run_name_;
  j["headline"] = headline_;
  j["state"] = state_;
  j["message"] = message_;
  j["version"] = version_;
  if (has_progress_) {
    const qcar_RunProgress& p = progress_;
    const double elapsed_s = static_cast<double>(p.wall_elapsed_ns) * 1e-9;
    const double rate = elapsed_s > 0 ? static_cast<double>(p.rows) / elapsed_s : 0;
    j["progress"] = {{"rows", p.rows},
                     {"total_rows", p.total_rows},
                     {"sim_time_s", static_cast<double>(p.sim_time_ns) * 1e-9},
                     {"wall_elapsed_s", elapsed_s},
                     {"steps_per_s", rate},
                     {"eta_s", rate > 0 ? static_cast<double>(p.total_rows - p.rows) / rate : -1.0},
                     {"body_disp", p.body_disp},
                     {"susp_travel", p.susp_travel},
                     {"force_cmd", p.force_cmd},
                     {"force_applied", p.force_applied},
                     {"rms_body_acc", p.rms_body_acc},
                     {"peak_body_disp", p.peak_body_disp},
                     {"peak_susp_travel", p.peak_susp_travel},
                     {"rms_tire_load", p.rms_tire_load}};
  } else {
    j["progress"] = nullptr;
  }
  auto& participants = j["participants"] = nlohmann::ordered_json::array();
  for (const auto& [role, p] : participants_)
    participants.push_back({{"role", role},
                            {"state", p.state},
                            {"host", p.host},
                            {"pid", p.pid},
                            {"at_step", p.at_step},
                            {"message", p.message}});
  j["modelled_delay_s"] = modelled_delay_s_;
  j["bucket_s"] = static_cast<double>(bucket_ns_) * 1e-9;
  j["buckets"] = buckets_.size();
  j["latency_edges_us"] = latency_edges_us_;
  auto& links = j["links"] = nlohmann::ordered_json::array();
  for (const auto& [name, counts] : links_) links.push_back({{"name", name}, {"counts", counts}});
  return json_text(j);
}

std::string LiveView::buckets_json(std::int64_t since) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  const double bucket_s = static_cast<double>(bucket_ns_) * 1e-9;
  for (auto it = buckets_.lower_bound(since); it != buckets_.end(); ++it) {
    const qcar_LiveBucket& b = it->second;
    rows.push_back({b.index, static_cast<double>(b.index) * bucket_s, b.body_min, b.body_max, b.susp_min, b.susp_max,
                    b.command_min, b.command_max, b.applied_min, b.applied_max, b.delay_min, b.delay_max});
  }
  nlohmann::ordered_json j;
  j["columns"] = {"index",       "t_s",         "body_min",    "body_max",    "susp_min",  "susp_max",
                  "command_min", "command_max", "applied_min", "applied_max", "delay_min", "delay_max"};
  j["rows"] = rows;
  return json_text(j);
}

std::uint64_t LiveView::wait_for_change(std::uint64_t seen, int timeout_ms) const {
  std::unique_lock<std::mutex> lock(mutex_);
  change_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return closed_ || version_ != seen; });
  return version_;
}

void LiveView::close() {
  const std::lock_guard<std::mutex> lock(mutex_);
  closed_ = true;
  change_.notify_all();
}

std::string LiveView::state() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return state_;
}

bool LiveView::closed() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return closed_;
}

// ---- LiveCatalog ---------------------------------------------------------------

LiveCatalog::LiveCatalog(std::string only_run) : only_run_(std::move(only_run)) {
  if (!only_run_.empty()) views_[only_run_] = {std::make_shared<LiveView>(only_run_), 0};
}

std::shared_ptr<LiveView> LiveCatalog::find(const std::string& run, int& status, std::string& why) {
  const std::lock_guard<std::mutex> lock(mutex_);
  const std::int64_t now = dds::wall_clock_ns();
  if (!only_run_.empty()) {
    if (run.empty() || run == only_run_) return views_.at(only_run_).view;
    status = 404;
    why = "this watcher follows run '" + only_run_ + "' only";
    return nullptr;
  }
  if (run.empty()) {
    status = 400;
    why = "which run? ?run=NAME (the domain's runs: /api/runs)";
    return nullptr;
  }
  if (const std::string problem = run_name_problem(run); !problem.empty()) {
    status = 400;
    why = "run '" + run.substr(0, 80) + "': " + problem;
    return nullptr;
  }
  if (auto it = views_.find(run); it != views_.end()) {
    it->second.asked_ns = now;
    return it->second.view;
  }
  // Only a run some orchestrator has announced takes a slot: made-up names
  // would hold all of them.
  if (std::none_of(runs_.begin(), runs_.end(), [&](const RunSeen& r) { return r.name == run; })) {
    status = 404;
    why = "no run '" + run + "' has been announced in this domain (its runs: /api/runs)";
    return nullptr;
  }
  if (closed_) {
    status = 503;
    why = "the watcher is stopping";
    return nullptr;
  }
  if (views_.size() >= kMaxFollowed) {
    // Room is made by the run asked about least recently, if nobody asked for a minute.
    auto idle = views_.begin();
    for (auto it = views_.begin(); it != views_.end(); ++it)
      if (it->second.asked_ns < idle->second.asked_ns) idle = it;
    if (now - idle->second.asked_ns < kIdleNs) {
      status = 503;
      why = "following " + std::to_string(kMaxFollowed) + " runs already (a run nobody looked at for " +
            std::to_string(kIdleNs / 1'000'000'000) + " s makes room)";
      return nullptr;
    }
    idle->second.view->close();
    views_.erase(idle);
  }
  auto view = std::make_shared<LiveView>(run);
  views_[run] = {view, now};
  return view;
}

std::string LiveCatalog::runs_json() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::ordered_json j;
  j["lists_runs"] = only_run_.empty();
  auto& runs = j["runs"] = nlohmann::ordered_json::array();
  const auto add = [&](const std::string& name, bool present) {
    const auto it = views_.find(name);
    runs.push_back({{"name", name},
                    {"present", present},
                    {"followed", it != views_.end()},
                    {"state", it != views_.end() ? it->second.view->state() : "not followed"}});
  };
  if (!only_run_.empty()) {
    add(only_run_, true);
  } else {
    for (const RunSeen& r : runs_) add(r.name, r.present);
  }
  return json_text(j);
}

void LiveCatalog::close() {
  const std::lock_guard<std::mutex> lock(mutex_);
  closed_ = true;
  for (auto& [run, f] : views_) f.view->close();
}

std::map<std::string, std::shared_ptr<LiveView>> LiveCatalog::followed() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  std::map<std::string, std::shared_ptr<LiveView>> views;
  for (const auto& [run, f] : views_) views[run] = f.view;
  return views;
}

void LiveCatalog::set_runs(std::vector<RunSeen> runs) {
  const std::lock_guard<std::mutex> lock(mutex_);
  runs_ = std::move(runs);
  if (!only_run_.empty() || closed_) return;
  const std::int64_t now = dds::wall_clock_ns();
  for (const RunSeen& r : runs_)
    if (r.present && views_.size() < kMaxFollowed && views_.count(r.name) == 0)
      views_[r.name] = {std::make_shared<LiveView>(r.name), now};
}

}  // namespace qcar::orchestrator
