// ServerOptions: everything socnavd can be configured with (flags, a JSON config file, environment).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::server {

// The Slurm executor (`"executor": "slurm"`; docs/server.md, "Running on Slurm"). Every attempt is one
// batch job of one task running `socnav-worker serve`.
struct SlurmOptions {
  std::string partition;            // --partition; "": the cluster's default partition
  std::string account;              // --account; "": none
  std::string qos;                  // --qos; "": none
  std::string time_train;           // --time of train jobs, Slurm's format ("2:00:00", "1-0"); "": partition default
  std::string time_eval;            // --time of eval jobs
  int cpus_per_job = 1;             // --cpus-per-task, in [1, 256]
  std::vector<std::string> sbatch_args;  // appended to every sbatch command line as they are ("--mem=4G")
  std::string worker_path;          // socnav-worker as seen on the compute nodes; "": the daemon's --worker
  std::string work_dir;             // checkpoint folder on the nodes, DIR/job-N; "": the daemon's DATA/work/job-N
  std::string log_dir;              // worker output on the nodes, DIR/job-N.log (must exist there); "": the
                                    // daemon's DATA/logs/job-N.log (same host or shared filesystem)
  std::string bin_dir;              // where sbatch, squeue, scancel, sinfo are; "": PATH
  double poll_interval_s = 2.0;     // squeue at most this often, in [0.2, 600] s
  double command_timeout_s = 30.0;  // a Slurm command running longer is killed (controller unreachable)

  Status MergeJson(const nlohmann::json& j, const std::string& where);
  Status Validate() const;
};

struct ServerOptions {
  std::string host = "127.0.0.1";   // listen address; loopback by default
  int port = 8080;                  // 0: any free port (printed on start)
  std::string data_dir = "data";    // SQLite database, artifacts, work folders, logs
  std::string token;                // bearer token for mutating calls; empty: auth off (also SOCNAV_TOKEN)
  std::string static_dir;           // dashboard files; default <repo>/web/dist
  std::string models_dir;           // exported policies a spec can evaluate by name; default <repo>/models
  std::string worker_path;          // socnav-worker; default next to socnavd (../worker/socnav-worker)
  std::string public_url;           // URL workers report to (--advertise-url); default http://HOST:PORT
  int max_parallel = 0;             // workers at once; 0: the number of cores
  double lease_timeout_s = 30.0;    // a running job without a heartbeat for this long loses its attempt
  double start_timeout_s = 120.0;   // a started worker must claim its job within this time
  int max_failures = 3;             // attempts lost to crashes / expired leases before the job fails
  double retry_backoff_s = 5.0;     // delay before retry k: backoff * 2^(k-1), at most 10 minutes
  double kill_grace_s = 10.0;       // SIGTERM -> SIGKILL delay when cancelling
  size_t max_body_bytes = 1 << 20;          // JSON request bodies (specs, metric batches); larger: 413
  size_t max_artifact_bytes = size_t{4} << 30;  // one uploaded artifact (a checkpoint holds the replay
                                                // buffer); specs whose checkpoint would not fit are refused
  double header_timeout_s = 10;     // a request's line and headers must arrive within this time
  int http_threads = 64;            // requests handled at once (a connection holds a thread only while one
                                    // of its requests is handled: server/http_server.h)
  int max_connections = 4096;       // open connections on the API port (within the open-file limit)
  // Local workers report to a listener of their own (loopback, any free port), so that their heartbeats
  // never wait behind dashboard connections. "": workers use the API's address.
  std::string worker_listen = "127.0.0.1:0";
  bool allow_insecure_listen = false;  // serve beyond loopback without a token (refused unless set)
  double work_retention_s = 0;      // a finished job's work folder is deleted this long after it finished
                                    // (its checkpoint is among the artifacts); < 0: kept for ever
  double checkpoint_retention_s = 0;  // a succeeded job's checkpoint artifact is deleted this long after it
                                      // succeeded; < 0: kept until the experiment is deleted
  double max_job_memory_gib = 0;    // memory one job may ask for (replay buffer, networks); 0: half the RAM
  double min_free_disk_mib = 100;   // below this much free space on the data folder: degraded, no new attempts
  bool quiet = false;               // no request log (DATA/logs/requests.log, rotated at 16 MiB)
  std::string executor = "local";   // "local": worker processes here; "slurm": sbatch jobs (SlurmOptions)
  SlurmOptions slurm;

  // Reads a JSON config file {"listen": "127.0.0.1:8080", "data": ..., ...}; unknown keys are errors.
  Status MergeFile(const std::string& path);
  // Parses --flags (argv[1..]); "--help" returns an error carrying the usage text.
  Status MergeArgs(int argc, char** argv);
  Status Validate() const;
  static std::string Usage();
};

// Reads a token from the first line of a file (trailing blanks dropped); an empty one is an error.
Status ReadTokenFile(const std::string& path, std::string* token);

// Parses "HOST:PORT".
Status ParseListenAddress(const std::string& text, std::string* host, int* port);

}  // namespace socnav::server
