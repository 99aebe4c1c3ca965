// What the generic node holds by step, typed by wire sample: its input
// samples until a grant names one (InputBuffer), the road preview it reads
// (PreviewBuffer), and the outputs it keeps for the orchestrator
// (RecordsBatcher).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "common/errors.hpp"
#include "common/samples.hpp"
#include "dds/entities.hpp"
#include "dds/node_flow.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {

// A component's input samples, buffered by step until a grant names one
// (the delivery schedule): the sample a grant names, the equilibrium (-1),
// or in real time the newest that has arrived by now. A sample already
// handed on is held for the steps that name it again (a held sample), even
// after it left the buffer.
template <typename Wire>
class InputBuffer {
 public:
  // retention_steps: how long a sample stays deliverable fresh (the link's
  // longest delay in steps, plus one); hold_on_missing: in real time,
  // whether a step with no new sample keeps the last one.
  void configure(std::int64_t retention_steps, bool hold_on_missing) {
    retention_steps_ = retention_steps;
    hold_on_missing_ = hold_on_missing;
  }
  std::int64_t retention_steps() const { return retention_steps_; }

  // Whether step `step` is buffered already or is the held one (a repeat).
  bool has(std::int64_t step) const { return samples_.count(step) > 0 || step == held_step_; }
  // Whether a grant naming `input_step` can be served now.
  bool ready_for(std::int64_t input_step) const {
    return input_step < 0 || input_step == held_step_ || samples_.count(input_step) > 0;
  }

  // A received sample, its send-to-receive latency and when it counts as
  // arrived (later than now by an injected wall-clock delay).
  void add(const Wire& sample, std::int64_t latency_ns, std::int64_t available_ns) {
    samples_[sample.sample_step] = {sample, latency_ns, available_ns};
  }

  // The sample that grant `grant_step` names: -1 is zero (the equilibrium);
  // kNewestArrived (real time) is the newest that has arrived by `now_ns`.
  // ProtocolError for a step never received.
  Delivered<Wire> take(std::int64_t grant_step, std::int64_t input_step, std::int64_t now_ns) {
    // Samples older than the link's longest delay can no longer be delivered fresh.
    samples_.erase(samples_.begin(), samples_.lower_bound(grant_step - retention_steps_));
    if (input_step == kNewestArrived) {
      auto newest = samples_.end();
      for (auto it = samples_.begin(); it != samples_.end() && it->first <= grant_step; ++it)
        if (it->second.available_ns <= now_ns) newest = it;
      if (newest != samples_.end() && newest->first > held_step_) {
        held_ = newest->second;
        held_step_ = newest->first;
      } else if (!hold_on_missing_ || held_step_ < 0) {
        return {};
      }
      return {held_.sample, held_step_, held_.latency_ns};
    }
    if (input_step < 0) return {};
    if (input_step != held_step_) {
      const auto it = samples_.find(input_step);
      if (it == samples_.end())
        throw ProtocolError("grant for step " + std::to_string(grant_step) + " names input step " +
                            std::to_string(input_step) + ", which was never received");
      held_ = it->second;
      held_step_ = input_step;
    }
    return {held_.sample, input_step, held_.latency_ns};
  }

 private:
  struct Buffered {
    Wire sample{};
    std::int64_t latency_ns = -1;  // send to receive, wall clock
    std::int64_t available_ns = 0;  // when it counts as arrived
  };
  std::map<std::int64_t, Buffered> samples_;  // by step
  Buffered held_{};
  std::int64_t held_step_ = -1;
  std::int64_t retention_steps_ = 1;
  bool hold_on_missing_ = true;
};

// The road preview a component reads (controller.road = "preview";
// docs/protocol.md, "Road preview"): exogenous samples that arrive ahead of
// the lockstep, kept by step and handed on before the step that needs them.
// In lockstep every step's sample is waited for and handed on in step
// order; in real time what has arrived by then is used.
class PreviewBuffer {
 public:
  // horizon_steps: P, acting on step k needs the samples through k + P.
  void configure(bool realtime, std::int64_t horizon_steps) {
    realtime_ = realtime;
    horizon_steps_ = horizon_steps;
  }
  std::int64_t horizon_steps() const { return horizon_steps_; }
  // The last step handed on in lockstep (-1: none yet).
  std::int64_t handed_on_through() const { return handed_on_through_; }
  bool has(std::int64_t step) const { return samples_.count(step) > 0; }

  // The received sample of `step`, and when it counts as arrived.
  void add(std::int64_t step, const RoadPreviewSample& sample, std::int64_t available_ns) {
    samples_[step] = {sample, available_ns};
  }
  // Whether step `grant_step` may be acted on: its horizon's samples have
  // all come (in real time the wall clock waits for nothing).
  bool ready_for(std::int64_t grant_step) const;
  // Hands on what step `grant_step` needs, through its horizon, in step
  // order. ProtocolError for a sample missing in lockstep.
  void hand_on(std::int64_t grant_step, std::int64_t now_ns,
               const std::function<void(const RoadPreviewSample&)>& to);

 private:
  struct Pending {
    RoadPreviewSample sample;
    std::int64_t available_ns = 0;  // when it counts as arrived (real-time pacing)
  };
  bool realtime_ = false;
  std::int64_t horizon_steps_ = 0;
  std::map<std::int64_t, Pending> samples_;  // received, by step, not yet handed on
  std::int64_t handed_on_through_ = -1;
};

// Records in batches (docs/protocol.md, "Records in batches"): a producer
// keeps each output it publishes for the orchestrator and sends up to
// run.record_batch of them in one records sample on its role's records
// topic, instead of the orchestrator reading its output topic.
template <typename OutputWire>
class RecordsBatcher {
 public:
  using RecordsWire = typename WireType<OutputWire>::Records;

  // `writer` > 0 sends batches of `batch` outputs; otherwise none is kept.
  void open(dds_entity_t writer, std::int64_t batch, std::uint64_t run_id) {
    writer_ = writer;
    batch_ = writer > 0 ? batch : 1;
    run_id_ = run_id;
  }
  bool active() const { return writer_ > 0; }
  dds_entity_t writer() const { return writer_; }
  std::int64_t batch() const { return batch_; }
  std::int64_t sent() const { return sent_; }
  bool empty() const { return outputs_.empty(); }
  std::int64_t oldest_step() const { return outputs_.front().sample_step; }

  // Keeps one published output; true when a full batch is due.
  bool add(const OutputWire& out) {
    outputs_.push_back(out);
    return static_cast<std::int64_t>(outputs_.size()) >= batch_;
  }

  // What is kept, as one write that owns its samples (it may be parked).
  ParkedWrites::Write take() {
    auto samples = std::make_shared<const std::vector<OutputWire>>(std::move(outputs_));
    outputs_.clear();
    ++sent_;
    return [writer = writer_, run_id = run_id_, seq = ++seq_, samples] {
      RecordsWire records{};
      records.run_id = run_id;
      records.seq_no = seq;
      records.send_time_ns = wall_clock_ns();
      records.samples._maximum = records.samples._length = static_cast<uint32_t>(samples->size());
      records.samples._buffer = const_cast<OutputWire*>(samples->data());
      records.samples._release = false;
      return dds_write(writer, &records);
    };
  }

 private:
  dds_entity_t writer_ = 0;
  std::int64_t batch_ = 1;
  std::uint64_t run_id_ = 0, seq_ = 0;
  std::int64_t sent_ = 0;
  std::vector<OutputWire> outputs_;
};

}  // namespace qcar::dds
