// bench_upload: what a worker's checkpoint upload costs, the reference path beside today's.
//
//   build/bench/bench_upload [--json] [--mb N] [--repeats N]
//
// A checkpoint at the paper's TF-Agents budget is about 700 MB (a replay buffer of 600,000 transitions), and
// a training writes one every 10,000 environment steps. The worker sends it to the daemon from a thread of its
// own, beside the training on the same core, so the CPU time of the sending thread is time the training
// loses. This program writes a file of --mb MB (default 700), starts a loopback HTTP server that stores a PUT
// body the way socnavd stores an artifact (streamed to a file, then fsync'ed), and sends the file
//   - "reference": read whole into a string through stream iterators, then one PUT of that string (the
//     worker's upload before streaming), and
//   - "streamed": DaemonClient::PutFile (1 MiB reads at the provider's offsets),
// alternately, --repeats times each (default 3). It prints the median wall time and the median CPU time of
// the sending thread, and the ratios streamed / reference.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "worker/sinks.h"

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

double ThreadCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_THREAD, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Sample {
  double wall_s = 0, cpu_s = 0;
  bool ok = false;
};

}  // namespace

int main(int argc, char** argv) {
  bool json = false;
  long mb = 700;
  int repeats = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--json") {
      json = true;
    } else if (a == "--mb" && i + 1 < argc) {
      mb = std::atol(argv[++i]);
    } else if (a == "--repeats" && i + 1 < argc) {
      repeats = std::atoi(argv[++i]);
    } else {
      std::cerr << "usage: bench_upload [--json] [--mb N] [--repeats N]\n";
      return 2;
    }
  }
  if (mb < 1 || repeats < 1) {
    std::cerr << "bench_upload: --mb and --repeats must be at least 1\n";
    return 2;
  }

  const fs::path dir = fs::temp_directory_path() / ("bench_upload." + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string file = (dir / "checkpoint").string();
  {
    std::ofstream out(file, std::ios::binary);
    std::vector<char> block(1 << 20);
    for (size_t i = 0; i < block.size(); ++i) block[i] = static_cast<char>(i * 131 + 7);
    for (long i = 0; i < mb; ++i) out.write(block.data(), static_cast<std::streamsize>(block.size()));
  }
  const auto expected = static_cast<int64_t>(fs::file_size(file));

  // The server: as socnavd's artifact upload, the body streamed to a file, then fsync'ed.
  httplib::Server server;
  std::atomic<int64_t> stored{0};
  server.Put("/v1/jobs/job-000001/artifacts/checkpoint",
             [&](const httplib::Request&, httplib::Response& res, const httplib::ContentReader& reader) {
               const std::string tmp = (dir / "stored.part").string();
               int64_t bytes = 0;
               {
                 std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
                 reader([&](const char* data, size_t len) {
                   bytes += static_cast<int64_t>(len);
                   out.write(data, static_cast<std::streamsize>(len));
                   return static_cast<bool>(out);
                 });
               }
               if (FILE* f = std::fopen(tmp.c_str(), "rb")) {
                 fsync(fileno(f));
                 std::fclose(f);
               }
               stored = bytes;
               res.status = 201;
               res.set_content("{}", "application/json");
             });
  const int port = server.bind_to_any_port("127.0.0.1");
  std::thread serving([&] { server.listen_after_bind(); });
  while (!server.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const std::string url = "http://127.0.0.1:" + std::to_string(port);
  const std::string path = "/v1/jobs/job-000001/artifacts/checkpoint";

  auto reference = [&]() {
    Sample s;
    const double c0 = ThreadCpuSeconds();
    const auto t0 = Clock::now();
    std::ifstream f(file, std::ios::binary);
    std::string data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    socnav::worker::DaemonClient client(url, "");
    const auto r = client.Call("PUT", path, data, "application/octet-stream");
    s.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    s.cpu_s = ThreadCpuSeconds() - c0;
    s.ok = r.status == 201 && stored == expected;
    return s;
  };
  auto streamed = [&]() {
    Sample s;
    const double c0 = ThreadCpuSeconds();
    const auto t0 = Clock::now();
    socnav::worker::DaemonClient client(url, "");
    const auto r = client.PutFile(path, file, "application/octet-stream");
    s.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    s.cpu_s = ThreadCpuSeconds() - c0;
    s.ok = r.status == 201 && stored == expected;
    return s;
  };

  std::vector<double> ref_wall, ref_cpu, new_wall, new_cpu;
  bool ok = true;
  for (int i = 0; i < repeats; ++i) {
    stored = 0;
    const Sample a = reference();
    stored = 0;
    const Sample b = streamed();
    ok = ok && a.ok && b.ok;
    ref_wall.push_back(a.wall_s);
    ref_cpu.push_back(a.cpu_s);
    new_wall.push_back(b.wall_s);
    new_cpu.push_back(b.cpu_s);
  }
  server.stop();
  serving.join();
  std::error_code ec;
  fs::remove_all(dir, ec);
  if (!ok) {
    std::cerr << "bench_upload: an upload did not arrive whole\n";
    return 1;
  }

  const double rw = Median(ref_wall), rc = Median(ref_cpu), nw = Median(new_wall), nc = Median(new_cpu);
  if (json) {
    nlohmann::json out = {{"mb", mb},
                          {"repeats", repeats},
                          {"reference", {{"wall_s", rw}, {"sender_cpu_s", rc}}},
                          {"streamed", {{"wall_s", nw}, {"sender_cpu_s", nc}}},
                          {"ratio", {{"wall", nw / rw}, {"sender_cpu", nc / rc}}}};
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("upload of %ld MB, median of %d       wall s   sender CPU s\n", mb, repeats);
    std::printf("  reference (whole read, one PUT)   %7.2f   %7.2f\n", rw, rc);
    std::printf("  streamed (PutFile)                %7.2f   %7.2f\n", nw, nc);
    std::printf("  ratio streamed / reference        %7.2f   %7.2f\n", nw / rw, nc / rc);
  }
  return 0;
}
