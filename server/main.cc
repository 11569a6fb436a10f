// socnavd: the experiment daemon (docs/server.md).
//
//   socnavd --listen 127.0.0.1:8080 --data DIR [--token T] [--max-parallel N] ...
//
// Start-up order matters for durability: the store opens (and creates) DIR/socnav.db, jobs a previous daemon
// left running are recovered (their workers stopped, the jobs requeued), then the port is bound, and only
// then does the scheduler start workers (they report to that port). SIGTERM / SIGINT stop gracefully: the
// workers are asked to checkpoint and stop, their jobs are requeued for the next start.
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <thread>

#include "core/base/job_sink.h"
#include "server/api.h"
#include "server/http_server.h"
#include "server/job_validator.h"
#include "server/local_executor.h"
#include "server/options.h"
#include "server/scheduler.h"
#include "server/slurm_executor.h"
#include "server/store.h"

namespace fs = std::filesystem;
using namespace socnav::server;

namespace {

std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop = true; }

std::string SelfDir() {
  char buf[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return ".";
  buf[n] = '\0';
  return fs::path(buf).parent_path().string();
}

}  // namespace

int main(int argc, char** argv) {
  signal(SIGPIPE, SIG_IGN);
  ServerOptions options;
  if (const char* t = std::getenv("SOCNAV_TOKEN")) options.token = t;
  if (socnav::Status s = options.MergeArgs(argc, argv); !s.ok()) {
    const bool help = s.message().rfind("usage:", 0) == 0;
    (help ? std::cout : std::cerr) << (help ? "" : "socnavd: ") << s.message() << "\n";
    return help ? 0 : 2;
  }
  // A token given as --token T would show in `ps` for as long as the daemon runs: blank it in place
  // (/proc/PID/cmdline reads this memory). --token-file and $SOCNAV_TOKEN never show.
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--token") std::memset(argv[i + 1], 'x', std::strlen(argv[i + 1]));
  }
  if (socnav::Status s = options.Validate(); !s.ok()) {
    std::cerr << "socnavd: " << s.message() << "\n";
    return 2;
  }
  const std::string self = SelfDir();
  if (options.worker_path.empty()) {
    // Installed side by side (bin/socnavd, bin/socnav-worker), else the build tree (server/, worker/).
    const fs::path beside = fs::path(self) / "socnav-worker";
    options.worker_path = fs::exists(beside) ? beside : (fs::path(self) / "../worker/socnav-worker").lexically_normal();
  }
  if (options.static_dir.empty()) options.static_dir = std::string(SOCNAV_SOURCE_DIR) + "/web/dist";
  if (options.models_dir.empty()) options.models_dir = std::string(SOCNAV_SOURCE_DIR) + "/models";
  if (options.max_parallel == 0) {
    // Slurm decides where and when its jobs run: submit many, let it queue them.
    options.max_parallel = options.executor == "slurm" ? 64 : socnav::MachineCores();
  }
  if (!std::getenv("SOCNAV_ROOT")) setenv("SOCNAV_ROOT", SOCNAV_SOURCE_DIR, 0);

  try {
    Store store(options.data_dir);
    std::unique_ptr<Executor> executor_holder;
    if (options.executor == "slurm") {
      auto slurm = std::make_unique<SlurmExecutor>(options.slurm, options.worker_path, options.max_parallel);
      if (socnav::Status s = slurm->Check(); !s.ok()) {
        std::cerr << "socnavd: " << s.message() << "\n";
        return 2;
      }
      if (!slurm->Health().empty()) std::cerr << "socnavd: " << slurm->Health() << " (retrying)\n";
      executor_holder = std::move(slurm);
    } else {
      executor_holder = std::make_unique<LocalExecutor>(options.worker_path, options.max_parallel);
    }
    Executor& executor = *executor_holder;
    JobValidator validator(options.worker_path);

    ConnectionLimits limits;
    limits.connection_threads = options.http_threads;
    limits.max_connections = options.max_connections;
    limits.header_timeout_s = options.header_timeout_s;
    HttpServer http(limits);
    const int port = http.Bind(options.host, options.port);
    if (port < 0) throw std::runtime_error("cannot bind " + options.host + ":" + std::to_string(options.port) + " (in use?)");
    const std::string api_url = "http://" + options.host + ":" + std::to_string(port);
    // Local workers' calls arrive on a listener of their own, so that no number of dashboard or slow
    // connections on the API port delays a heartbeat. (Slurm workers may run on other nodes: they report to
    // the API address, or --public-url.)
    std::unique_ptr<HttpServer> worker_http;
    int worker_port = 0;
    std::string worker_url = api_url;
    if (!options.worker_listen.empty() && options.executor == "local") {
      std::string whost;
      int wport = 0;
      if (socnav::Status s = ParseListenAddress(options.worker_listen, &whost, &wport); !s.ok()) {
        throw std::runtime_error("worker-" + s.message());
      }
      ConnectionLimits wlimits;
      wlimits.connection_threads = std::max(8, 2 * options.max_parallel + 4);
      worker_http = std::make_unique<HttpServer>(wlimits);
      worker_port = worker_http->Bind(whost, wport);
      if (worker_port < 0) throw std::runtime_error("cannot bind the worker listener " + options.worker_listen);
      worker_url = "http://" + whost + ":" + std::to_string(worker_port);
    }
    const std::string url = options.public_url.empty() ? worker_url : options.public_url;

    Scheduler scheduler(store, executor, options, url);
    scheduler.RecoverOrphans();
    // Uploads the previous daemon was receiving when it ended: never renamed into place, nothing refers to them.
    {
      std::error_code ec;
      std::filesystem::remove_all(store.UploadDir(), ec);
    }

    Service service;
    service.options = options;
    service.store = &store;
    service.scheduler = &scheduler;
    service.validator = &validator;
    service.started_at = Now();
    if (!options.quiet) service.request_log = std::make_unique<RotatingLog>(store.data_dir() + "/logs/requests.log", 16 << 20);
    service.port = port;
    service.worker_port = worker_port;
    LoadLayouts(service);
    RegisterRoutes(http, service);
    if (worker_http) RegisterRoutes(*worker_http, service);

    struct sigaction sa{};
    sa.sa_handler = OnSignal;
    sigaction(SIGTERM, &sa, nullptr);
    sigaction(SIGINT, &sa, nullptr);

    std::thread server_thread([&] { http.listen_after_bind(); });
    std::thread worker_thread;
    if (worker_http) worker_thread = std::thread([&] { worker_http->listen_after_bind(); });
    scheduler.Start();
    std::cout << "socnavd: listening on " << api_url << ", workers report to " << url << " (data " << store.data_dir() << ", "
              << executor.Name() << " executor, " << options.max_parallel << " workers at once, auth "
              << (options.token.empty() ? "off" : "on") << ", "
              << service.layouts.size() << " layouts)" << std::endl;
    while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::cout << "socnavd: stopping" << std::endl;
    scheduler.Stop();  // workers checkpoint and report while the HTTP server still answers
    http.stop();
    server_thread.join();
    if (worker_http) {
      worker_http->stop();
      worker_thread.join();
    }
  } catch (const std::exception& e) {
    std::cerr << "socnavd: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
