// Integration tests of `socnavd --executor slurm` against a real single-node Slurm cluster on this machine
// (scripts/slurm-single-node.sh: its own munged, slurmctld and slurmd under a temporary folder), with real
// short train and eval jobs run as Slurm batch jobs by real workers.
//
// Skipped (with the reason) when not root or when slurm-wlm / munge are not installed (scripts/setup.sh
// installs them).
#include <signal.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "tests/daemon_harness.h"

namespace socnav::test {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

// stdout of a shell command (stderr folded in), and its exit status in *rc.
std::string Sh(const std::string& cmd, int* rc = nullptr) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = pclose(p);
  if (rc) *rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

class SlurmCluster : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (geteuid() != 0) {
      skip_ = "needs root (it starts munged, slurmctld and slurmd)";
      return;
    }
    for (const char* tool : {"munged", "slurmctld", "slurmd", "sbatch"}) {
      int rc = 0;
      Sh(std::string("command -v ") + tool, &rc);
      if (rc != 0) {
        skip_ = std::string(tool) + " missing: apt-get install slurm-wlm munge (scripts/setup.sh does)";
        return;
      }
    }
    dir_ = MakeTempDir("slurm");
    int rc = 0;
    const std::string out = Sh("bash " + RepoRoot() + "/scripts/slurm-single-node.sh start " + dir_ + " 2", &rc);
    if (rc != 0) {
      failed_ = "the single-node Slurm cluster did not start: " + out;
      return;
    }
    setenv("SLURM_CONF", (dir_ + "/slurm.conf").c_str(), 1);
    node_ = Sh("hostname -s");
    while (!node_.empty() && node_.back() == '\n') node_.pop_back();
  }
  static void TearDownTestSuite() {
    if (dir_.empty()) return;
    Sh("bash " + RepoRoot() + "/scripts/slurm-single-node.sh stop " + dir_);
    std::error_code ec;
    if (!std::getenv("SOCNAV_KEEP_TEST_DATA")) fs::remove_all(dir_, ec);
  }
  void SetUp() override {
    if (!skip_.empty()) GTEST_SKIP() << skip_;
    ASSERT_TRUE(failed_.empty()) << failed_;
  }

  // A config file for the Slurm executor (quick polls), with `extra` keys merged into its "slurm" object.
  std::string Config(const Json& extra = Json::object()) {
    Json slurm = {{"partition", "debug"}, {"poll_interval_s", 0.5}, {"time_limit", {{"train", "10:00"}, {"eval", "5"}}}};
    slurm.update(extra);
    const std::string path = MakeTempDir("slurm-config") + "/server.json";
    std::ofstream(path) << Json{{"executor", "slurm"}, {"slurm", slurm}}.dump(2);
    return path;
  }

  static std::string Submit(Daemon& d, const Json& spec, const httplib::Headers& h = {}) {
    auto r = d.Post("/v1/experiments", spec.dump(), h);
    if (!r) ADD_FAILURE() << "no answer to submit";
    if (!r) return "";
    EXPECT_EQ(r->status, 201) << r->body;
    return Json::parse(r->body).value("id", "");
  }
  static Json Job(Daemon& d, const std::string& id) { return d.GetJson("/v1/jobs/" + id); }
  // The Slurm job of the job's current attempt: its entry once Slurm runs it and the worker reported.
  static bool RunningOnSlurm(const Json& j) {
    return j["state"] == "running" && j.contains("slurm") && !j["slurm"].empty() &&
           j["slurm"].back()["state"] == "RUNNING" && j["progress"].get<double>() > 0;
  }
  static bool Ended(const Json& slurm_entry) {
    const std::string s = slurm_entry["state"];
    return s != "PENDING" && s != "RUNNING" && s != "COMPLETING" && s != "CONFIGURING";
  }
  // Slurm jobs of this job that are not over (pending, running, completing).
  static std::string LiveSlurmJobs(const std::string& job) {
    return Sh("squeue --noheader --states=PENDING,RUNNING,CONFIGURING,COMPLETING,SUSPENDED --name=socnav-" + job +
              " --format=%i");
  }

  static inline std::string skip_, failed_, dir_, node_;
};

TEST_F(SlurmCluster, ExperimentRunsToTheEndAsSlurmJobsWithSecretsOffTheCommandLine) {
  // The token comes through the environment, as it would in production.
  setenv("SOCNAV_TOKEN", "tok-secret-1234", 1);
  Daemon d({"--config", Config()}, "slurm-e2e");
  d.Start();
  unsetenv("SOCNAV_TOKEN");
  const httplib::Headers auth = {{"Authorization", "Bearer tok-secret-1234"}};
  const std::string exp = Submit(d, PacedExperiment("slurm-e2e", 3000, true, 500), auth);
  const Json e = d.GetJson("/v1/experiments/" + exp);
  ASSERT_EQ(e["jobs"].size(), 2u);
  const std::string train = e["jobs"][0]["id"];

  // While the training runs: neither the lease nor the token is on the worker's command line, nor in the
  // batch script Slurm keeps; both are in its environment.
  Json j;
  ASSERT_TRUE(WaitFor([&] { return RunningOnSlurm(j = Job(d, train)); }, 60s)) << j.dump(2) << d.LogTail();
  const std::string slurm_id = j["slurm"].back()["job_id"];
  EXPECT_EQ(j["slurm"].back()["node"], node_);
  const auto pids = FindProcesses({"socnav-worker", "serve", "--job " + train, d.url()});
  ASSERT_EQ(pids.size(), 1u);
  const std::string cmdline = ReadFile("/proc/" + std::to_string(pids[0]) + "/cmdline");
  const std::string environ_text = ReadFile("/proc/" + std::to_string(pids[0]) + "/environ");
  EXPECT_EQ(cmdline.find("tok-secret"), std::string::npos);
  EXPECT_EQ(cmdline.find("LEASE"), std::string::npos);
  // Workers get their attempt's secret, never the user token (docs/server.md, who can do what).
  EXPECT_EQ(environ_text.find("tok-secret-1234"), std::string::npos);
  EXPECT_NE(environ_text.find("SOCNAV_LEASE="), std::string::npos);
  const std::string script = Sh("scontrol write batch_script " + slurm_id + " -");
  EXPECT_NE(script.find("socnav-worker' serve"), std::string::npos) << script;
  EXPECT_EQ(script.find("tok-secret"), std::string::npos) << script;
  EXPECT_EQ(Sh("squeue --noheader --jobs=" + slurm_id + " --format=%o").find("tok-secret"), std::string::npos);

  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  std::set<std::string> ids;
  for (const auto& brief : done["jobs"]) {
    // The worker reported its result just before it exited: Slurm's end follows within a poll.
    Json jj;
    EXPECT_TRUE(WaitFor([&] {
      jj = Job(d, brief["id"]);
      return jj["slurm"].size() == 1 && Ended(jj["slurm"][0]);
    }, 20s));
    ASSERT_EQ(jj["slurm"].size(), 1u) << jj.dump(2);
    EXPECT_EQ(jj["slurm"][0]["state"], "COMPLETED") << jj["slurm"].dump();
    EXPECT_EQ(jj["slurm"][0]["node"], node_);
    EXPECT_EQ(jj["slurm"][0]["attempt"], 1);
    EXPECT_TRUE(jj["worker_pid"].is_null());
    ids.insert(jj["slurm"][0]["job_id"].get<std::string>());
  }
  EXPECT_EQ(ids.size(), 2u);
  // Slurm's own record agrees: both ran to completion there.
  const std::string comp = ReadFile(dir_ + "/jobcomp.txt");
  for (const auto& id : ids) EXPECT_NE(comp.find("JobId=" + id + " "), std::string::npos) << comp;
  EXPECT_EQ(d.GetJson("/v1/experiments/" + exp + "/results")["rows"][0]["episodes"], 3);
  const std::string health = d.Get("/healthz")->body;
  EXPECT_NE(health.find("\"kind\":\"slurm\""), std::string::npos) << health;
}

TEST_F(SlurmCluster, CancelLeavesNoSlurmJob) {
  Daemon d({"--config", Config(), "--kill-grace", "3"}, "slurm-cancel");
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("slurm-cancel", 1000000, true, 0));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] { return RunningOnSlurm(j = Job(d, job)); }, 60s)) << j.dump(2) << d.LogTail();
  ASSERT_FALSE(LiveSlurmJobs(job).empty());
  auto r = d.Post("/v1/experiments/" + exp + "/cancel", "");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202);
  const Json done = d.WaitExperiment(exp, {"cancelled", "succeeded", "failed"}, 60s);
  EXPECT_EQ(done["status"], "cancelled") << done.dump(2);
  EXPECT_TRUE(WaitFor([&] { return LiveSlurmJobs(job).empty(); }, 20s)) << LiveSlurmJobs(job);
  EXPECT_TRUE(FindProcesses({"--job " + job, d.url()}).empty());
  // The worker honoured the SIGTERM: it stopped and said so (exit code 3), it was not killed.
  EXPECT_NE(Sh("squeue --noheader --states=all --name=socnav-" + job + " --format=%T").find("FAILED"), std::string::npos);
}

TEST_F(SlurmCluster, DaemonSigkillAndRestartAdoptsTheRunningSlurmJob) {
  Daemon d({"--config", Config(), "--lease-timeout", "20"}, "slurm-adopt");
  d.Start();
  const std::string exp = Submit(d, PacedExperiment("slurm-adopt", 3000, false, 500));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] { return RunningOnSlurm(j = Job(d, job)); }, 60s)) << j.dump(2) << d.LogTail();
  const std::string slurm_id = j["slurm"].back()["job_id"];
  const auto workers = FindProcesses({"socnav-worker", "serve", "--job " + job, d.url()});
  ASSERT_EQ(workers.size(), 1u) << Sh("ps -eo pid,args | grep socnav-worker");
  d.Kill(SIGKILL);
  // The Slurm job does not depend on the daemon: it is still running.
  EXPECT_NE(LiveSlurmJobs(job).find(slurm_id), std::string::npos);
  EXPECT_TRUE(Alive(workers[0]));
  d.Restart();
  EXPECT_NE(d.LogTail().find("adopted " + job + " (Slurm job " + slurm_id + ")"), std::string::npos) << d.LogTail();
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  EXPECT_TRUE(WaitFor([&] { return Ended((j = Job(d, job))["slurm"].back()); }, 20s));
  EXPECT_EQ(j["attempts"], 1) << j.dump(2);
  ASSERT_EQ(j["slurm"].size(), 1u) << j["slurm"].dump();
  EXPECT_EQ(j["slurm"][0]["job_id"], slurm_id);
  EXPECT_EQ(j["slurm"][0]["state"], "COMPLETED");
  EXPECT_FALSE(Alive(workers[0]));
}

TEST_F(SlurmCluster, ScancelFromOutsideIsNoticedAndRetried) {
  Daemon d({"--config", Config(), "--retry-backoff", "0.5"}, "slurm-scancel");
  d.Start();
  const std::string exp = Submit(d, PacedExperiment("slurm-scancel", 3000, false, 500));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] { return RunningOnSlurm(j = Job(d, job)); }, 60s)) << j.dump(2) << d.LogTail();
  const std::string first = j["slurm"].back()["job_id"];
  int rc = 0;
  Sh("scancel " + first, &rc);
  ASSERT_EQ(rc, 0);
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  EXPECT_TRUE(WaitFor([&] { return Ended((j = Job(d, job))["slurm"].back()); }, 20s));
  EXPECT_EQ(j["attempts"], 2) << j.dump(2);
  ASSERT_EQ(j["slurm"].size(), 2u) << j["slurm"].dump();
  EXPECT_EQ(j["slurm"][0]["job_id"], first);
  EXPECT_EQ(j["slurm"][0]["state"], "CANCELLED");
  EXPECT_NE(j["slurm"][1]["job_id"], first);
  EXPECT_EQ(j["slurm"][1]["state"], "COMPLETED");
  EXPECT_EQ(j["slurm"][1]["attempt"], 2);
}

TEST_F(SlurmCluster, AJobSlurmHoldsPendingIsShownQueuedOnSlurmWithItsReason) {
  // Work outside socnav holds both CPUs of the node: Slurm keeps socnav's job PENDING behind it.
  int rc = 0;
  std::string blocker = Sh("sbatch --parsable --job-name=blocker --cpus-per-task=2 --chdir=/tmp --output=/dev/null "
                           "--wrap='sleep 600'", &rc);
  while (!blocker.empty() && blocker.back() == '\n') blocker.pop_back();
  ASSERT_EQ(rc, 0) << blocker;
  ASSERT_TRUE(WaitFor([&] { return Sh("squeue --noheader --jobs=" + blocker + " --format=%T") == "RUNNING\n"; }, 30s))
      << Sh("squeue --states=all");
  // A start timeout shorter than the hold: a held job must not be counted as a worker that never started. It
  // still has to cover Slurm's launch and the worker's start once the job is released (seconds on a loaded
  // machine; with 3-4 s the lease expired during the launch and Slurm reported JobLaunchFailure).
  Daemon d({"--config", Config(), "--start-timeout", "10"}, "slurm-pending");
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("slurm-pending", 300, false));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  // Slurm's reason is Resources (the node is busy) or Priority (another job waits for it first).
  auto held = [](const Json& j) {
    if (!j.contains("slurm") || j["slurm"].empty()) return false;
    const Json& s = j["slurm"].back();
    return s["state"] == "PENDING" && (s["reason"] == "Resources" || s["reason"] == "Priority");
  };
  Json j;
  ASSERT_TRUE(WaitFor([&] { return held(j = Job(d, job)); }, 30s)) << j.dump(2) << d.LogTail();
  const std::string slurm_id = j["slurm"].back()["job_id"];
  const std::string reason = j["slurm"].back()["reason"];
  EXPECT_TRUE(WaitFor([&] { return (j = Job(d, job))["message"] == "queued on Slurm as job " + slurm_id + " (" + reason + ")"; }, 5s))
      << j.dump(2);
  // What Slurm itself says about it.
  EXPECT_EQ(Sh("squeue --noheader --jobs=" + slurm_id + " --format=%T"), "PENDING\n");
  // Held for longer than the start timeout: still the same first attempt, still waiting on Slurm.
  std::this_thread::sleep_for(14s);
  j = Job(d, job);
  EXPECT_EQ(j["attempts"], 1) << j.dump(2);
  ASSERT_EQ(j["slurm"].size(), 1u) << j["slurm"].dump();
  EXPECT_EQ(j["slurm"][0]["state"], "PENDING");
  EXPECT_NE(j["message"].get<std::string>().find("queued on Slurm as job " + slurm_id), std::string::npos) << j.dump(2);
  // The node is free again: the job starts there and finishes as its first attempt.
  Sh("scancel " + blocker, &rc);
  ASSERT_EQ(rc, 0);
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 120s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  EXPECT_TRUE(WaitFor([&] { return Ended((j = Job(d, job))["slurm"].back()); }, 20s));
  EXPECT_EQ(j["attempts"], 1) << j.dump(2);
  ASSERT_EQ(j["slurm"].size(), 1u) << j["slurm"].dump();
  EXPECT_EQ(j["slurm"][0]["job_id"], slurm_id);
  EXPECT_EQ(j["slurm"][0]["state"], "COMPLETED");
}

TEST_F(SlurmCluster, SbatchErrorsReachTheJobAndAnUnknownPartitionStopsTheStart) {
  // A request Slurm refuses at submission: its stderr is the job's error.
  {
    Daemon d({"--config", Config({{"sbatch_args", {"--mem=900000000"}}}), "--max-failures", "1"}, "slurm-refused");
    d.Start();
    const std::string exp = Submit(d, TinyExperiment("slurm-refused", 300, false));
    const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 60s);
    ASSERT_EQ(done["status"], "failed") << done.dump(2);
    const Json j = Job(d, done["jobs"][0]["id"]);
    const std::string error = j["error"];
    EXPECT_NE(error.find("sbatch failed"), std::string::npos) << error;
    EXPECT_NE(error.find("sbatch: error:"), std::string::npos) << error;
  }
  // A partition the cluster does not have: socnavd refuses to start, naming it and the ones there are.
  int rc = 0;
  const std::string out = Sh(std::string(SOCNAVD_PATH) + " --listen 127.0.0.1:0 --data " + MakeTempDir("slurm-part") +
                             " --config " + Config() + " --slurm-partition gpu-nope", &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("partition \"gpu-nope\" does not exist"), std::string::npos) << out;
  EXPECT_NE(out.find("debug"), std::string::npos) << out;
}

TEST_F(SlurmCluster, DaemonStartsWhileSlurmIsDownSaysSoAndRecovers) {
  Sh("kill $(cat " + dir_ + "/slurmctld.pid)");
  ASSERT_TRUE(WaitFor([&] { int rc = 0; Sh("scontrol ping", &rc); return rc != 0; }, 20s));
  Daemon d({"--config", Config({{"command_timeout_s", 5}})}, "slurm-down");
  d.Start();  // answers /healthz, with 503
  auto h = d.Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 503) << h->body;
  EXPECT_NE(h->body.find("Slurm controller not reachable"), std::string::npos) << h->body;
  EXPECT_NE(d.Get("/metrics")->body.find("socnav_executor_up{executor=\"slurm\"} 0"), std::string::npos);
  // Work submitted meanwhile waits in the queue instead of failing.
  const std::string exp = Submit(d, TinyExperiment("slurm-down", 300, false));
  std::this_thread::sleep_for(2s);
  EXPECT_EQ(d.GetJson("/v1/experiments/" + exp)["jobs"][0]["state"], "queued");

  int rc = 0;
  const std::string out = Sh("SLURM_CONF=" + dir_ + "/slurm.conf slurmctld", &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(WaitFor([&] { auto r = d.Get("/healthz"); return r && r->status == 200; }, 30s));
  EXPECT_NE(d.Get("/metrics")->body.find("socnav_executor_up{executor=\"slurm\"} 1"), std::string::npos);
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
  EXPECT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
}

}  // namespace
}  // namespace socnav::test
