// bench_baselines: one eval job (docs/jobs.md) with the baselines registered, files as the sink.
//   bench_baselines SPEC.json --out DIR
// Writes DIR/result.json and DIR/episodes.csv (the eval job's), prints progress and the summary rows, and
// the wall time per episode. SIGINT/SIGTERM stop it after the current episode.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/baselines/baselines.h"
#include "core/eval/eval_job.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

class FileSink : public socnav::JobSink {
 public:
  explicit FileSink(std::string dir) : dir_(std::move(dir)) {}
  void Progress(double fraction, const std::string& message) override {
    std::printf("[%5.1f%%] %s\n", 100.0 * fraction, message.c_str());
    std::fflush(stdout);
  }
  socnav::Status Metrics(const nlohmann::json&) override { return socnav::Status::Ok(); }
  socnav::Status Artifact(const std::string&, const std::string&) override { return socnav::Status::Ok(); }
  void Log(const std::string& line) override { std::printf("%s\n", line.c_str()); }
  bool StopRequested() override { return g_stop != 0; }
  std::string WorkDir() override { return dir_; }

 private:
  std::string dir_;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4 || std::strcmp(argv[2], "--out") != 0) {
    std::fprintf(stderr, "usage: %s SPEC.json --out DIR\n", argv[0]);
    return 2;
  }
  nlohmann::json spec;
  try {
    std::ifstream in(argv[1]);
    spec = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[1], e.what());
    return 2;
  }
  socnav::baselines::RegisterAll();
  std::filesystem::create_directories(argv[3]);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGINT, OnSignal);
  FileSink sink(argv[3]);
  const auto t0 = std::chrono::steady_clock::now();
  auto r = socnav::eval::RunEvalJob(spec, sink);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!r.ok()) {
    std::fprintf(stderr, "error: %s\n", r.status().message().c_str());
    return 1;
  }
  long episodes = 0;
  for (const auto& row : (*r)["rows"]) {
    for (const auto& run : row["runs"]) episodes += run.value("episodes", 0);
    std::printf("%s/%d %s\n", row["layout"].get<std::string>().c_str(), row["pedestrians"].get<int>(),
                row["summary"].dump().c_str());
  }
  std::printf("wall %.1f s, %ld episodes, %.3f s/episode\n", wall, episodes, episodes ? wall / episodes : 0.0);
  return 0;
}
