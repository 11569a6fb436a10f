// socnav-worker: runs one job (docs/jobs.md), standalone or for the daemon (docs/server.md).
//
//   socnav-worker train SPEC.json --out DIR     standalone: outputs under DIR, progress on stderr
//   socnav-worker eval SPEC.json --out DIR
//   socnav-worker serve --server URL --job ID [--token T] [--work DIR]
//                                               claims the job from the daemon, heartbeats, streams progress,
//                                               metric batches, artifacts, log and result over HTTP
//   socnav-worker validate                      one job spec per stdin line -> {"ok", "error"} per line
//
// SIGTERM / SIGINT ask the job to stop: it writes a checkpoint and returns; serve mode reports "stopped".
// Exit codes: 0 succeeded, 1 failed, 2 usage, 3 stopped, 4 the daemon took the job away (lease lost).
#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#ifdef SOCNAV_WORKER_HAS_BASELINES
#include "core/baselines/baselines.h"
#endif
#include "worker/jobs.h"
#include "worker/progress.h"
#include "worker/sinks.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace socnav::worker;

namespace {

constexpr int kExitOk = 0, kExitFailed = 1, kExitUsage = 2, kExitStopped = 3, kExitLost = 4;

const char* kUsage = R"(usage:
  socnav-worker train SPEC.json --out DIR [--cpus N]   (N: cores the job may use, default the machine's)
  socnav-worker eval SPEC.json --out DIR
  socnav-worker serve --server URL --job ID [--token T] [--work DIR]   (token also $SOCNAV_TOKEN, lease $SOCNAV_LEASE)
  socnav-worker validate
)";

void OnSignal(int) { g_stop_signal = true; }

void InstallSignals() {
  struct sigaction sa{};
  sa.sa_handler = OnSignal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
}

int Standalone(const std::string& kind, int argc, char** argv) {
  std::string spec_path, out;
  int cpus = 0;  // 0: the machine's cores
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else if (a == "--cpus" && i + 1 < argc) {
      const std::string v = argv[++i];
      char* end = nullptr;
      const long n = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || n < 1 || n > 1024) {
        std::cerr << "socnav-worker: --cpus must be a whole number in [1, 1024], got '" << v << "'\n";
        return kExitUsage;
      }
      cpus = static_cast<int>(n);
    } else if (spec_path.empty() && a.rfind("--", 0) != 0) {
      spec_path = a;
    } else {
      std::cerr << "socnav-worker: unexpected argument " << a << "\n" << kUsage;
      return kExitUsage;
    }
  }
  if (spec_path.empty() || out.empty()) {
    std::cerr << kUsage;
    return kExitUsage;
  }
  json spec;
  try {
    std::ifstream f(spec_path);
    if (!f) throw std::runtime_error("cannot read " + spec_path);
    spec = json::parse(f);
  } catch (const std::exception& e) {
    std::cerr << "socnav-worker: " << spec_path << ": " << e.what() << "\n";
    return kExitUsage;
  }
  if (!spec.is_object()) {
    std::cerr << "socnav-worker: " << spec_path << ": expected a JSON object\n";
    return kExitUsage;
  }
  if (!spec.contains("kind")) spec["kind"] = kind;
  if (spec["kind"] != kind) {
    std::cerr << "socnav-worker: " << spec_path << ": kind is " << spec["kind"].dump() << ", not \"" << kind << "\"\n";
    return kExitUsage;
  }
  if (socnav::Status s = ValidateJob(spec); !s.ok()) {
    std::cerr << "socnav-worker: " << spec_path << ": " << s.message() << "\n";
    return kExitUsage;
  }
  ProgressDisplay display(stderr, isatty(2) != 0);
  FileSink sink(out, display, cpus);
  InstallSignals();
  const JobOutcome o = RunJob(spec, sink);
  display.Finish();
  if (o.kind == JobOutcome::kSucceeded) {
    if (!o.result.is_null()) std::ofstream(fs::path(out) / "result.json") << o.result.dump(2) << "\n";
    std::cerr << "socnav-worker: " << kind << " job done; outputs in " << out << "\n";
    return kExitOk;
  }
  std::cerr << "socnav-worker: " << o.error << "\n";
  return o.kind == JobOutcome::kStopped ? kExitStopped : kExitFailed;
}

// Sets the value at a JSON pointer ("/policy/path") in spec.
void SetPointer(json& spec, const std::string& pointer, const std::string& value) {
  spec[json::json_pointer(pointer)] = value;
}

int Serve(int argc, char** argv) {
  std::string server, job, work;
  std::string token = std::getenv("SOCNAV_TOKEN") ? std::getenv("SOCNAV_TOKEN") : "";
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) {
      std::cerr << "socnav-worker: " << a << " needs a value\n" << kUsage;
      return kExitUsage;
    }
    if (a == "--server") server = argv[++i];
    else if (a == "--job") job = argv[++i];
    else if (a == "--token") token = argv[++i];
    else if (a == "--work") work = argv[++i];
    else {
      std::cerr << "socnav-worker: unknown option " << a << "\n" << kUsage;
      return kExitUsage;
    }
  }
  if (server.empty() || job.empty()) {
    std::cerr << kUsage;
    return kExitUsage;
  }
  if (work.empty()) work = (fs::temp_directory_path() / ("socnav-worker-" + job)).string();
  InstallSignals();
  DaemonClient client(server, token);
  if (const char* lease = std::getenv("SOCNAV_LEASE")) client.set_lease(lease);
  const auto claim_reply = client.Call("POST", "/v1/jobs/" + job + "/claim", "{}");
  if (claim_reply.status != 200) {
    std::cerr << "socnav-worker: claim " << job << " at " << server << ": "
              << (claim_reply.status ? std::to_string(claim_reply.status) + " " + claim_reply.body : claim_reply.error)
              << "\n";
    return claim_reply.status == 409 ? kExitLost : kExitFailed;
  }
  json claim = json::parse(claim_reply.body);
  client.set_lease(claim["lease"].get<std::string>());
  const double lease_timeout = claim.value("lease_timeout_s", 30.0);
  client.set_retry_window(lease_timeout);
  json spec = claim["spec"];
  std::cerr << "socnav-worker: " << job << " attempt " << claim.value("attempt", 0) << " (" << spec.value("name", "")
            << ") pid " << getpid() << "\n";

  std::error_code ec;
  fs::create_directories(work, ec);
  // The last checkpoint the daemon acknowledged wins over whatever an earlier attempt left here.
  std::string error;
  for (const auto& r : claim.value("restore", json::array())) {
    const std::string name = r["name"];
    if (!client.Download(r["url"], work + "/" + name, &error)) {
      std::cerr << "socnav-worker: cannot restore " << name << ": " << error << "\n";
    } else {
      std::cerr << "socnav-worker: restored " << name << " (" << r.value("bytes", 0) << " bytes)\n";
    }
  }
  for (const auto& in : claim.value("inputs", json::array())) {
    const std::string file = work + "/inputs/" + in["name"].get<std::string>();
    int status = 0;
    if (!client.Download(in["url"], file, &error, &status)) {
      std::cerr << "socnav-worker: cannot fetch input " << in["name"].get<std::string>() << ": " << error << "\n";
      // An input the daemon says is not there (4xx) fails the job; an I/O error on either side (no answer,
      // 5xx, a full disk here) ends only this attempt, which the daemon retries.
      if (status >= 400 && status < 500) {
        const json body = {{"outcome", "failed"}, {"error", "cannot fetch input " + in["name"].get<std::string>() + ": " + error}};
        client.Call("POST", "/v1/jobs/" + job + "/result", body.dump());
      }
      return kExitFailed;
    }
    SetPointer(spec, in["pointer"], file);
  }

  HttpSink sink(client, job, work, claim.value("heartbeat_interval_s", lease_timeout / 5.0), GrantedCpus(claim, 1),
                claim.value("max_artifact_bytes", uint64_t{0}));
  JobOutcome o;
  if (socnav::Status s = ValidateJob(spec); !s.ok()) {
    o = {JobOutcome::kFailed, "invalid job spec: " + s.message(), nullptr};
  } else {
    o = RunJob(spec, sink);
  }
  sink.StopHeartbeat();
  sink.FlushLog();
  (void)sink.SyncCheckpoint();  // a stopped job's last checkpoint, for the next attempt (none: nothing to send)
  if (sink.lost()) {
    std::cerr << "socnav-worker: " << job << ": the daemon gave this job to another attempt; exiting\n";
    return kExitLost;
  }
  json body;
  switch (o.kind) {
    case JobOutcome::kSucceeded: body = {{"outcome", "succeeded"}, {"result", o.result}}; break;
    case JobOutcome::kStopped: body = {{"outcome", "stopped"}, {"error", o.error}}; break;
    case JobOutcome::kFailed: body = {{"outcome", "failed"}, {"error", o.error}}; break;
  }
  const auto r = client.Call("POST", "/v1/jobs/" + job + "/result", body.dump());
  std::cerr << "socnav-worker: " << job << " " << body["outcome"].get<std::string>()
            << (o.error.empty() ? "" : ": " + o.error) << " (daemon: " << r.status << " " << r.body << ")\n";
  if (r.status == 409) return kExitLost;
  return o.kind == JobOutcome::kSucceeded ? kExitOk : o.kind == JobOutcome::kStopped ? kExitStopped : kExitFailed;
}

int Validate() {
  std::string line;
  while (std::getline(std::cin, line)) {
    json reply;
    try {
      const socnav::Status s = ValidateJob(json::parse(line));
      reply = s.ok() ? json{{"ok", true}} : json{{"ok", false}, {"error", s.message()}};
    } catch (const std::exception& e) {
      reply = {{"ok", false}, {"error", std::string("spec: ") + e.what()}};
    }
    std::cout << reply.dump() << std::endl;
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << kUsage;
    return kExitUsage;
  }
  if (!std::getenv("SOCNAV_ROOT")) setenv("SOCNAV_ROOT", SOCNAV_SOURCE_DIR, 0);
#ifdef SOCNAV_WORKER_HAS_BASELINES
  socnav::baselines::RegisterAll();  // "ros-nav", "orca" for eval specs {"type": "baseline", "name": ...}
#endif
  const std::string cmd = argv[1];
  if (cmd == "train" || cmd == "eval") return Standalone(cmd, argc, argv);
  if (cmd == "serve") return Serve(argc, argv);
  if (cmd == "validate") return Validate();
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    std::cout << kUsage;
    return kExitOk;
  }
  std::cerr << "socnav-worker: unknown command " << cmd << "\n" << kUsage;
  return kExitUsage;
}
