// Store: the daemon's durable state in one SQLite file (DATA/socnav.db): experiments, jobs and their
// attempts' leases, metric series, artifacts and recorded episodes.
//
// Every mutating call is one transaction on the single writer connection (serialised by a mutex); a call
// that returned has committed with synchronous=FULL, so what the API acknowledged survives a SIGKILL of the
// daemon or a power cut. Reads go through a pool of reader connections and never wait for the writer (WAL).
// All methods are thread-safe. Times are seconds since the Unix epoch (wall clock: leases survive a restart).
//
// Metric series keep running sums (count, step, value, wall time) in every row, in step order, so that the
// mean of any step range is the difference of two rows found by index: downsampling a series to N points
// costs N index look-ups, whatever the number of stored points.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/spec.h"
#include "server/sqlite.h"

namespace socnav::server {

std::string ExperimentName(int64_t id);  // "exp-000001"
std::string JobName(int64_t id);         // "job-000003"
std::string EpisodeName(int64_t id);     // "ep-000012"
// Parses "exp-000001" (prefix given) or "1"; nullopt when malformed.
std::optional<int64_t> ParseId(const std::string& text, const std::string& prefix);

double Now();

struct JobRow {
  int64_t id = 0;
  int64_t experiment_id = 0;
  std::string kind;
  Json policies = Json::array();
  std::optional<int64_t> seed;
  std::optional<std::string> layout;
  std::optional<int64_t> pedestrians;
  Json spec;
  std::vector<int64_t> depends_on;
  Json inputs = Json::object();  // pointer -> {"job": id, "artifact": name}
  std::string state;             // pending | queued | running | succeeded | failed | cancelled
  int attempts = 0;              // attempts started
  int failures = 0;              // attempts lost to a crash or an expired lease
  double progress = 0;
  std::string message;
  std::string lease;             // current attempt's lease token (running only)
  double lease_expires = 0;
  double not_before = 0;         // earliest start (retry backoff)
  int64_t pid = 0;               // local worker process (group leader), 0 if none
  bool cancel_requested = false;
  double weight = 1;
  std::optional<double> started_at, finished_at;
  std::string error;
  Json result;                   // null until an eval job succeeded
  // Slurm executor: one entry per attempt that was a Slurm job, oldest first:
  // {"attempt", "job_id" (Slurm's, a string), "state", "reason", "node"}.
  Json slurm = Json::array();
};

// The jobs of one experiment in one state, summed.
struct JobStateTotals {
  std::string state;
  int64_t n = 0;
  double weight = 0;             // sum of weights
  double weighted_progress = 0;  // sum of weight x progress clamped to [0, 1]
  std::optional<double> first_started, last_finished;
};

struct ExperimentRow {
  int64_t id = 0;
  std::string name;
  Json spec;
  double created_at = 0;
  bool cancel_requested = false;
};

struct ArtifactRow {
  std::string name;
  std::string path;  // absolute file path
  int64_t bytes = 0;
};

struct CreateResult {
  enum Kind { kCreated, kExisting, kKeyConflict } kind = kCreated;
  int64_t id = 0;
};

// One stored metric series: what identifies its contents (n and max_step grow with every point stored).
struct SeriesInfo {
  int64_t id = 0;
  int64_t job_id = 0;
  std::string name;
  int64_t n = 0;
  int64_t min_step = 0, max_step = 0;
};

struct SeriesPoints {
  int64_t job_id;
  std::string name;
  std::vector<std::array<double, 3>> points;  // [step, value, wall_time]
};

class Store {
 public:
  // Opens or creates DATA/socnav.db. Throws SqliteError when the file cannot be opened, and
  // std::runtime_error when another process holds the folder (an exclusive lock on DATA/socnav.lock, held
  // for the Store's life): two daemons on one folder would take each other's jobs and stop each other's
  // workers.
  // kReader (tools that read a live daemon's folder, e.g. socnav-report) takes no lock; it must not be used
  // to run jobs.
  enum class Access { kOwner, kReader };
  explicit Store(const std::string& data_dir, Access access = Access::kOwner);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  const std::string& data_dir() const { return data_dir_; }
  std::string ArtifactDir(int64_t job_id) const;  // DATA/artifacts/job-000001
  std::string WorkDir(int64_t job_id) const;      // DATA/work/job-000001 (a local worker's checkpoints)
  std::string UploadDir() const;                  // DATA/uploads (artifact bodies being received)
  std::string LogPath(int64_t job_id) const;      // DATA/logs/job-000001.log

  // Stores the experiment and its jobs in one transaction. With an idempotency key already used: the same
  // body hash gives kExisting with its id, another gives kKeyConflict.
  CreateResult CreateExperiment(const Json& spec, const Expansion& expansion, const std::string& idempotency_key,
                                const std::string& body_hash);
  // (experiment id, body hash) stored under an idempotency key.
  std::optional<std::pair<int64_t, std::string>> FindByIdempotencyKey(const std::string& key);
  std::optional<ExperimentRow> GetExperiment(int64_t id);
  // Newest first, ids below `before` (0: from the newest).
  // `with_spec` false: the rows' spec stays null (a list page shows no specs and need not parse them).
  std::vector<ExperimentRow> ListExperiments(int limit, int64_t before, bool with_spec = true);
  // The jobs of experiments first..last (ids), summed by experiment and state: what a list page needs of
  // them, in one query instead of every job row of every experiment.
  std::map<int64_t, std::vector<JobStateTotals>> JobTotals(int64_t first, int64_t last);
  std::vector<JobRow> ExperimentJobs(int64_t experiment_id);
  // Marks the experiment cancelled: pending and queued jobs become cancelled; running ones get
  // cancel_requested (the scheduler stops their workers). Returns false when there is no such experiment.
  bool RequestCancel(int64_t experiment_id);
  bool RequestCancelJob(int64_t job_id);
  // Deletes a finished experiment with its jobs, metrics, artifacts and episodes (the files too).
  void DeleteExperiment(int64_t experiment_id);

  std::optional<JobRow> GetJob(int64_t id);
  std::vector<JobRow> JobsInState(const std::string& state);
  std::vector<ArtifactRow> Artifacts(int64_t job_id);
  std::optional<ArtifactRow> Artifact(int64_t job_id, const std::string& name);
  // Forgets the `checkpoint` artifacts of the jobs that succeeded at or before `finished_before` and returns
  // them with their jobs' ids; the caller deletes the files. (A succeeded job is never resumed: its
  // checkpoint, mostly replay buffer, is dead weight.)
  std::vector<std::pair<int64_t, ArtifactRow>> TakeSucceededCheckpoints(double finished_before);

  // Scheduler transitions. Promote: pending jobs whose dependencies all succeeded become queued, those with
  // a failed or cancelled dependency end the same way. Returns the number of jobs changed.
  int PromotePending();
  // Queued jobs ready to start (not_before <= now), oldest first.
  std::vector<JobRow> ReadyJobs(int limit, double now);
  // queued -> running with a new attempt and lease; false if the job was no longer queued.
  bool StartAttempt(int64_t job_id, const std::string& lease, double lease_expires, double now);
  void SetPid(int64_t job_id, const std::string& lease, int64_t pid);
  // Adds or updates (matched by info["job_id"]) the job's entry in JobRow::slurm; a new entry gets the
  // job's current attempt number.
  void RecordSlurmJob(int64_t job_id, const Json& info);
  // The current attempt ended without a result. `count_failure`: a crash or an expired lease (counts against
  // max_failures; the job fails when reached), otherwise (daemon restart, worker asked to stop) the job is
  // simply requeued. A cancel_requested job becomes cancelled. Returns the new state.
  std::string EndAttemptWithoutResult(int64_t job_id, const std::string& lease, const std::string& reason,
                                      bool count_failure, int max_failures, double backoff_s, double now);

  // Worker calls, checked against the job's current lease: false (409 for the API) when it is not current.
  // Claim: a queued job starts a new attempt with `new_lease`; a running one is claimed with its own lease.
  std::optional<JobRow> Claim(int64_t job_id, const std::string& lease, const std::string& new_lease,
                              double lease_expires, double now);
  // Renews the lease; returns the job (for cancel_requested) or nullopt when the lease is not current.
  std::optional<JobRow> Heartbeat(int64_t job_id, const std::string& lease, double progress,
                                  const std::string& message, double lease_expires);
  // Stores a batch of points {"series", "step", "value", "wall_time"}; false if the lease is not current.
  // Throws std::invalid_argument on a malformed point (nothing stored).
  bool AddMetrics(int64_t job_id, const std::string& lease, const Json& points);
  bool AddArtifact(int64_t job_id, const std::string& lease, const std::string& name, const std::string& path,
                   int64_t bytes);
  // Ends the attempt: "succeeded" (with the job's result, null for train jobs), "failed" (error), "stopped"
  // (the job honoured a stop request: cancelled if cancel was requested, else requeued).
  std::optional<std::string> Finish(int64_t job_id, const std::string& lease, const std::string& outcome,
                                    const Json& result, const std::string& error, double now);

  // Episodes recorded by an eval job (artifacts episodes/...), registered when the artifact arrives.
  std::optional<std::pair<int64_t, std::string>> Episode(int64_t episode_id);  // (job, artifact name)
  std::vector<std::pair<int64_t, std::string>> JobEpisodes(int64_t job_id);    // (episode id, artifact)

  // Training curves of the experiment's train jobs, each series downsampled to at most max_points bucket
  // means. `series_filter` empty: all series.
  std::vector<SeriesPoints> Curves(int64_t experiment_id, int max_points, const std::string& series_filter);
  // The same in two steps, for callers that cache a series' curve until it grows: the experiment's non-empty
  // train-job series (ordered by job, then name), and one series downsampled.
  std::vector<SeriesInfo> CurveSeries(int64_t experiment_id, const std::string& series_filter);
  std::vector<std::array<double, 3>> SeriesCurve(const SeriesInfo& series, int max_points);

  // For /metrics: job counts by state, stored metric points, experiments.
  std::vector<std::pair<std::string, int64_t>> JobCountsByState();
  int64_t MetricPointCount();
  int64_t ExperimentCount();

  // Faults of the data folder: a database or file write that failed (disk full, I/O error). Callers that
  // catch one record it here; /healthz and /metrics report it. Thread-safe.
  void RecordFault(const std::string& what);
  struct Health {
    int64_t faults = 0;        // recorded since the Store opened
    double last_fault_at = 0;  // Now() of the last one; 0: none
    std::string last_fault;
    int64_t free_bytes = -1;   // available on the data folder's file system; -1: unknown
  };
  // DATA/reserve: space kept back (kReserveBytes) for the writes that record job states, so that a full disk
  // cannot leave a job "running" with no worker. ReleaseReserve deletes it (true if it was there), to be called
  // when such a write failed; RestoreReserve makes it again (best effort) once the disk has space.
  static constexpr int64_t kReserveBytes = 4 << 20;
  bool ReleaseReserve();
  void RestoreReserve();
  Health GetHealth();

  // Bulk load for benchmarks: appends points to a job's series without a lease check.
  void AddMetricsUnchecked(int64_t job_id, const Json& points);

 private:
  class ReaderLease;
  ReaderLease Reader();
  bool LeaseIsCurrent(Db& db, int64_t job_id, const std::string& lease);
  void InsertMetrics(Db& db, int64_t job_id, const std::string& lease, const Json& points);

  std::string data_dir_;
  std::string db_path_;
  int lock_fd_ = -1;
  std::string reserve_path_;
  std::mutex health_mutex_;
  Health health_;
  std::mutex write_mutex_;
  std::unique_ptr<Db> writer_;
  std::mutex pool_mutex_;
  std::vector<std::unique_ptr<Db>> readers_;
};

}  // namespace socnav::server
