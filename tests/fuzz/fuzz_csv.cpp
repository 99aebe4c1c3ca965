// libFuzzer target: the numeric CSV reader behind road profiles and delay
// traces, with one and two columns, through an in-memory file.
#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/csv.hpp"
#include "common/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const int fd = memfd_create("fuzz.csv", 0);
  if (fd < 0 || ftruncate(fd, 0) != 0 || pwrite(fd, data, size, 0) != static_cast<ssize_t>(size)) __builtin_trap();
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  for (std::size_t columns : {1u, 2u}) {
    try {
      const qcar::NumericTable t = qcar::read_numeric_csv(path, columns);
      // What it accepts is complete and finite.
      if (t.columns.size() != columns) __builtin_trap();
      for (const auto& column : t.columns) {
        if (column.size() != t.rows()) __builtin_trap();
        for (double v : column)
          if (!std::isfinite(v)) __builtin_trap();
      }
    } catch (const qcar::InputError&) {
    }
  }
  return 0;
}
