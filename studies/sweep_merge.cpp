// --merge: a sweep assembled from its shards' directories.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

#include "common/errors.hpp"
#include "common/termination.hpp"
#include "common/text_file.hpp"
#include "results/output_dir.hpp"
#include "studies/sweep.hpp"
#include "studies/sweep_table.hpp"

namespace qcar {
namespace {

using namespace sweep_table;  // NOLINT: this file's vocabulary

// What must match for two directories to be shards of one sweep.
std::string plan_difference(const Plan& a, const Plan& b) {
  if (a.base_toml != b.base_toml) return "resolved scenario";
  if (a.data_files && b.data_files) {
    const std::string file = data_files_difference(*a.data_files, *b.data_files);
    if (!file.empty()) return "content of " + file;
  }
  const auto same_axis = [](const SweepAxis& x, const SweepAxis& y) { return x.keys == y.keys && x.tuples == y.tuples; };
  if (a.options.varies != b.options.varies ||
      !std::equal(a.options.axes.begin(), a.options.axes.end(), b.options.axes.begin(), b.options.axes.end(), same_axis))
    return "--vary";
  if (a.options.base_overrides != b.options.base_overrides) return "--set";
  if (a.options.shard.count != b.options.shard.count) return "shard count N";
  return "";
}


// Copies one file's bytes, so that a failure carries the system's reason
// (std::filesystem::copy reports a short sendfile, a full disk, as EIO).
void copy_file_bytes(const std::filesystem::path& from, const std::filesystem::path& to) {
  const auto fail = [&](const std::string& what, int error) {
    throw OutputError("--merge: cannot copy " + from.string() + " to " + to.string() + ": " + what + ": " +
                      std::strerror(error));
  };
  const int in = ::open(from.c_str(), O_RDONLY | O_CLOEXEC);
  if (in < 0) fail("open", errno);
  const int out = ::open(to.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (out < 0) {
    const int error = errno;
    ::close(in);
    fail("create", error);
  }
  char buffer[1 << 16];
  int error = 0;
  for (;;) {
    const ssize_t n = ::read(in, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error = n < 0 ? errno : 0;
      break;
    }
    for (ssize_t done = 0; done < n && error == 0;) {
      const ssize_t w = ::write(out, buffer + done, static_cast<std::size_t>(n - done));
      if (w < 0 && errno != EINTR) error = errno;
      if (w > 0) done += w;
    }
    if (error != 0) break;
  }
  ::close(in);
  if (::close(out) != 0 && error == 0) error = errno;
  if (error != 0) fail("write", error);
}

// Places a copy of the run directory FROM at TO: hard links on one file
// system, copied bytes across two. FROM is left as it is.
void place_run(const std::filesystem::path& from, const std::filesystem::path& to) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::create_directory(to, ec) || ec)
    throw OutputError("--merge: cannot create " + to.string() + ": " + (ec ? ec.message() : "exists already"));
  for (fs::recursive_directory_iterator it(from, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path target = to / fs::relative(it->path(), from);
    if (it->is_directory()) {
      fs::create_directory(target, ec);
      if (ec) throw OutputError("--merge: cannot create " + target.string() + ": " + ec.message());
    } else if (::link(it->path().c_str(), target.c_str()) != 0) {
      if (errno != EXDEV && errno != EPERM && errno != EMLINK)
        throw OutputError("--merge: cannot link " + it->path().string() + " to " + target.string() + ": " +
                          std::strerror(errno));
      copy_file_bytes(it->path(), target);
    }
  }
  if (ec) throw OutputError("--merge: cannot read " + from.string() + ": " + ec.message());
}

}  // namespace

SweepResult merge_sweeps(const std::vector<std::string>& shard_dirs, const std::string& out_dir) {
  if (shard_dirs.empty()) throw InputError("--merge needs the shard directories");
  std::vector<Plan> plans;
  for (const std::string& dir : shard_dirs) {
    if (!std::filesystem::is_directory(dir)) throw InputError("--merge " + dir + ": no such directory");
    plans.push_back(read_plan(dir, "--merge"));
  }
  for (std::size_t d = 0; d < shard_dirs.size(); ++d) {
    std::error_code ec;
    if (std::filesystem::equivalent(shard_dirs[d], out_dir, ec))
      throw InputError("--out " + out_dir + ": is one of the shard directories; merge into a new directory");
    const std::string differs = plan_difference(plans[0], plans[d]);
    if (!differs.empty())
      throw InputError("--merge " + shard_dirs[d] + ": a shard of another sweep than " + shard_dirs[0] + " (the " +
                       differs + " differs)");
  }
  const int count = plans[0].options.shard.count;
  std::vector<int> dir_of(static_cast<std::size_t>(count), -1);
  for (std::size_t d = 0; d < shard_dirs.size(); ++d) {
    const int k = plans[d].options.shard.index;
    if (dir_of[static_cast<std::size_t>(k)] >= 0)
      throw InputError("--merge: " + shard_dirs[static_cast<std::size_t>(dir_of[static_cast<std::size_t>(k)])] +
                       " and " + shard_dirs[d] + " are both shard " + shard_name(plans[d].options.shard));
    dir_of[static_cast<std::size_t>(k)] = static_cast<int>(d);
  }
  std::string missing;
  int missing_count = 0;
  for (int k = 0; k < count; ++k)
    if (dir_of[static_cast<std::size_t>(k)] < 0) {
      missing += (missing.empty() ? "" : ", ") + shard_name({k, count});
      ++missing_count;
    }
  if (!missing.empty())
    throw InputError("--merge: " + std::to_string(missing_count) + " of " + std::to_string(count) +
                     " shard(s) missing: " + missing + " (none of the given directories holds " +
                     (missing_count == 1 ? "it" : "them") + ")");

  // No shard may still be running while its runs move: take each one's lock.
  std::vector<std::unique_ptr<OutputDirectory>> shard_locks;
  for (const std::string& dir : shard_dirs) shard_locks.push_back(std::make_unique<OutputDirectory>(dir, "--merge"));

  SweepOptions options = plans[0].options;
  options.shard = {};
  options.out_dir = out_dir;
  const CrossProduct points(options.axes);
  std::vector<std::string> rows(points.size());
  for (std::size_t d = 0; d < shard_dirs.size(); ++d) {
    const SweepShard& shard = plans[d].options.shard;
    const std::vector<std::size_t> mine = runs_of(shard, points.size());
    const std::vector<std::string> written = read_rows(shard_dirs[d], plans[d].options, points, mine, "--merge");
    std::size_t not_done = 0;
    for (std::size_t m = 0; m < mine.size(); ++m) {
      if (row_outcome(written[m]) == Outcome::kNotDone) ++not_done;
      rows[mine[m]] = written[m];
    }
    if (not_done > 0)
      throw Error("--merge: shard " + shard_name(shard) + " (" + shard_dirs[d] + ") is not complete: " +
                  std::to_string(not_done) + " of its " + std::to_string(mine.size()) +
                  " run(s) pending, interrupted or missing; complete it with  qcar sweep --resume " + shard_dirs[d] +
                  "  and merge again");
  }

  // A run that has its results in a row must have its files: a shard merged
  // before gave them to that merge's output.
  const auto shard_of = [&](std::size_t i) -> const std::string& {
    return shard_dirs[static_cast<std::size_t>(dir_of[i % static_cast<std::size_t>(count)])];
  };
  std::string lost;
  std::size_t lost_count = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Outcome o = row_outcome(rows[i]);
    if ((o == Outcome::kOk || o == Outcome::kDiverged) &&
        !std::filesystem::is_directory(std::filesystem::path(shard_of(i)) / run_dir_name(i)) && lost_count++ < 4)
      lost += (lost.empty() ? "" : ", ") + shard_of(i) + "/" + run_dir_name(i);
  }
  if (lost_count > 0)
    throw Error("--merge: " + std::to_string(lost_count) + " run(s) with results have no directory: " + lost +
                (lost_count > 4 ? ", ..." : "") +
                " (merged before? a merge moves the shards' runs into its --out, which is then the sweep)");

  const OutputDirectory directory(out_dir);
  std::error_code ec;
  std::filesystem::create_directories(out_dir + "/runs", ec);
  if (ec) throw OutputError("--out " + out_dir + ": cannot create runs/: " + ec.message());
  for (std::size_t i = 0; i < points.size(); ++i)
    if (std::filesystem::exists(out_dir + "/" + run_dir_name(i)))
      throw InputError("--out " + out_dir + ": " + run_dir_name(i) +
                       " exists already (an earlier merge?); merge into a new directory");
  // Every run is placed in OUT before any leaves a shard: a merge that fails
  // (a full disk) removes what it placed and leaves the shards whole.
  std::vector<std::size_t> placed;
  try {
    for (std::size_t i = 0; i < points.size(); ++i) {
      const std::filesystem::path from = std::filesystem::path(shard_of(i)) / run_dir_name(i);
      if (!std::filesystem::is_directory(from)) continue;  // invalid runs have none
      if (terminating_signal() != 0) throw Interrupted(terminating_signal());
      placed.push_back(i);
      place_run(from, std::filesystem::path(out_dir) / run_dir_name(i));
    }
    write_file_atomically(
        out_dir, kPlanFile,
        plan_json(options, plans[0].base_toml, plans[0].data_files.value_or(std::vector<SweepDataFile>{})));
    write_file_atomically(out_dir, "sweep.csv", sweep_csv(options, points, rows));
  } catch (...) {
    for (std::size_t i : placed) std::filesystem::remove_all(std::filesystem::path(out_dir) / run_dir_name(i), ec);
    std::filesystem::remove(std::filesystem::path(out_dir) / kPlanFile, ec);
    throw;
  }
  // OUT is the sweep now; the shards give up their copies.
  for (std::size_t i : placed) {
    const std::filesystem::path from = std::filesystem::path(shard_of(i)) / run_dir_name(i);
    std::filesystem::remove_all(from, ec);
    if (ec)
      std::fprintf(stderr, "qcar: warning: --merge: %s stays in its shard as well: %s\n", from.c_str(),
                   ec.message().c_str());
  }
  SweepResult result;
  for (const std::string& row : rows) tally(result, row_outcome(row));
  return result;
}

}  // namespace qcar
