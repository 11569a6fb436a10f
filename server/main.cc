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
#include <filesystem>
#include <iostream>
#include <memory>
#include <thread>

#include <httplib.h>

#include "server/api.h"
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
  if (socnav::Status s = options.Validate(); !s.ok()) {
    std::cerr << "socnavd: " << s.message() << "\n";
    return 2;
  }
  const std::string self = SelfDir();
  if (options.worker_path.empty()) options.worker_path = (fs::path(self) / "../worker/socnav-worker").lexically_normal();
  if (options.static_dir.empty()) options.static_dir = std::string(SOCNAV_SOURCE_DIR) + "/web/dist";
  if (options.models_dir.empty()) options.models_dir = std::string(SOCNAV_SOURCE_DIR) + "/models";
  if (options.max_parallel == 0) {
    // Slurm decides where and when its jobs run: submit many, let it queue them.
    options.max_parallel = options.executor == "slurm" ? 64
                                                       : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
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

    httplib::Server http;
    http.new_task_queue = [n = options.http_threads] { return new httplib::ThreadPool(static_cast<size_t>(n)); };
    http.set_keep_alive_max_count(1000);
    http.set_tcp_nodelay(true);  // small JSON answers on keep-alive connections: no 40 ms delayed-ACK stalls
    http.set_read_timeout(30);
    int port = options.port;
    if (port == 0) {
      port = http.bind_to_any_port(options.host);
      if (port < 0) throw std::runtime_error("cannot bind " + options.host);
    } else if (!http.bind_to_port(options.host, port)) {
      throw std::runtime_error("cannot bind " + options.host + ":" + std::to_string(port) + " (in use?)");
    }
    const std::string url = options.public_url.empty()
                                ? "http://" + options.host + ":" + std::to_string(port)
                                : options.public_url;

    Scheduler scheduler(store, executor, options, url);
    scheduler.RecoverOrphans();

    Service service;
    service.options = options;
    service.store = &store;
    service.scheduler = &scheduler;
    service.validator = &validator;
    service.started_at = Now();
    LoadLayouts(service);
    LoadModels(service);
    RegisterRoutes(http, service);

    struct sigaction sa{};
    sa.sa_handler = OnSignal;
    sigaction(SIGTERM, &sa, nullptr);
    sigaction(SIGINT, &sa, nullptr);

    std::thread server_thread([&] { http.listen_after_bind(); });
    scheduler.Start();
    std::cout << "socnavd: listening on " << url << " (data " << store.data_dir() << ", " << executor.Name()
              << " executor, " << options.max_parallel << " workers at once, auth " << (options.token.empty() ? "off" : "on") << ", "
              << service.layouts.size() << " layouts)" << std::endl;
    while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::cout << "socnavd: stopping" << std::endl;
    scheduler.Stop();  // workers checkpoint and report while the HTTP server still answers
    http.stop();
    server_thread.join();
  } catch (const std::exception& e) {
    std::cerr << "socnavd: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
