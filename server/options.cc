#include "server/options.h"

#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

namespace socnav::server {

namespace {

Status ParseListen(const std::string& text, std::string* host, int* port) {
  const size_t colon = text.rfind(':');
  if (colon == std::string::npos) return Status::Error("listen: expected HOST:PORT, got \"" + text + "\"");
  *host = text.substr(0, colon);
  try {
    size_t used = 0;
    *port = std::stoi(text.substr(colon + 1), &used);
    if (used != text.size() - colon - 1) throw std::invalid_argument("port");
  } catch (...) {
    return Status::Error("listen: bad port in \"" + text + "\"");
  }
  if (host->empty()) return Status::Error("listen: empty host in \"" + text + "\"");
  return Status::Ok();
}

}  // namespace

Status ParseListenAddress(const std::string& text, std::string* host, int* port) {
  return ParseListen(text, host, port);
}

Status ReadTokenFile(const std::string& path, std::string* token) {
  std::ifstream f(path);
  if (!f) return Status::Error("token-file: cannot read " + path);
  std::string t;
  std::getline(f, t);
  while (!t.empty() && (t.back() == '\r' || t.back() == ' ' || t.back() == '\t')) t.pop_back();
  if (t.empty()) return Status::Error("token-file: " + path + " holds no token on its first line");
  *token = t;
  return Status::Ok();
}

std::string ServerOptions::Usage() {
  return R"(usage: socnavd [options]
  --listen HOST:PORT      address to serve on (default 127.0.0.1:8080; port 0 picks a free one)
  --data DIR              data folder: socnav.db, artifacts, logs (default ./data)
  --config FILE           JSON config file (configs/server.json); flags given after it override it
  --token TOKEN           require "Authorization: Bearer TOKEN" on mutating calls (also $SOCNAV_TOKEN)
  --static DIR            dashboard files served at / and /ui/ (default <repo>/web/dist)
  --models DIR            exported policies specs evaluate by name, "model": NAME (default <repo>/models)
  --worker PATH           socnav-worker executable (default: next to socnavd, else ../worker/)
  --public-url URL        URL the workers report to (default http://HOST:PORT)
  --advertise-url URL     the same (with --executor slurm: the URL the compute nodes reach the daemon at)
  --executor local|slurm  run workers as local processes (default) or as Slurm batch jobs
  --slurm-partition P     Slurm partition (default: the cluster's default); more Slurm keys in --config
  --max-parallel N        workers at once (default: number of cores)
  --lease-timeout S       seconds without heartbeat before a job's attempt is lost (default 30)
  --start-timeout S       seconds a started worker has to claim its job (default 120)
  --max-failures N        lost attempts before a job fails (default 3)
  --retry-backoff S       first retry delay, doubling per failure (default 5)
  --kill-grace S          SIGTERM -> SIGKILL delay on cancel (default 10)
  --token-file FILE       read the token from FILE (keeps it out of the process list)
  --max-body BYTES        JSON body size cap, larger bodies get 413 (default 1048576)
  --max-artifact BYTES    one uploaded artifact, a checkpoint among them (default 4294967296); a training
                          whose checkpoint would be larger is refused at submit
  --http-threads N        requests handled at once (default 64); idle and slow connections hold none
  --max-connections N     open connections on the API port; more are answered 503 (default 4096)
  --header-timeout S      seconds a request's line and headers may take to arrive (default 10)
  --worker-listen H:P     listener for local workers' calls (default 127.0.0.1:0; "" to use --listen)
  --allow-insecure-listen serve a non-loopback address without a token
  --work-retention S      delete a finished job's work folder S seconds after it finished (default 0;
                          negative: keep them)
  --checkpoint-retention S
                          delete a succeeded training's checkpoint artifact S seconds after it succeeded
                          (default 0; negative: keep them until the experiment is deleted)
  --min-free-disk MIB     free space the data folder needs; below it /healthz says degraded and no new
                          attempts start (default 100)
  --max-job-memory GIB    memory one job may ask for (default: half of this machine's RAM)
  --quiet                 no request log (DATA/logs/requests.log, rotated at 16 MiB)
)";
}

Status ServerOptions::MergeFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) return Status::Error(path + ": cannot read");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(f);
  } catch (const std::exception& e) {
    return Status::Error(path + ": " + e.what());
  }
  if (!j.is_object()) return Status::Error(path + ": expected an object");
  try {
    for (auto it = j.begin(); it != j.end(); ++it) {
      const std::string& k = it.key();
      const auto& v = it.value();
      if (k == "listen") {
        if (Status s = ParseListen(v.get<std::string>(), &host, &port); !s.ok()) return s.Context(path);
      } else if (k == "data") {
        data_dir = v.get<std::string>();
      } else if (k == "token") {
        token = v.get<std::string>();
      } else if (k == "static") {
        static_dir = v.get<std::string>();
      } else if (k == "models") {
        models_dir = v.get<std::string>();
      } else if (k == "worker") {
        worker_path = v.get<std::string>();
      } else if (k == "executor") {
        executor = v.get<std::string>();
      } else if (k == "slurm") {
        if (Status s = slurm.MergeJson(v, path + ": slurm"); !s.ok()) return s;
      } else if (k == "public_url" || k == "advertise_url") {
        public_url = v.get<std::string>();
      } else if (k == "max_parallel") {
        max_parallel = v.get<int>();
      } else if (k == "lease_timeout_s") {
        lease_timeout_s = v.get<double>();
      } else if (k == "start_timeout_s") {
        start_timeout_s = v.get<double>();
      } else if (k == "max_failures") {
        max_failures = v.get<int>();
      } else if (k == "retry_backoff_s") {
        retry_backoff_s = v.get<double>();
      } else if (k == "kill_grace_s") {
        kill_grace_s = v.get<double>();
      } else if (k == "max_body_bytes") {
        max_body_bytes = v.get<size_t>();
      } else if (k == "max_artifact_bytes") {
        max_artifact_bytes = v.get<size_t>();
      } else if (k == "http_threads") {
        http_threads = v.get<int>();
      } else if (k == "max_connections") {
        max_connections = v.get<int>();
      } else if (k == "token_file") {
        if (Status s = ReadTokenFile(v.get<std::string>(), &token); !s.ok()) return s.Context(path);
      } else if (k == "min_free_disk_mib") {
        min_free_disk_mib = v.get<double>();
      } else if (k == "header_timeout_s") {
        header_timeout_s = v.get<double>();
      } else if (k == "worker_listen") {
        worker_listen = v.get<std::string>();
      } else if (k == "allow_insecure_listen") {
        allow_insecure_listen = v.get<bool>();
      } else if (k == "work_retention_s") {
        work_retention_s = v.get<double>();
      } else if (k == "checkpoint_retention_s") {
        checkpoint_retention_s = v.get<double>();
      } else if (k == "max_job_memory_gib") {
        max_job_memory_gib = v.get<double>();
      } else if (k == "comment") {
      } else {
        return Status::Error(path + ": " + k + ": unknown key");
      }
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(path + ": " + e.what());
  }
  return Status::Ok();
}

Status ServerOptions::MergeArgs(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](std::string* out) -> Status {
      if (i + 1 >= argc) return Status::Error(a + ": needs a value");
      *out = argv[++i];
      return Status::Ok();
    };
    std::string v;
    double d = 0;
    auto number = [&](double* out) -> Status {
      if (Status s = value(&v); !s.ok()) return s;
      try {
        size_t used = 0;
        *out = std::stod(v, &used);
        if (used != v.size() || !std::isfinite(*out)) throw std::invalid_argument(v);
      } catch (...) {
        return Status::Error(a + ": expected a number, got \"" + v + "\"");
      }
      return Status::Ok();
    };
    // A count or size: a whole number in [lo, hi] (a negative size would wrap around as size_t).
    auto whole = [&](double lo, double hi) -> Status {
      if (Status s = number(&d); !s.ok()) return s;
      if (d != std::floor(d) || d < lo || d > hi) {
        return Status::Error(a + ": expected a whole number in [" + std::to_string(static_cast<long long>(lo)) +
                             ", " + std::to_string(static_cast<long long>(hi)) + "], got \"" + v + "\"");
      }
      return Status::Ok();
    };
    Status s;
    if (a == "--help" || a == "-h") return Status::Error(Usage());
    if (a == "--listen") {
      if (s = value(&v); s.ok()) s = ParseListen(v, &host, &port);
    } else if (a == "--data") {
      s = value(&data_dir);
    } else if (a == "--config") {
      if (s = value(&v); s.ok()) s = MergeFile(v);
    } else if (a == "--token") {
      s = value(&token);
    } else if (a == "--static") {
      s = value(&static_dir);
    } else if (a == "--models") {
      s = value(&models_dir);
    } else if (a == "--worker") {
      s = value(&worker_path);
    } else if (a == "--executor") {
      s = value(&executor);
    } else if (a == "--slurm-partition") {
      s = value(&slurm.partition);
    } else if (a == "--public-url" || a == "--advertise-url") {
      s = value(&public_url);
    } else if (a == "--token-file") {
      if (s = value(&v); s.ok()) s = ReadTokenFile(v, &token);
    } else if (a == "--min-free-disk") {
      s = number(&min_free_disk_mib);
    } else if (a == "--header-timeout") {
      s = number(&header_timeout_s);
    } else if (a == "--worker-listen") {
      s = value(&worker_listen);
    } else if (a == "--allow-insecure-listen") {
      allow_insecure_listen = true;
    } else if (a == "--work-retention") {
      s = number(&work_retention_s);
    } else if (a == "--checkpoint-retention") {
      s = number(&checkpoint_retention_s);
    } else if (a == "--max-job-memory") {
      s = number(&max_job_memory_gib);
    } else if (a == "--max-parallel") {
      if (s = whole(0, 256); s.ok()) max_parallel = static_cast<int>(d);
    } else if (a == "--lease-timeout") {
      s = number(&lease_timeout_s);
    } else if (a == "--start-timeout") {
      s = number(&start_timeout_s);
    } else if (a == "--max-failures") {
      if (s = whole(1, 100); s.ok()) max_failures = static_cast<int>(d);
    } else if (a == "--retry-backoff") {
      s = number(&retry_backoff_s);
    } else if (a == "--kill-grace") {
      s = number(&kill_grace_s);
    } else if (a == "--max-body") {
      if (s = whole(1024, 1 << 30); s.ok()) max_body_bytes = static_cast<size_t>(d);
    } else if (a == "--max-artifact") {
      if (s = whole(1 << 20, 1099511627776.0); s.ok()) max_artifact_bytes = static_cast<size_t>(d);
    } else if (a == "--http-threads") {
      if (s = whole(2, 1024); s.ok()) http_threads = static_cast<int>(d);
    } else if (a == "--max-connections") {
      if (s = whole(8, 1 << 20); s.ok()) max_connections = static_cast<int>(d);
    } else if (a == "--quiet") {
      quiet = true;
    } else {
      return Status::Error("unknown option " + a + "\n" + Usage());
    }
    if (!s.ok()) return s;
  }
  return Status::Ok();
}

Status ServerOptions::Validate() const {
  if (port < 0 || port > 65535) return Status::Error("listen: port must be in [0, 65535]");
  if (max_parallel < 0 || max_parallel > 256) return Status::Error("max-parallel must be in [0, 256]");
  if (!(lease_timeout_s >= 1 && lease_timeout_s <= 3600)) return Status::Error("lease-timeout must be in [1, 3600] s");
  if (!(start_timeout_s >= 1)) return Status::Error("start-timeout must be >= 1 s");
  if (max_failures < 1 || max_failures > 100) return Status::Error("max-failures must be in [1, 100]");
  if (!(retry_backoff_s >= 0)) return Status::Error("retry-backoff must be >= 0 s");
  if (!(kill_grace_s >= 0)) return Status::Error("kill-grace must be >= 0 s");
  if (max_body_bytes < 1024) return Status::Error("max-body must be at least 1024 bytes");
  if (max_body_bytes > (size_t{1} << 30)) return Status::Error("max-body must be at most 1 GiB");
  if (max_artifact_bytes < (size_t{1} << 20) || max_artifact_bytes > (size_t{1} << 40)) {
    return Status::Error("max-artifact must be in [1 MiB, 1 TiB]");
  }
  if (http_threads < 2 || http_threads > 1024) return Status::Error("http-threads must be in [2, 1024]");
  if (max_connections < 8 || max_connections > (1 << 20)) return Status::Error("max-connections must be in [8, 1048576]");
  if (!(header_timeout_s >= 0.5 && header_timeout_s <= 600)) return Status::Error("header-timeout must be in [0.5, 600] s");
  if (!(min_free_disk_mib >= 0)) return Status::Error("min-free-disk must be >= 0 MiB");
  if (!(max_job_memory_gib >= 0)) return Status::Error("max-job-memory must be >= 0 GiB");
  if (!worker_listen.empty()) {
    std::string h;
    int p = 0;
    if (Status s = ParseListen(worker_listen, &h, &p); !s.ok()) return Status::Error("worker-" + s.message());
  }
  const bool loopback = host == "127.0.0.1" || host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
  if (!loopback && token.empty() && !allow_insecure_listen) {
    return Status::Error("listen: " + host +
                         " is reachable from other machines and no token is set: anyone there could submit and "
                         "cancel. Give --token / --token-file / $SOCNAV_TOKEN, or --allow-insecure-listen");
  }
  if (executor != "local" && executor != "slurm") {
    return Status::Error("executor must be \"local\" or \"slurm\", got \"" + executor + "\"");
  }
  if (executor == "slurm") {
    if (Status s = slurm.Validate(); !s.ok()) return s;
  }
  return Status::Ok();
}

Status SlurmOptions::MergeJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) return Status::Error(where + ": expected an object");
  try {
    for (auto it = j.begin(); it != j.end(); ++it) {
      const std::string& k = it.key();
      const auto& v = it.value();
      if (k == "partition") {
        partition = v.get<std::string>();
      } else if (k == "account") {
        account = v.get<std::string>();
      } else if (k == "qos") {
        qos = v.get<std::string>();
      } else if (k == "time_limit") {
        if (!v.is_object()) return Status::Error(where + ": time_limit: expected {\"train\": ..., \"eval\": ...}");
        for (auto t = v.begin(); t != v.end(); ++t) {
          if (t.key() == "train") time_train = t.value().get<std::string>();
          else if (t.key() == "eval") time_eval = t.value().get<std::string>();
          else return Status::Error(where + ": time_limit: " + t.key() + ": unknown job kind (train, eval)");
        }
      } else if (k == "cpus_per_job") {
        cpus_per_job = v.get<int>();
      } else if (k == "sbatch_args") {
        sbatch_args = v.get<std::vector<std::string>>();
      } else if (k == "worker") {
        worker_path = v.get<std::string>();
      } else if (k == "work_dir") {
        work_dir = v.get<std::string>();
      } else if (k == "log_dir") {
        log_dir = v.get<std::string>();
      } else if (k == "bin_dir") {
        bin_dir = v.get<std::string>();
      } else if (k == "poll_interval_s") {
        poll_interval_s = v.get<double>();
      } else if (k == "command_timeout_s") {
        command_timeout_s = v.get<double>();
      } else if (k == "comment") {
      } else {
        return Status::Error(where + ": " + k + ": unknown key");
      }
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(where + ": " + e.what());
  }
  return Status::Ok();
}

Status SlurmOptions::Validate() const {
  if (cpus_per_job < 1 || cpus_per_job > 256) return Status::Error("slurm.cpus_per_job must be in [1, 256]");
  if (!(poll_interval_s >= 0.2 && poll_interval_s <= 600)) {
    return Status::Error("slurm.poll_interval_s must be in [0.2, 600] s");
  }
  if (!(command_timeout_s >= 1 && command_timeout_s <= 600)) {
    return Status::Error("slurm.command_timeout_s must be in [1, 600] s");
  }
  for (const std::string* t : {&time_train, &time_eval}) {
    for (char c : *t) {
      if (!(std::isdigit(static_cast<unsigned char>(c)) || c == ':' || c == '-')) {
        return Status::Error("slurm.time_limit: \"" + *t + "\" is not a Slurm time (MM, HH:MM:SS, D-HH:MM)");
      }
    }
  }
  for (const std::string& a : sbatch_args) {
    if (a.rfind("--", 0) != 0 && a.rfind("-", 0) != 0) {
      return Status::Error("slurm.sbatch_args: \"" + a + "\" is not an option (write \"--mem=4G\", one string each)");
    }
  }
  return Status::Ok();
}

}  // namespace socnav::server
