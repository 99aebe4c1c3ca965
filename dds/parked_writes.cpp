#include "dds/parked_writes.hpp"

#include "dds/entities.hpp"

namespace qcar::dds {

void ParkedWrites::write_or_park(Write write) {
  const dds_return_t rc = queue_.empty() ? write() : DDS_RETCODE_TIMEOUT;
  if (rc == DDS_RETCODE_TIMEOUT) {
    queue_.push_back(std::move(write));
    ++parked_;
  } else {
    check(rc, "dds_write");
  }
}

bool ParkedWrites::retry() {
  while (!queue_.empty()) {
    const dds_return_t rc = queue_.front()();
    if (rc == DDS_RETCODE_TIMEOUT) return false;
    check(rc, "dds_write");
    queue_.pop_front();
  }
  return true;
}

}  // namespace qcar::dds
