// Records in batches (docs/protocol.md, "Records in batches"): a producer
// keeps each output it publishes for the orchestrator and sends up to
// run.record_batch of them in one records sample on its role's records
// topic, instead of the orchestrator reading its output topic.
#pragma once

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "dds/entities.hpp"
#include "dds/parked_writes.hpp"
#include "dds/wire.hpp"

namespace qcar::dds {

// The hold rule: whether the outputs buffered from step `oldest_buffered`
// on must leave now. The orchestrator grants in halves of the lookahead L,
// so with grants through `granted_through` it waits at most for the rows
// through granted_through - ceil(L/2), or for the run's last step.
bool records_due(std::int64_t oldest_buffered, std::int64_t granted_through, std::int64_t lookahead_steps,
                 std::int64_t last_step);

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
