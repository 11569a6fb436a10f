// Fault tests of socnavd against the real daemon and real workers: a data folder that runs out of space,
// files that disappear under it, work-folder retention, job-log rotation and a resumed attempt's wall time.
// Each asserts what a user would notice: nothing acknowledged is lost, nothing false is stored, the daemon
// says what is wrong, and the job ends (or goes on) visibly.
#include <fcntl.h>
#include <sys/mount.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "tests/daemon_harness.h"

namespace socnav::test {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

std::string Submit(Daemon& d, const Json& spec) {
  auto r = d.Post("/v1/experiments", spec.dump());
  if (!r) ADD_FAILURE() << "no answer to submit";
  if (!r) return "";
  EXPECT_EQ(r->status, 201) << r->body;
  return Json::parse(r->body).value("id", "");
}

Json Job(Daemon& d, const std::string& id) { return d.GetJson("/v1/jobs/" + id); }

std::optional<Json> Artifact(const Json& job, const std::string& name) {
  for (const auto& a : job["artifacts"]) {
    if (a["name"] == name) return a;
  }
  return std::nullopt;
}

// All stored points of every series as (series, step, value, wall_time) (raw while a series has <= 5000).
std::set<std::tuple<std::string, double, double, double>> AllPoints(Daemon& d, const std::string& exp) {
  std::set<std::tuple<std::string, double, double, double>> out;
  const Json c = d.GetJson("/v1/experiments/" + exp + "/curves?points=5000");
  for (const auto& s : c["series"]) {
    for (const auto& p : s["points"]) {
      out.insert({s["name"].get<std::string>(), p[0].get<double>(), p[1].get<double>(), p[2].get<double>()});
    }
  }
  return out;
}

// The attempt secret of a running local worker, read from its environment (as the worker itself has it).
std::string WorkerSecret(pid_t pid) {
  const std::string env = ReadFile("/proc/" + std::to_string(pid) + "/environ");
  const size_t at = env.find("SOCNAV_LEASE=");
  if (at == std::string::npos) return "";
  return env.substr(at + 13, env.find('\0', at) - at - 13);
}

// A tmpfs mounted for the test's life (lazily unmounted at the end, so a daemon still holding files in it
// cannot keep it busy).
class Tmpfs {
 public:
  Tmpfs(const std::string& dir, int mib) : dir_(dir) {
    fs::create_directories(dir);
    const std::string opts = "size=" + std::to_string(mib) + "m";
    if (mount("tmpfs", dir.c_str(), "tmpfs", 0, opts.c_str()) == 0) {
      mounted_ = true;
    } else {
      error_ = std::strerror(errno);
    }
  }
  ~Tmpfs() {
    if (mounted_) umount2(dir_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }
  const std::string& error() const { return error_; }

 private:
  std::string dir_;
  bool mounted_ = false;
  std::string error_;
};

// Fills the file system of `path` with a file down to its last byte (writes of 256 KiB, then 4 KiB, then one
// byte, each until one fails); returns the bytes written.
int64_t FillDisk(const std::string& path) {
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return 0;
  const std::string chunk(256 << 10, 'x');
  int64_t total = 0;
  for (const size_t size : {chunk.size(), size_t{4096}, size_t{1}}) {
    for (ssize_t n; (n = write(fd, chunk.data(), size)) > 0;) total += n;
  }
  close(fd);
  return total;
}

// Free bytes on the file system of `path`, as an unprivileged writer sees them.
int64_t FreeBytes(const std::string& path) {
  struct statvfs st {};
  if (statvfs(path.c_str(), &st) != 0) return -1;
  return static_cast<int64_t>(st.f_bavail) * static_cast<int64_t>(st.f_frsize);
}

// The daemon's log lines since `from` bytes, each with its digits removed (so that repeats of one message
// with other numbers count as one message).
std::map<std::string, int> MessageCounts(const std::string& log_path, size_t from) {
  std::map<std::string, int> counts;
  const std::string log = ReadFile(log_path);
  std::istringstream in(log.size() > from ? log.substr(from) : "");
  static const std::regex digits("[0-9]+");
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) ++counts[std::regex_replace(line, digits, "N")];
  }
  return counts;
}

TEST(ServerFaults, DiskFullIsReportedNothingStoredIsLostAndTheJobFinishesOnceSpaceIsFreed) {
  Daemon d({"--min-free-disk", "8", "--retry-backoff", "0.5", "--lease-timeout", "10", "--work-retention", "-1"},
           "diskfull");
  Tmpfs disk(d.data_dir() + "/data", 64);
  if (!disk.mounted()) {
    GTEST_SKIP() << "cannot mount a tmpfs for the data folder (" << disk.error()
                 << "): the disk-full test needs root (CAP_SYS_ADMIN)";
  }
  d.Start();
  ASSERT_EQ(d.Get("/healthz")->status, 200) << d.Get("/healthz")->body;
  // A small network (fast on a loaded machine) with enough steps to be running when the disk fills.
  const std::string exp = Submit(d, TinyExperiment("disk-full", 60000, false, 1000));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] {
    j = Job(d, job);
    return j["state"] == "running" && Artifact(j, "checkpoint") && AllPoints(d, exp).size() >= 3;
  }, 180s)) << j.dump(2) << d.LogTail();
  const auto stored_before = AllPoints(d, exp);
  const Json checkpoint_before = *Artifact(j, "checkpoint");

  // The rest of the disk goes to a file of ours; the job's next writes find it full.
  const std::string log_path = d.data_dir() + "/daemon.log";
  const size_t log_from = fs::file_size(log_path);
  const std::string filler = d.data_dir() + "/data/filler";
  ASSERT_GT(FillDisk(filler), 0);
  ASSERT_EQ(FreeBytes(filler), 0) << "the filler left space on the data folder";
  const auto full_at = std::chrono::steady_clock::now();

  // /healthz says degraded and names the problem.
  Json health;
  ASSERT_TRUE(WaitFor([&] {
    auto r = d.Get("/healthz");
    if (!r) return false;
    health = Json::parse(r->body);
    return r->status == 503;
  }, 20s)) << health.dump();
  EXPECT_EQ(health["status"], "degraded") << health.dump();
  ASSERT_FALSE(health["problems"].empty()) << health.dump();
  const std::string problems = health["problems"].dump();
  EXPECT_TRUE(problems.find("disk") != std::string::npos || problems.find("storage fault") != std::string::npos)
      << problems;

  // For 25 s of full disk: whenever the job reads "running", its worker is alive (a worker that ended is seen
  // within a few seconds); the API keeps answering.
  std::set<std::string> states;
  double dead_running_s = 0, worst_dead_running_s = 0;
  const auto window_end = std::chrono::steady_clock::now() + 25s;
  while (std::chrono::steady_clock::now() < window_end) {
    auto r = d.Get("/v1/jobs/" + job);
    ASSERT_TRUE(r) << "the daemon stopped answering on a full disk: " << d.LogTail();
    ASSERT_EQ(r->status, 200) << r->body;
    j = Json::parse(r->body);
    states.insert(j["state"].get<std::string>());
    const bool orphan = j["state"] == "running" &&
                        (!j["worker_pid"].is_number() || !Alive(j["worker_pid"].get<pid_t>()));
    dead_running_s = orphan ? dead_running_s + 0.5 : 0;
    worst_dead_running_s = std::max(worst_dead_running_s, dead_running_s);
    std::this_thread::sleep_for(500ms);
  }
  EXPECT_LE(worst_dead_running_s, 5.0) << "the job read \"running\" with no live worker for " << worst_dead_running_s
                                       << " s; " << j.dump(2);
  EXPECT_NE(j["state"], "succeeded") << "a job cannot have finished on a full disk: " << j.dump(2);

  // The daemon's log: no message more than once per 10 s.
  const double full_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - full_at).count();
  for (const auto& [message, n] : MessageCounts(log_path, log_from)) {
    EXPECT_LE(n, static_cast<int>(full_s / 10) + 2) << "logged " << n << " times in " << full_s << " s: " << message;
  }

  // Nothing stored before the disk filled is lost; the checkpoint is still served whole.
  for (const auto& p : stored_before) {
    EXPECT_TRUE(AllPoints(d, exp).count(p)) << "lost metric " << std::get<0>(p) << " at step " << std::get<1>(p);
  }
  const Json checkpoint_now = *Artifact(Job(d, job), "checkpoint");
  auto ck = d.Get("/v1/jobs/" + job + "/artifacts/checkpoint");
  ASSERT_TRUE(ck);
  EXPECT_EQ(ck->status, 200);
  EXPECT_EQ(static_cast<int64_t>(ck->body.size()), checkpoint_now["bytes"].get<int64_t>());

  // Space is freed: the job resumes (or goes on) and finishes; /healthz turns ok again.
  fs::remove(filler);
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << "\nstates seen on the full disk:" << Json(states).dump()
                                         << "\n" << d.LogTail() << d.Get("/v1/jobs/" + job + "/log")->body;
  const auto stored_after = AllPoints(d, exp);
  for (const auto& p : stored_before) {
    EXPECT_TRUE(stored_after.count(p)) << "lost metric " << std::get<0>(p) << " at step " << std::get<1>(p);
  }
  EXPECT_TRUE(WaitFor([&] { return d.Get("/healthz")->status == 200; }, 90s)) << d.Get("/healthz")->body;
  (void)checkpoint_before;
}

// An input the worker cannot fetch for a reason of its own side (here its input folder cannot be made) ends
// only that attempt: the job is retried, not failed, and succeeds once the fault is gone.
TEST(ServerFaults, AnInputTheWorkerCannotFetchEndsOnlyThatAttemptAndTheJobIsRetried) {
  Daemon d({"--retry-backoff", "1", "--max-failures", "10"}, "fetchfault");
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("fetch-fault", 300, true));
  const Json submitted = d.GetJson("/v1/experiments/" + exp);
  std::string eval_job;
  for (const Json& j : submitted["jobs"]) {
    if (j["kind"] == "eval") eval_job = j["id"];
  }
  ASSERT_FALSE(eval_job.empty()) << submitted.dump(2);
  // A file where the worker's input folder goes: the download of the policy cannot be written.
  const std::string work = d.data_dir() + "/data/work/" + eval_job;
  fs::create_directories(work);
  { std::ofstream(work + "/inputs") << "not a folder"; }
  Json j;
  ASSERT_TRUE(WaitFor([&] {
    j = Job(d, eval_job);
    return j["failures"].get<int>() >= 1 || j["state"] == "failed" || j["state"] == "succeeded";
  }, 180s)) << j.dump(2) << d.LogTail();
  EXPECT_NE(j["state"], "succeeded") << "the job ran without its input";
  EXPECT_NE(j["state"], "failed") << "a fault on the worker's side failed the job for good: " << j.dump(2);
  const std::string log = d.Get("/v1/jobs/" + eval_job + "/log")->body;
  EXPECT_NE(log.find("cannot fetch input"), std::string::npos) << log;
  EXPECT_NE(log.find("cannot write"), std::string::npos) << "the worker blamed the daemon for its own disk: " << log;
  fs::remove(work + "/inputs");
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  j = Job(d, eval_job);
  EXPECT_GE(j["attempts"].get<int>(), 2) << j.dump(2);
  // The evaluation's episodes are in the results, once.
  const Json results = d.GetJson("/v1/experiments/" + exp + "/results");
  ASSERT_EQ(results["rows"].size(), 1u) << results.dump(2);
  EXPECT_EQ(results["rows"][0]["episodes"], 3) << results.dump(2);
}

// Runs a tiny training to its end and returns its job's id, "" (with a failure recorded) when it did not succeed.
std::string SucceededTraining(Daemon& d, const std::string& name) {
  const std::string exp = Submit(d, TinyExperiment(name, 300, false));
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  EXPECT_EQ(done["status"], "succeeded") << done.dump(2);
  return done["status"] == "succeeded" ? done["jobs"][0]["id"].get<std::string>() : "";
}

TEST(ServerFaults, WorkFoldersAreDeletedAfterTheRetentionAndKeptWhenItIsNegative) {
  for (const double retention : {2.0, -1.0}) {
    Daemon d({"--work-retention", retention > 0 ? "2" : "-1"}, "retention");
    d.Start();
    const std::string job = SucceededTraining(d, "retention");
    ASSERT_FALSE(job.empty());
    const std::string work = d.data_dir() + "/data/work/" + job;
    if (retention > 0) {
      // Deleted within a few seconds of the retention (the sweep runs at least once a retention period).
      EXPECT_TRUE(WaitFor([&] { return !fs::exists(work); }, 15s)) << work << " still there";
      // What the user needs is among the artifacts, not in the work folder.
      EXPECT_EQ(d.Get("/v1/jobs/" + job + "/artifacts/policy.json")->status, 200);
    } else {
      std::this_thread::sleep_for(5s);
      EXPECT_TRUE(fs::exists(work)) << work << " was deleted with --work-retention -1";
    }
  }
}

TEST(ServerFaults, SucceededTrainingsCheckpointsAreDeletedAfterTheRetentionAndKeptWhenItIsNegative) {
  for (const double retention : {1.0, -1.0}) {
    Daemon d({"--checkpoint-retention", retention > 0 ? "1" : "-1"}, "checkpoints");
    d.Start();
    const std::string job = SucceededTraining(d, "checkpoints");
    ASSERT_FALSE(job.empty());
    const std::string file = d.data_dir() + "/data/artifacts/" + job + "/checkpoint";
    auto has_checkpoint = [&] { return Artifact(Job(d, job), "checkpoint").has_value(); };
    if (retention > 0) {
      EXPECT_TRUE(WaitFor([&] { return !has_checkpoint() && !fs::exists(file); }, 15s))
          << file << " still there: " << d.GetJson("/v1/jobs/" + job).dump();
      EXPECT_EQ(d.Get("/v1/jobs/" + job + "/artifacts/checkpoint")->status, 404);
      // The policy and the results stay; the job's log says where the checkpoint went.
      EXPECT_EQ(d.Get("/v1/jobs/" + job + "/artifacts/policy.json")->status, 200);
      EXPECT_EQ(d.GetJson("/v1/jobs/" + job)["state"], "succeeded");
      EXPECT_NE(d.Get("/v1/jobs/" + job + "/log")->body.find("checkpoint deleted"), std::string::npos);
    } else {
      std::this_thread::sleep_for(5s);
      EXPECT_TRUE(has_checkpoint()) << d.GetJson("/v1/jobs/" + job).dump();
      EXPECT_TRUE(fs::exists(file)) << file << " was deleted with --checkpoint-retention -1";
      EXPECT_EQ(d.Get("/v1/jobs/" + job + "/artifacts/checkpoint")->status, 200);
    }
  }
}

TEST(ServerFaults, JobLogsRotateAndStayBounded) {
  Daemon d({}, "joblog");
  d.Start();
  const std::string exp = Submit(d, PacedExperiment("joblog", 1000000, false, 0));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] {
    j = Job(d, job);
    return j["state"] == "running" && j["worker_pid"].is_number() && j["message"] != "starting";
  }, 120s)) << j.dump();
  const std::string secret = WorkerSecret(j["worker_pid"].get<pid_t>());
  ASSERT_EQ(secret.size(), 32u);
  // 40 batches of 0.9 MB (36 MB): the log must not keep all of it.
  httplib::Client cli(d.url());
  cli.set_read_timeout(60);
  const std::string line(900, 'L');
  Json batch = {{"lines", Json::array()}};
  for (int i = 0; i < 1000; ++i) batch["lines"].push_back(line);
  const std::string body = batch.dump();
  for (int i = 0; i < 40; ++i) {
    auto r = cli.Post("/v1/jobs/" + job + "/log", {{"X-Socnav-Lease", secret}}, body, "application/json");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 204) << r->body;
  }
  const std::string path = d.data_dir() + "/data/logs/" + job + ".log";
  ASSERT_TRUE(fs::exists(path + ".1")) << "no rotated log";
  const auto current = fs::file_size(path), old = fs::file_size(path + ".1");
  EXPECT_LE(current, 16u << 20);
  EXPECT_LE(old, 16u << 20);
  EXPECT_GT(current + old, 15u << 20);  // the newest lines are kept
  // The log as served ends with the newest line and holds no more than both files.
  auto log = d.Get("/v1/jobs/" + job + "/log");
  ASSERT_TRUE(log);
  EXPECT_EQ(log->status, 200);
  EXPECT_LE(log->body.size(), 32u << 20);
  EXPECT_EQ(log->body.substr(log->body.size() - 901), line + "\n");
  EXPECT_EQ(d.Post("/v1/experiments/" + exp + "/cancel", "")->status, 202);
  d.WaitExperiment(exp, {"cancelled", "failed", "succeeded"}, 60s);
}

// The checkpoint's header (after an 8-byte magic and an 8-byte length): {"steps", "wall_time", ...}.
Json CheckpointHeader(const std::string& bytes) {
  if (bytes.size() < 16) return Json();
  uint64_t len = 0;
  std::memcpy(&len, bytes.data() + 8, 8);
  if (len > bytes.size() - 16) return Json();
  return Json::parse(bytes.substr(16, len), nullptr, false);
}

TEST(ServerFaults, ResumedAttemptContinuesTheWallTimeAndADeletedCheckpointIsNotOffered) {
  Daemon d({"--retry-backoff", "0.5", "--lease-timeout", "10", "--work-retention", "-1"}, "resume");
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("resume", 20000, false, 1000));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] {
    j = Job(d, job);
    return Artifact(j, "checkpoint") && j["worker_pid"].is_number() && j["state"] == "running";
  }, 180s)) << j.dump(2) << d.LogTail();
  // Kill the worker, then read the checkpoint the next attempt will resume from.
  pid_t pid = j["worker_pid"].get<pid_t>();
  ASSERT_EQ(kill(pid, SIGKILL), 0);
  const Json header = CheckpointHeader(d.Get("/v1/jobs/" + job + "/artifacts/checkpoint")->body);
  ASSERT_TRUE(header.is_object() && header.contains("wall_time")) << "unreadable checkpoint header";
  const double resumed_step = header["steps"].get<double>(), resumed_wall = header["wall_time"].get<double>();
  ASSERT_GT(resumed_wall, 0);
  const auto before = AllPoints(d, exp);
  double last_step_before = 0;
  for (const auto& p : before) last_step_before = std::max(last_step_before, std::get<1>(p));

  // The second attempt: wait until it runs and has stored points past the first attempt's last step.
  ASSERT_TRUE(WaitFor([&] {
    j = Job(d, job);
    if (j["attempts"].get<int>() < 2) return false;
    for (const auto& p : AllPoints(d, exp)) {
      if (std::get<1>(p) > last_step_before) return true;
    }
    return j["state"] == "succeeded";
  }, 240s)) << j.dump(2) << d.LogTail();
  ASSERT_GE(j["attempts"].get<int>(), 2) << j.dump(2);
  // Every point the second attempt stored (past the first attempt's last step) carries a wall time that goes on
  // from the checkpoint's: it did not start again from zero.
  int new_points = 0;
  for (const auto& p : AllPoints(d, exp)) {
    if (std::get<1>(p) <= last_step_before) continue;
    ++new_points;
    EXPECT_GE(std::get<3>(p), resumed_wall) << std::get<0>(p) << " at step " << std::get<1>(p)
                                             << ": wall time restarted (checkpoint at step " << resumed_step
                                             << ", wall " << resumed_wall << " s)";
  }
  EXPECT_GT(new_points, 0);

  // Now the checkpoint file disappears from the data folder and the worker dies again: the next attempt is
  // not offered the missing checkpoint (it starts over) and the job still finishes.
  if (j["state"] == "running" && j["worker_pid"].is_number()) {
    const std::string path = d.data_dir() + "/data/artifacts/" + job + "/checkpoint";
    ASSERT_TRUE(WaitFor([&] { return fs::exists(path); }, 60s));
    pid = Job(d, job)["worker_pid"].get<pid_t>();
    ASSERT_EQ(kill(pid, SIGKILL), 0);
    fs::remove(path);
    EXPECT_EQ(d.Get("/v1/jobs/" + job + "/artifacts/checkpoint")->status, 410);
    const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
    ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
    const std::string log = d.Get("/v1/jobs/" + job + "/log")->body;
    // The last attempt's claim did not offer a checkpoint.
    const size_t last_claim = log.rfind(" claimed");
    ASSERT_NE(last_claim, std::string::npos) << log;
    EXPECT_EQ(log.find("resuming from its checkpoint", last_claim), std::string::npos) << log.substr(last_claim);
  }
}

}  // namespace
}  // namespace socnav::test
