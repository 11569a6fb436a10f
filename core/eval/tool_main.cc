// socnav-rl-tool: runs one train or eval job from a spec file with files as the sink, without the worker or
// the daemon (for benchmarks and development; the worker is the user-facing entry point).
//   socnav-rl-tool train SPEC.json --out DIR
//   socnav-rl-tool eval SPEC.json --out DIR
// Metrics go to DIR/metrics.jsonl, log lines and progress to stdout; SIGTERM/SIGINT request a stop.
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "core/eval/eval_job.h"
#include "core/rl/train_job.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

class FileSink : public socnav::JobSink {
 public:
  explicit FileSink(std::string dir) : dir_(std::move(dir)), metrics_(dir_ + "/metrics.jsonl", std::ios::app) {}
  void Progress(double fraction, const std::string& message) override {
    std::printf("[%5.1f%%] %s\n", 100.0 * fraction, message.c_str());
    std::fflush(stdout);
  }
  socnav::Status Metrics(const nlohmann::json& batch) override {
    for (const auto& p : batch) metrics_ << p.dump() << '\n';
    metrics_.flush();
    return metrics_ ? socnav::Status::Ok() : socnav::Status::Error("cannot write metrics.jsonl");
  }
  socnav::Status Artifact(const std::string& name, const std::string& path) override {
    std::printf("artifact %s -> %s\n", name.c_str(), path.c_str());
    return socnav::Status::Ok();
  }
  void Log(const std::string& line) override {
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  }
  bool StopRequested() override { return g_stop != 0; }
  std::string WorkDir() override { return dir_; }

 private:
  std::string dir_;
  std::ofstream metrics_;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5 || std::strcmp(argv[3], "--out") != 0 ||
      (std::strcmp(argv[1], "train") != 0 && std::strcmp(argv[1], "eval") != 0)) {
    std::fprintf(stderr, "usage: %s train|eval SPEC.json --out DIR\n", argv[0]);
    return 2;
  }
  nlohmann::json spec;
  try {
    std::ifstream in(argv[2]);
    spec = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[2], e.what());
    return 2;
  }
  std::filesystem::create_directories(argv[4]);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGINT, OnSignal);
  FileSink sink(argv[4]);
  socnav::Status s;
  if (std::strcmp(argv[1], "train") == 0) {
    s = socnav::rl::RunTrainJob(spec, sink);
  } else {
    auto r = socnav::eval::RunEvalJob(spec, sink);
    s = r.ok() ? socnav::Status::Ok() : r.status();
    if (r.ok()) std::printf("%s\n", r->dump(2).c_str());
  }
  if (!s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.message().c_str());
    return g_stop ? 3 : 1;
  }
  return 0;
}
