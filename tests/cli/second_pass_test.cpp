// Issue #17 (the second hostile pass): the defects of the command line,
// sweeps, merges and files. Real programs, real files; every command is
// bounded by a timeout.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "command_helpers.hpp"
#include "common/child_processes.hpp"

// AddressSanitizer reserves terabytes of address space: no `ulimit -v` there.
#if defined(__SANITIZE_ADDRESS__)
#define QCAR_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define QCAR_UNDER_ASAN 1
#endif
#endif

namespace {

namespace fs = std::filesystem;
using Result = qcar::testing::CommandResult;
using qcar::testing::read_file;

const std::string kBin = QCAR_BIN_DIR;
const std::string kPaper = std::string(QCAR_SOURCE_DIR) + "/scenarios/paper.toml";

Result sh(const std::string& command, int timeout_s = 60) { return qcar::testing::run_command(command, timeout_s); }
Result qcar(const std::string& args, int timeout_s = 60) { return qcar::testing::run_qcar(args, timeout_s); }
std::string fresh_dir(const std::string& name) { return qcar::testing::fresh_dir_named("qcar_cli2_" + name); }
using qcar::testing::output_has;

void write(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }


// ---- 2. A sweep's cross product is bounded -----------------------------------

TEST(SweepPlan, ACrossProductBeyondAMillionRunsIsRefusedAtOnceNamingIt) {
  const std::string d = fresh_dir("huge_plan");
  // Bounded memory: the old planner grew past 20 GB on this plan.
#ifdef QCAR_UNDER_ASAN
  const std::string memory_limit = "";
#else
  const std::string memory_limit = "ulimit -v 2000000; ";
#endif
  const Result r = sh("bash -c '" + memory_limit + kBin + "/qcar sweep " + kPaper +
                          " --vary road.height=0:0.999:0.001 --vary road.length=1:1000:1 --vary vehicle.speed=1:100:1"
                          " --shard 0/1000000 --out " + d + "/out'",
                      60);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(output_has(r, "1000 x 1000 x 100 = 1e+08 runs")) << r.output;
  EXPECT_TRUE(output_has(r, "at most 1000000")) << r.output;
  EXPECT_LT(r.seconds, 20.0);
  EXPECT_FALSE(fs::exists(d + "/out/sweep.json")) << "refused before anything is written";
}

TEST(SweepPlan, ASignalStopsPlanningAtOnce) {
  const std::string d = fresh_dir("plan_signal");
  qcar::ChildProcesses children;
  const std::string log = d + "/log";
  // A million values on one axis: allowed, and seconds of planning.
  children.spawn("qcar", kBin + "/qcar", {"sweep", kPaper, "--vary", "run.seed=0:999999:1", "--out", d + "/out"},
                 log);
  const pid_t pid = children.pid("qcar");
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  const auto start = std::chrono::steady_clock::now();
  int status = 0;
  for (int i = 0; i < 200 && ::waitpid(pid, &status, WNOHANG) == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(WIFEXITED(status)) << read_file(log);
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGTERM) << read_file(log);
  EXPECT_LT(waited, 1.0 * qcar::testing::time_scale()) << read_file(log);
}

// ---- 3. A merge that fails never splits the data -----------------------------

const std::string kTwoShardSweep = " --vary vehicle.speed=10,15,20,25 --set run.duration=0.5";

class MergeDisk : public ::testing::Test {
 protected:
  void SetUp() override {
    mount_point_ = fresh_dir(std::string("disk_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    if (geteuid() != 0 || ::mount("tmpfs", mount_point_.c_str(), "tmpfs", 0, "size=1400k") != 0)
      GTEST_SKIP() << "needs root to mount a tmpfs";
    mounted_ = true;
  }
  void TearDown() override {
    if (mounted_) ::umount2(mount_point_.c_str(), MNT_DETACH);
  }
  std::string mount_point_;
  bool mounted_ = false;
};

TEST_F(MergeDisk, AMergeThatFillsTheDiskLeavesTheShardsWholeAndARetrySucceeds) {
  const std::string d = fresh_dir("merge_full");
  // 4 runs of about 0.6 MB each: two fit on the disk, four do not.
  for (int k = 0; k < 2; ++k)
    ASSERT_EQ(qcar("sweep " + kPaper + " --vary vehicle.speed=10,15,20,25 --shard " + std::to_string(k) +
                   "/2 --out " + d + "/s" + std::to_string(k))
                  .exit_code,
              0);
  const std::string shards = " " + d + "/s0 " + d + "/s1";
  const Result full = qcar("sweep --merge" + shards + " --out " + mount_point_ + "/merged");
  EXPECT_EQ(full.exit_code, 1) << full.output;
  EXPECT_TRUE(output_has(full, "No space left on device")) << full.output;
  EXPECT_FALSE(fs::exists(mount_point_ + "/merged/sweep.csv"));
  for (const char* run : {"s0/runs/0000", "s1/runs/0001", "s0/runs/0002", "s1/runs/0003"})
    EXPECT_TRUE(fs::exists(d + "/" + run + "/timeseries.csv")) << run << " left its shard";
  for (const char* run : {"0000", "0001", "0002", "0003"})
    EXPECT_FALSE(fs::exists(mount_point_ + "/merged/runs/" + run)) << run << ": a partial copy stays behind";
  // The same merge into a directory with room: every run, and exit 0.
  const Result retry = qcar("sweep --merge" + shards + " --out " + d + "/merged");
  ASSERT_EQ(retry.exit_code, 0) << retry.output;
  for (const char* run : {"0000", "0001", "0002", "0003"})
    EXPECT_GT(read_file(d + "/merged/runs/" + run + "/timeseries.csv").size(), 1000u) << run;
}

TEST_F(MergeDisk, AReportIntoAReadOnlyFolderNamesTheLogItCannotCreate) {
  const std::string run = mount_point_ + "/run";
  ASSERT_EQ(qcar("simulate " + kPaper + " --set run.duration=0.05 --out " + run).exit_code, 0);
  ASSERT_EQ(::mount("tmpfs", mount_point_.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, "size=1400k"), 0);
  const Result r = qcar("report " + run);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(output_has(r, run + "/report.log: cannot create the report's log: Read-only file system")) << r.output;
  EXPECT_FALSE(output_has(r, "cannot start qcar report")) << r.output;
}

// ---- 4. A byte-order mark is not a header -------------------------------------

TEST(ByteOrderMark, ARoadCsvWithOneGivesTheRunOfTheFileWithout) {
  const std::string d = fresh_dir("bom");
  write(d + "/plain.csv", "5,0.02\n10,0.05\n20,0\n");
  write(d + "/bom.csv", "\xEF\xBB\xBF" "5,0.02\n10,0.05\n20,0\n");
  write(d + "/trace.csv", "0.001\n0.003\n0.004\n");
  write(d + "/trace_bom.csv", "\xEF\xBB\xBF" "0.001\n0.003\n0.004\n");
  for (const char* name : {"plain", "bom"}) {
    const std::string suffix = std::string(name) == "bom" ? "_bom" : "";
    write(d + "/" + name + ".toml", "[run]\nduration = 1.0\n[road]\ntype = \"csv\"\nfile = \"" + std::string(name) +
                                        ".csv\"\n[network.sensor]\ntrace = \"trace" + suffix + ".csv\"\n");
    ASSERT_EQ(qcar("simulate " + d + "/" + name + ".toml --out " + d + "/out_" + name).exit_code, 0);
  }
  EXPECT_TRUE(read_file(d + "/out_plain/timeseries.csv") == read_file(d + "/out_bom/timeseries.csv"));
  const auto a = nlohmann::json::parse(read_file(d + "/out_plain/summary.json"));
  const auto b = nlohmann::json::parse(read_file(d + "/out_bom/summary.json"));
  EXPECT_EQ(a["delay"]["network"]["sensor"]["applied"], b["delay"]["network"]["sensor"]["applied"]);
}

// ---- 5. qcar paper interrupted while drawing --------------------------------

using qcar::testing::eventually;

// Starts qcar paper as the leader of its own process group (setsid), and
// signals it (or its whole group) once the report script has drawn a figure.
void interrupt_paper_while_drawing(const std::string& name, bool whole_group) {
  const std::string d = fresh_dir(name);
  qcar::ChildProcesses children;
  children.spawn("paper", "/usr/bin/setsid", {kBin + "/qcar", "paper", "--out", d + "/out"}, d + "/log");
  const pid_t pid = children.pid("paper");
  const auto drawing = [&] {
    return read_file(d + "/out/summary.md").find("Being drawn") != std::string::npos &&
           fs::exists(d + "/out/fig2_road.png");
  };
  ASSERT_TRUE(eventually(drawing, 60)) << read_file(d + "/log");
  ASSERT_EQ(::kill(whole_group ? -pid : pid, SIGTERM), 0);
  ASSERT_TRUE(children.wait_for_exit(10)) << "qcar paper went on after SIGTERM";
  EXPECT_EQ(children.exit_code("paper"), 128 + SIGTERM) << read_file(d + "/log");
  const std::string md = read_file(d + "/out/summary.md");
  EXPECT_NE(md.find("**INTERRUPTED by SIGTERM while drawing the figures.**"), std::string::npos) << md;
  EXPECT_NE(md.find("**Missing: "), std::string::npos) << md;
  EXPECT_EQ(md.find("Being drawn"), std::string::npos) << md;
  EXPECT_NE(read_file(d + "/log").find("interrupted by SIGTERM while drawing"), std::string::npos)
      << read_file(d + "/log");
}

TEST(PaperInterrupted, ASignalToQcarAloneStopsTheDrawingAndSaysSo) {
  interrupt_paper_while_drawing("paper_term", false);
}

TEST(PaperInterrupted, ASignalToTheProcessGroupIsAnInterruptionNotAScriptFailure) {
  interrupt_paper_while_drawing("paper_term_group", true);
}

// ---- 7. A torn or edited sweep.csv is refused --------------------------------

class TornSweep : public ::testing::Test {
 public:
  void SetUp() override {
    d_ = fresh_dir(std::string("torn_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    for (int k = 0; k < 2; ++k)
      ASSERT_EQ(qcar("sweep " + kPaper + kTwoShardSweep + " --shard " + std::to_string(k) + "/2 --out " + d_ +
                     "/s" + std::to_string(k))
                    .exit_code,
                0);
    csv_ = d_ + "/s1/sweep.csv";
    text_ = read_file(csv_);
  }
  std::string d_, csv_, text_;
};

TEST_F(TornSweep, ATruncatedRowIsRefusedByMergeResumeAndReport) {
  write(csv_, text_.substr(0, text_.size() - 30));
  const Result merge = qcar("sweep --merge " + d_ + "/s0 " + d_ + "/s1 --out " + d_ + "/merged");
  EXPECT_EQ(merge.exit_code, 2) << merge.output;
  EXPECT_TRUE(output_has(merge, "sweep.csv:3: has")) << merge.output;
  EXPECT_FALSE(fs::exists(d_ + "/merged/sweep.csv"));
  const Result resume = qcar("sweep --resume " + d_ + "/s1");
  EXPECT_EQ(resume.exit_code, 2) << resume.output;
  EXPECT_TRUE(output_has(resume, "sweep.csv:3:")) << resume.output;
  const Result report = qcar("report " + d_ + "/s1");
  EXPECT_EQ(report.exit_code, 2) << report.output;
  EXPECT_TRUE(output_has(report, "sweep.csv")) << report.output;
  EXPECT_TRUE(output_has(report, "cut short")) << report.output;
}

// Shard 1's sweep.csv with `from` replaced by `to`: merge and report refuse
// it with exit 2, each naming what it found; so does --resume.
void expect_edit_refused(const TornSweep& t, const std::string& from, const std::string& to,
                         const std::string& merge_says, const std::string& report_says) {
  std::string edited = t.text_;
  edited.replace(edited.find(from), from.size(), to);
  write(t.csv_, edited);
  const Result merge = qcar("sweep --merge " + t.d_ + "/s0 " + t.d_ + "/s1 --out " + t.d_ + "/merged_" + to);
  EXPECT_EQ(merge.exit_code, 2) << merge.output;
  EXPECT_TRUE(output_has(merge, merge_says)) << merge.output;
  const Result resume = qcar("sweep --resume " + t.d_ + "/s1");
  EXPECT_EQ(resume.exit_code, 2) << resume.output;
  const Result report = qcar("report " + t.d_ + "/s1");
  EXPECT_EQ(report.exit_code, 2) << report.output;
  EXPECT_TRUE(output_has(report, report_says)) << report.output;
}

TEST_F(TornSweep, AWrongHeaderOrAnEditedRunDirIsRefused) {
  expect_edit_refused(*this, "rms_body_acc", "rms_body_acx", "sweep.csv:1: the header is not this sweep's",
                      "sweep.csv:1:");
  expect_edit_refused(*this, "runs/0003", "runs/0001", "run_dir is 'runs/0001', expected runs/0003",
                      "run_dir 'runs/0001'");
}

// ---- 10. Smaller ---------------------------------------------------------------

TEST(Smaller, OutAtADanglingSymlinkIsBadInputForSimulateAndMerge) {
  const std::string d = fresh_dir("dangling");
  fs::create_symlink(d + "/nowhere", d + "/link");
  const Result sim = qcar("simulate " + kPaper + " --set run.duration=0.01 --out " + d + "/link");
  EXPECT_EQ(sim.exit_code, 2) << sim.output;
  EXPECT_TRUE(output_has(sim, "--out " + d + "/link: is a symbolic link to " + d + "/nowhere, which does not exist"))
      << sim.output;
  for (int k = 0; k < 2; ++k)
    ASSERT_EQ(qcar("sweep " + kPaper + kTwoShardSweep + " --shard " + std::to_string(k) + "/2 --out " + d + "/s" +
                   std::to_string(k))
                  .exit_code,
              0);
  const Result merge = qcar("sweep --merge " + d + "/s0 " + d + "/s1 --out " + d + "/link");
  EXPECT_EQ(merge.exit_code, 2) << merge.output;
  EXPECT_TRUE(output_has(merge, "is a symbolic link")) << merge.output;
}

TEST(Smaller, MergeMessagesNameTheOptionThatWasWrong) {
  const std::string d = fresh_dir("merge_messages");
  const Result none = qcar("sweep --merge --out " + d + "/x");
  EXPECT_EQ(none.exit_code, 2) << none.output;
  EXPECT_FALSE(output_has(none, "needs --out OUT")) << none.output;
  EXPECT_TRUE(output_has(none, "'--out' is an option, not a shard directory")) << none.output;
  for (int k = 0; k < 2; ++k)
    ASSERT_EQ(qcar("sweep " + kPaper + kTwoShardSweep + " --shard " + std::to_string(k) + "/2 --out " + d + "/s" +
                   std::to_string(k))
                  .exit_code,
              0);
  // A shard held (as a --resume of it holds it): the merge names it as --merge, not --out.
  qcar::ChildProcesses holder;
  holder.spawn("flock", "/usr/bin/flock", {d + "/s1/.qcar-lock", "sleep", "5"}, d + "/flock.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const Result held = qcar("sweep --merge " + d + "/s0 " + d + "/s1 --out " + d + "/merged");
  EXPECT_EQ(held.exit_code, 2) << held.output;
  EXPECT_TRUE(output_has(held, "--merge " + d + "/s1 is in use by another run")) << held.output;
  EXPECT_FALSE(output_has(held, "error: --out")) << held.output;
  holder.kill_all(SIGTERM);
}

TEST(Smaller, KeysWithAHoleInTheirRangeSayItInTheDocsAndTheErrors) {
  const std::string docs = read_file(std::string(QCAR_SOURCE_DIR) + "/docs/scenario-keys.md");
  EXPECT_TRUE(docs.find("| -1 (derived) or 1..64 |") != std::string::npos);
  EXPECT_TRUE(docs.find("| -1 (the modelled delay D), or 0 to 10 s (whole steps) |") != std::string::npos);
  const Result batch = qcar("simulate " + kPaper + " --set run.record_batch=0 --out /tmp/qcar_cli2_never");
  EXPECT_EQ(batch.exit_code, 2);
  EXPECT_TRUE(output_has(batch, "must be -1 (derived) or 1..64 steps")) << batch.output;
  const Result preview = qcar("simulate " + kPaper +
                              " --set controller.road=preview --set controller.preview=-0.5 --out /tmp/qcar_cli2_never");
  EXPECT_EQ(preview.exit_code, 2);
  EXPECT_TRUE(output_has(preview, "must be -1 (the modelled delay D), or 0 to 10 s (whole steps)")) << preview.output;
}

}  // namespace
