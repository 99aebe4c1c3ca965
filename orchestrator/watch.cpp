#include "orchestrator/watch.hpp"

#include <sys/prctl.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>

#include <map>
#include <memory>
#include <optional>
#include <string>

#include "common/errors.hpp"
#include "common/scenario.hpp"
#include "common/utf8.hpp"
#include "dds/config.hpp"
#include "dds/entities.hpp"
#include "dds/identity.hpp"
#include "dds/process.hpp"
#include "dds/roles.hpp"
#include "dds/signals.hpp"
#include "orchestrator/live_server.hpp"
#include "orchestrator/run_directory.hpp"
#include "qcar.h"

namespace qcar::orchestrator {

namespace {

constexpr dds_duration_t kPollNs = DDS_MSECS(200);
// --secure: the watcher's DDS Security identity, which may only read what the
// orchestrator publishes for watchers (deploy/security/make-pki.sh).
constexpr const char* kWatcherIdentity = "watcher";

// Throws InputError, naming why, for a configuration this qcar cannot
// follow: another wire protocol, or a scenario it cannot resolve.
std::string headline(const std::string& run_name, const qcar_RunConfig& config, dds_entity_t reader,
                     const dds_sample_info_t& info) {
  const std::optional<int> version = dds::writer_wire_protocol(reader, info.publication_handle);
  if (version && *version != dds::kWireProtocol)
    throw InputError("its orchestrator speaks " + dds::wire_protocol_words(*version) +
                     ", this qcar watch wire protocol " + std::to_string(dds::kWireProtocol) +
                     " (docs/protocol.md, \"Versions\")");
  ScenarioValues values;
  load_toml_text(values, config.scenario_toml != nullptr ? config.scenario_toml : "", "run configuration");
  const Scenario s = resolve(values);
  char text[256];
  std::snprintf(text, sizeof text,
                "run '%s': %s, actuator.delay %.6g s, controller.model_delay %.6g s, %lld steps of %.6g s",
                run_name.c_str(), to_string(s.controller.type), to_seconds(s.actuator.delay_ns),
                to_seconds(s.controller.model_delay_ns), static_cast<long long>(config.last_step + 1),
                to_seconds(config.step_ns));
  return text;
}

// What a watcher says of a configuration headline() refused: the run's own may still come.
std::string skipped_configuration(const std::string& run_name, const InputError& why) {
  return "skipped a configuration of run '" + run_name + "' that this qcar cannot read: " + printable_text(why.what());
}

std::string progress_line(const qcar_RunProgress& p, bool bar) {
  const double elapsed_s = static_cast<double>(p.wall_elapsed_ns) * 1e-9;
  const double rate = elapsed_s > 0 ? static_cast<double>(p.rows) / elapsed_s : 0;
  const double fraction = p.total_rows > 0 ? static_cast<double>(p.rows) / static_cast<double>(p.total_rows) : 0;
  char eta[32] = "-";
  if (rate > 0) std::snprintf(eta, sizeof eta, "%.1f s", static_cast<double>(p.total_rows - p.rows) / rate);
  std::string meter;
  if (bar) {
    constexpr int kWidth = 24;
    const int filled = static_cast<int>(fraction * kWidth);
    meter = "[" + std::string(filled, '#') + std::string(kWidth - filled, '.') + "] ";
  }
  char text[512];
  std::snprintf(text, sizeof text,
                "%s%5.1f%%  %lld/%lld rows  t %.3f s  %.0f steps/s  ETA %s | body %+.4g m, susp %+.4g m, "
                "U %+.5g N, u %+.5g N | rms body acc %.4g m/s^2, peak body %.4g m, rms tire load %.4g N",
                meter.c_str(), 100 * fraction, static_cast<long long>(p.rows), static_cast<long long>(p.total_rows),
                static_cast<double>(p.sim_time_ns) * 1e-9, rate, eta, p.body_disp, p.susp_travel, p.force_cmd,
                p.force_applied, p.rms_body_acc, p.peak_body_disp, p.rms_tire_load);
  return text;
}

// What follows "no run 'NAME' appeared ...": an unsecured watcher cannot see a secured run.
std::string why_unseen(const WatchRequest& request) {
  return request.security_dir.empty()
             ? " (a secured run shows only to a watcher given the same --secure DIR as qcar run)"
             : " (secured with the PKI in " + request.security_dir + ")";
}

// The page's message while `run` has not appeared, and the watcher's when it gives up.
std::string waiting_for(const WatchRequest& request, const std::string& run) {
  return "waiting for run '" + run + "' to appear in domain " + std::to_string(request.domain) + why_unseen(request);
}
std::string never_appeared(const WatchRequest& request) {
  char within[32];
  std::snprintf(within, sizeof within, " within %.3g s", request.timeout_s);
  return "no run '" + request.run_name + "' appeared in domain " + std::to_string(request.domain) + within +
         why_unseen(request);
}

// The watcher's DDS configuration: the process's, secured as `watcher` with --secure.
std::string watcher_config(const WatchRequest& request) {
  return dds::secured_config(dds::select_config(request.dds_config), request.security_dir, kWatcherIdentity);
}

// The watcher's DDS entities, deleted together (with a deadline).
struct WatchSession {
  explicit WatchSession(const WatchRequest& request)
      : participant(request.domain, watcher_config(request), dds::partition_for(request.run_name)),
        config_reader(participant.reader(participant.topic(&qcar_RunConfig_desc, dds::kRunConfigTopic),
                                         dds::run_config_qos().get())),
        progress_reader(participant.reader(participant.topic(&qcar_RunProgress_desc, dds::kProgressTopic),
                                           dds::run_config_qos().get())),
        guard(participant.guard_condition()),
        signals(guard, false),
        waiter(participant) {
    waiter.attach_data(config_reader);
    waiter.attach_data(progress_reader);
    waiter.attach_guard(guard);
  }
  // The live view's topics (--serve only).
  void read_live() {
    status_reader =
        participant.reader(participant.topic(&qcar_ParticipantStatus_desc, dds::kStatusTopic), dds::status_qos().get());
    live_reader =
        participant.reader(participant.topic(&qcar_LiveRows_desc, dds::kLiveTopic), dds::lockstep_qos().get());
    waiter.attach_data(status_reader);
    waiter.attach_data(live_reader);
  }
  dds::RunPartition participant;
  dds_entity_t config_reader, progress_reader, guard;
  dds_entity_t status_reader = 0, live_reader = 0;
  dds::SignalGuard signals;
  dds::Waiter waiter;
};

int follow(const WatchRequest& request, WatchSession& session, std::FILE* out) {
  const dds_entity_t config_reader = session.config_reader, progress_reader = session.progress_reader;
  dds::Waiter& waiter = session.waiter;

  const bool terminal = isatty(fileno(out)) != 0;
  std::optional<std::uint64_t> run_id;
  std::int64_t deadline = dds::wall_clock_ns() + static_cast<std::int64_t>(request.timeout_s * 1e9);
  std::int64_t next_line_ns = 0;
  bool orchestrator_seen = false;
  for (;;) {
    waiter.wait(kPollNs);
    if (terminating_signal() != 0) {
      if (terminal) std::fputc('\n', out);
      return exit_code_for_signal(terminating_signal());
    }
    dds::take_all<qcar_RunConfig>(config_reader, [&](const qcar_RunConfig& c, const dds_sample_info_t& info) {
      if (run_id) return;
      // A configuration this qcar cannot resolve (a stranger's, or a newer
      // qcar's) is skipped and said: the run's own may still come.
      try {
        const std::string line = headline(request.run_name, c, config_reader, info);
        run_id = c.run_id;
        std::fprintf(out, "%s\n", line.c_str());
      } catch (const InputError& e) {
        std::fprintf(out, "qcar watch: %s\n", skipped_configuration(request.run_name, e).c_str());
      }
      std::fflush(out);
    });
    std::optional<qcar_RunProgress> latest;
    dds::take_all<qcar_RunProgress>(progress_reader, [&](const qcar_RunProgress& p, const dds_sample_info_t&) {
      if (run_id && p.run_id == *run_id) latest = p;
    });
    const int32_t writers = dds::subscription_matched(progress_reader);
    orchestrator_seen = orchestrator_seen || writers > 0;
    const std::int64_t now = dds::wall_clock_ns();
    if (latest) {
      deadline = now + static_cast<std::int64_t>(request.timeout_s * 1e9);
      const bool done = latest->state != qcar_PROGRESS_RUNNING;
      if (terminal) {
        std::fprintf(out, "\r\033[K%s", progress_line(*latest, true).c_str());
      } else if (done || now >= next_line_ns) {
        std::fprintf(out, "%s\n", progress_line(*latest, false).c_str());
        next_line_ns = now + static_cast<std::int64_t>(request.interval_s * 1e9);
      }
      if (done) {
        if (terminal) std::fputc('\n', out);
        const bool complete = latest->state == qcar_PROGRESS_COMPLETE;
        std::fprintf(out,
                     complete ? "run complete: %lld of %lld rows in %.3f s\n"
                              : "run failed after %lld of %lld rows (%.3f s): %s\n",
                     static_cast<long long>(latest->rows), static_cast<long long>(latest->total_rows),
                     static_cast<double>(latest->wall_elapsed_ns) * 1e-9,
                     printable_text(latest->message).c_str());
        std::fflush(out);
        return complete ? 0 : 1;
      }
      std::fflush(out);
    }
    if (orchestrator_seen && writers == 0) {
      std::fprintf(out, "%sqcar watch: the orchestrator of run '%s' left without reporting the end\n",
                   terminal ? "\n" : "", request.run_name.c_str());
      return kExitFailed;
    }
    if (now > deadline) {
      if (run_id)
        std::fprintf(out, "%sqcar watch: no progress within %.3g s\n", terminal ? "\n" : "", request.timeout_s);
      else
        std::fprintf(out, "%sqcar watch: %s\n", terminal ? "\n" : "", never_appeared(request).c_str());
      return kExitFailed;
    }
  }
}

const char* participant_state(std::int32_t state) {
  switch (state) {
    case qcar_STATE_JOINED:
      return "joined";
    case qcar_STATE_READY:
      return "ready";
    case qcar_STATE_EXITING:
      return "exiting";
    case qcar_STATE_ERROR:
      return "error";
    default:
      return "unknown";
  }
}

// The statuses of the run's participants, and which of them are gone: a
// participant whose status writer no longer matches (LiveView::mark_lost()
// keeps one that said EXITING). `guids`: each role's participant.
void take_statuses(dds_entity_t reader, std::uint64_t run_id, LiveView& view,
                   std::map<std::string, std::string>& guids) {
  dds::take_all<qcar_ParticipantStatus>(reader, [&](const qcar_ParticipantStatus& s, const dds_sample_info_t&) {
    if (s.run_id != run_id) return;
    LiveParticipant p;
    p.state = participant_state(s.state);
    p.host = s.host;
    p.pid = s.pid;
    p.at_step = s.at_step;
    p.message = s.message;
    view.set_participant(dds::role_name(s.role), p);
    guids[dds::role_name(s.role)] = dds::hex_guid(s.guid);
  });
  for (const auto& [role, guid] : guids)
    if (!dds::hears_writer(reader, guid)) view.mark_lost(role);
}

// One run followed into its LiveView, from the run's own partition.
class RunFollower {
 public:
  RunFollower(const WatchRequest& request, std::shared_ptr<LiveView> view)
      : session_(request), run_name_(request.run_name), view_(std::move(view)) {
    session_.read_live();
  }
  dds::Waiter& waiter() { return session_.waiter; }
  bool appeared() const { return run_id_.has_value(); }
  // Takes what arrived. The run's exit code once it has ended (0 complete,
  // 1 failed or its orchestrator gone), and when it ended.
  std::optional<int> poll(std::int64_t now) {
    dds::take_all<qcar_RunConfig>(session_.config_reader, [&](const qcar_RunConfig& c, const dds_sample_info_t& info) {
      if (run_id_) return;
      try {
        view_->set_headline(headline(run_name_, c, session_.config_reader, info));
        run_id_ = c.run_id;
      } catch (const InputError& e) {
        view_->set_waiting(skipped_configuration(run_name_, e));
        std::fprintf(stderr, "qcar watch: %s\n", skipped_configuration(run_name_, e).c_str());
      }
    });
    if (!run_id_) return outcome_;
    take_statuses(session_.status_reader, *run_id_, *view_, guids_);
    dds::take_all<qcar_LiveRows>(session_.live_reader, [&](const qcar_LiveRows& live, const dds_sample_info_t&) {
      if (live.run_id == *run_id_) view_->add(live);
    });
    dds::take_all<qcar_RunProgress>(session_.progress_reader, [&](const qcar_RunProgress& p, const dds_sample_info_t&) {
      if (p.run_id != *run_id_) return;
      view_->set_progress(p);
      if (p.state != qcar_PROGRESS_RUNNING && !outcome_) end(p.state == qcar_PROGRESS_COMPLETE ? 0 : kExitFailed, now);
    });
    const int32_t writers = dds::subscription_matched(session_.progress_reader);
    orchestrator_seen_ = orchestrator_seen_ || writers > 0;
    if (orchestrator_seen_ && writers == 0 && !outcome_) {
      view_->set_orchestrator_gone("the orchestrator of run '" + run_name_ + "' left without reporting the end");
      end(kExitFailed, now);
    }
    return outcome_;
  }
  std::int64_t ended_ns() const { return ended_ns_; }

 private:
  void end(int outcome, std::int64_t now) {
    outcome_ = outcome;
    ended_ns_ = now;
  }

  WatchSession session_;
  const std::string run_name_;
  std::shared_ptr<LiveView> view_;
  std::optional<std::uint64_t> run_id_;
  std::optional<int> outcome_;
  std::int64_t ended_ns_ = 0;
  bool orchestrator_seen_ = false;
  std::map<std::string, std::string> guids_;  // each role's participant
};

// --serve with --run: that run followed into a LiveView that a LiveServer
// serves, until SIGINT or --linger after its end. Its exit code is the run's.
class OneRunView {
 public:
  explicit OneRunView(const WatchRequest& request)
      : request_(request),
        catalog_(request.run_name),
        view_(catalog_.followed().at(request.run_name)),
        follower_(request, view_) {
    view_->set_waiting(waiting_for(request, request.run_name));
  }

  int serve(std::FILE* out) {
    const auto [host, port] = parse_listen_address(request_.serve);
    LiveServer server(catalog_, host, port, request_.allow_hosts);
    std::fprintf(out, "qcar watch: the live view of run '%s' is at %s\n", request_.run_name.c_str(),
                 server.url().c_str());
    std::fflush(out);
    const std::int64_t deadline = dds::wall_clock_ns() + static_cast<std::int64_t>(request_.timeout_s * 1e9);
    std::optional<int> outcome;  // the run's exit code, once it ended
    for (;;) {
      follower_.waiter().wait(kPollNs);
      if (terminating_signal() != 0) return outcome ? *outcome : exit_code_for_signal(terminating_signal());
      const std::int64_t now = dds::wall_clock_ns();
      if (outcome && request_.linger_s >= 0 &&
          now - follower_.ended_ns() >= static_cast<std::int64_t>(request_.linger_s * 1e9))
        return *outcome;
      const std::optional<int> polled = follower_.poll(now);
      if (!follower_.appeared() && now > deadline) {
        std::fprintf(out, "qcar watch: %s\n", never_appeared(request_).c_str());
        return kExitFailed;
      }
      if (polled && !outcome) {
        outcome = polled;
        std::fprintf(out, "qcar watch: run '%s' %s; serving its last state%s\n", request_.run_name.c_str(),
                     *outcome == 0 ? "complete" : "failed", request_.linger_s >= 0 ? "" : " until SIGINT");
        std::fflush(out);
      }
    }
  }

 private:
  const WatchRequest request_;
  LiveCatalog catalog_;
  std::shared_ptr<LiveView> view_;
  RunFollower follower_;
};

// --serve without --run: the page lists the domain's runs (RunDirectory),
// and each run a page asks for is followed, until SIGINT (exit 0).
class RunListView {
 public:
  explicit RunListView(const WatchRequest& request)
      : request_(request),
        // Its own entities' partition; the runs come from discovery.
        partition_(request.domain, watcher_config(request), dds::partition_for("qcar")),
        directory_(partition_),
        guard_(partition_.guard_condition()),
        signals_(guard_, false),
        waiter_(partition_),
        catalog_("") {
    waiter_.attach_data(directory_.reader());
    waiter_.attach_guard(guard_);
  }

  int serve(std::FILE* out) {
    const auto [host, port] = parse_listen_address(request_.serve);
    LiveServer server(catalog_, host, port, request_.allow_hosts);
    std::fprintf(out, "qcar watch: the runs of domain %d are listed at %s%s\n", request_.domain, server.url().c_str(),
                 request_.security_dir.empty() ? " (secured ones only with --secure DIR)" : "");
    std::fflush(out);
    for (;;) {
      waiter_.wait(kPollNs / 2);
      if (terminating_signal() != 0) return 0;  // serving until told to stop is what was asked
      const std::int64_t now = dds::wall_clock_ns();
      directory_.update(now);
      const std::vector<RunSeen> runs = directory_.runs();
      catalog_.set_runs(runs);
      const std::map<std::string, std::shared_ptr<LiveView>> wanted = catalog_.followed();
      for (auto it = followers_.begin(); it != followers_.end();)
        it = wanted.count(it->first) != 0 ? std::next(it) : followers_.erase(it);
      for (const auto& [run, view] : wanted) {
        auto& follower = followers_[run];
        if (!follower) {
          WatchRequest one = request_;
          one.run_name = run;
          follower = std::make_unique<RunFollower>(one, view);
          const bool ended = std::any_of(runs.begin(), runs.end(), [&one](const RunSeen& r) {
            return r.name == one.run_name && !r.present;  // (a structured binding is not captured before C++20)
          });
          view->set_waiting(ended ? "run '" + run +
                                        "' ended before this watcher followed it: DDS keeps nothing of a run whose "
                                        "orchestrator has left (its results are in its --out folder)"
                                  : waiting_for(request_, run));
        }
        follower->poll(now);
      }
    }
  }

 private:
  const WatchRequest request_;
  dds::RunPartition partition_;
  RunDirectory directory_;
  dds_entity_t guard_;
  dds::SignalGuard signals_;
  dds::Waiter waiter_;
  LiveCatalog catalog_;
  std::map<std::string, std::unique_ptr<RunFollower>> followers_;  // by run
};

// Serves, then leaves DDS within the deadline (the entities go with `view`).
template <typename View>
int serve_then_leave(const WatchRequest& request, std::FILE* out) {
  auto view = std::make_unique<View>(request);
  const int code = view->serve(out);
  dds::leave_dds_within(dds::kTeardownDeadline, "qcar watch", code, [&] { view.reset(); });
  return code;
}

}  // namespace

int watch_run(const WatchRequest& request, std::FILE* out) {
  if (request.exit_with_parent > 0) {
    // SIGKILL: nothing of the watcher's is worth keeping once qcar run is gone.
    if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0) throw Error(std::string("prctl(PR_SET_PDEATHSIG): ") + std::strerror(errno));
    if (getppid() != static_cast<pid_t>(request.exit_with_parent)) return kExitFailed;  // it died before prctl
  }
  if (!request.serve.empty())
    return request.run_name.empty() ? serve_then_leave<RunListView>(request, out)
                                    : serve_then_leave<OneRunView>(request, out);
  auto session = std::make_unique<WatchSession>(request);
  const int code = follow(request, *session, out);
  dds::leave_dds_within(dds::kTeardownDeadline, "qcar watch", code, [&] { session.reset(); });
  return code;
}

}  // namespace qcar::orchestrator
