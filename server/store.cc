#include "server/store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <stdexcept>

namespace socnav::server {

namespace fs = std::filesystem;

namespace {

constexpr double kMaxStep = 9007199254740992.0;  // 2^53: every integer up to it is exact in a double

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS experiments(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  name TEXT NOT NULL,
  spec TEXT NOT NULL,
  created_at REAL NOT NULL,
  idempotency_key TEXT UNIQUE,
  body_hash TEXT,
  cancel_requested INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS jobs(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  experiment_id INTEGER NOT NULL REFERENCES experiments(id) ON DELETE CASCADE,
  kind TEXT NOT NULL,
  policies TEXT NOT NULL,
  seed INTEGER, layout TEXT, pedestrians INTEGER,
  spec TEXT NOT NULL,
  depends_on TEXT NOT NULL DEFAULT '[]',
  inputs TEXT NOT NULL DEFAULT '{}',
  state TEXT NOT NULL,
  attempts INTEGER NOT NULL DEFAULT 0,
  failures INTEGER NOT NULL DEFAULT 0,
  progress REAL NOT NULL DEFAULT 0,
  message TEXT NOT NULL DEFAULT '',
  lease TEXT NOT NULL DEFAULT '',
  lease_expires REAL NOT NULL DEFAULT 0,
  not_before REAL NOT NULL DEFAULT 0,
  pid INTEGER NOT NULL DEFAULT 0,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  weight REAL NOT NULL DEFAULT 1,
  started_at REAL, finished_at REAL,
  error TEXT NOT NULL DEFAULT '',
  result TEXT,
  slurm TEXT NOT NULL DEFAULT '[]');
CREATE INDEX IF NOT EXISTS jobs_by_experiment ON jobs(experiment_id);
CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs(state, not_before);
CREATE TABLE IF NOT EXISTS series(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  name TEXT NOT NULL,
  n INTEGER NOT NULL DEFAULT 0,
  next_seq INTEGER NOT NULL DEFAULT 0,
  min_step INTEGER, max_step INTEGER,
  lease TEXT NOT NULL DEFAULT '',
  skip_until INTEGER,
  UNIQUE(job_id, name));
CREATE TABLE IF NOT EXISTS metrics(
  series_id INTEGER NOT NULL,
  step INTEGER NOT NULL,
  seq INTEGER NOT NULL,
  value REAL NOT NULL,
  wall_time REAL NOT NULL,
  c_n INTEGER NOT NULL, c_step REAL NOT NULL, c_value REAL NOT NULL, c_wall REAL NOT NULL,
  PRIMARY KEY(series_id, step, seq)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS artifacts(
  job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  name TEXT NOT NULL,
  path TEXT NOT NULL,
  bytes INTEGER NOT NULL,
  created_at REAL NOT NULL,
  PRIMARY KEY(job_id, name));
CREATE TABLE IF NOT EXISTS episodes(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  artifact TEXT NOT NULL,
  UNIQUE(job_id, artifact));
)sql";

constexpr const char* kJobColumns =
    "id, experiment_id, kind, policies, seed, layout, pedestrians, spec, depends_on, inputs, state, attempts, "
    "failures, progress, message, lease, lease_expires, not_before, pid, cancel_requested, weight, started_at, "
    "finished_at, error, result, slurm";

JobRow ReadJob(const Stmt& s) {
  JobRow j;
  j.id = s.Int(0);
  j.experiment_id = s.Int(1);
  j.kind = s.Text(2);
  j.policies = Json::parse(s.Text(3));
  if (!s.IsNull(4)) j.seed = s.Int(4);
  if (!s.IsNull(5)) j.layout = s.Text(5);
  if (!s.IsNull(6)) j.pedestrians = s.Int(6);
  j.spec = Json::parse(s.Text(7));
  j.depends_on = Json::parse(s.Text(8)).get<std::vector<int64_t>>();
  j.inputs = Json::parse(s.Text(9));
  j.state = s.Text(10);
  j.attempts = static_cast<int>(s.Int(11));
  j.failures = static_cast<int>(s.Int(12));
  j.progress = s.Real(13);
  j.message = s.Text(14);
  j.lease = s.Text(15);
  j.lease_expires = s.Real(16);
  j.not_before = s.Real(17);
  j.pid = s.Int(18);
  j.cancel_requested = s.Int(19) != 0;
  j.weight = s.Real(20);
  if (!s.IsNull(21)) j.started_at = s.Real(21);
  if (!s.IsNull(22)) j.finished_at = s.Real(22);
  j.error = s.Text(23);
  if (!s.IsNull(24)) j.result = Json::parse(s.Text(24));
  j.slurm = Json::parse(s.Text(25));
  return j;
}

std::string Named(const char* prefix, int64_t id) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%s-%06lld", prefix, static_cast<long long>(id));
  return buf;
}

}  // namespace

std::string ExperimentName(int64_t id) { return Named("exp", id); }
std::string JobName(int64_t id) { return Named("job", id); }
std::string EpisodeName(int64_t id) { return Named("ep", id); }

std::optional<int64_t> ParseId(const std::string& text, const std::string& prefix) {
  std::string digits = text;
  if (digits.rfind(prefix + "-", 0) == 0) digits = digits.substr(prefix.size() + 1);
  if (digits.empty() || digits.size() > 15) return std::nullopt;
  for (char c : digits) {
    if (c < '0' || c > '9') return std::nullopt;
  }
  const int64_t id = std::stoll(digits);
  if (id <= 0) return std::nullopt;
  return id;
}

double Now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// A reader connection borrowed from the pool for one call.
class Store::ReaderLease {
 public:
  ReaderLease(Store& store, std::unique_ptr<Db> db) : store_(store), db_(std::move(db)) {}
  ReaderLease(ReaderLease&&) = default;
  ~ReaderLease() {
    if (!db_) return;
    std::lock_guard lock(store_.pool_mutex_);
    if (store_.readers_.size() < 32) store_.readers_.push_back(std::move(db_));
  }
  Db& operator*() { return *db_; }
  Db* operator->() { return db_.get(); }

 private:
  Store& store_;
  std::unique_ptr<Db> db_;
};

Store::ReaderLease Store::Reader() {
  {
    std::lock_guard lock(pool_mutex_);
    if (!readers_.empty()) {
      auto db = std::move(readers_.back());
      readers_.pop_back();
      return ReaderLease(*this, std::move(db));
    }
  }
  return ReaderLease(*this, std::make_unique<Db>(db_path_));
}

Store::Store(const std::string& data_dir, Access access)
    : data_dir_(fs::absolute(data_dir).lexically_normal().string()) {
  fs::create_directories(data_dir_);
  // O_CLOEXEC: workers must not inherit (and keep) the lock.
  const std::string lock_path = data_dir_ + "/socnav.lock";
  if (access == Access::kOwner) {
    lock_fd_ = open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ < 0) throw std::runtime_error("cannot open " + lock_path + ": " + std::strerror(errno));
    if (flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
      char buf[32] = {0};
      const ssize_t n = pread(lock_fd_, buf, sizeof buf - 1, 0);
      close(lock_fd_);
      lock_fd_ = -1;
      std::string holder = n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
      while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
      throw std::runtime_error("the data folder " + data_dir_ + " is in use by another socnavd" +
                               (holder.empty() ? "" : " (pid " + holder + ")"));
    }
    const std::string pid = std::to_string(getpid()) + "\n";
    if (ftruncate(lock_fd_, 0) == 0 && pwrite(lock_fd_, pid.data(), pid.size(), 0) < 0) {
      // The pid is only for the message a second daemon prints; the lock itself is held.
    }
  }
  fs::create_directories(data_dir_ + "/artifacts");
  fs::create_directories(data_dir_ + "/work");
  fs::create_directories(data_dir_ + "/logs");
  reserve_path_ = data_dir_ + "/reserve";
  if (access == Access::kOwner) RestoreReserve();
  db_path_ = data_dir_ + "/socnav.db";
  writer_ = std::make_unique<Db>(db_path_);
  writer_->Exec(kSchema);
  // Databases made before the Slurm executor lack its column.
  bool has_slurm = false;
  for (Stmt q(writer_->get(), "SELECT name FROM pragma_table_info('jobs')"); q.Step();) has_slurm |= q.Text(0) == "slurm";
  if (!has_slurm) writer_->Exec("ALTER TABLE jobs ADD COLUMN slurm TEXT NOT NULL DEFAULT '[]'");
  // Databases made before series remembered the attempt that last wrote them (lease, skip_until).
  bool has_lease = false;
  {
    Stmt cols(writer_->get(), "PRAGMA table_info(series)");
    while (cols.Step()) has_lease = has_lease || cols.Text(1) == "lease";
  }
  if (!has_lease) {
    writer_->Exec("ALTER TABLE series ADD COLUMN lease TEXT NOT NULL DEFAULT ''");
    writer_->Exec("ALTER TABLE series ADD COLUMN skip_until INTEGER");
  }
}

void Store::RecordFault(const std::string& what) {
  std::lock_guard lock(health_mutex_);
  ++health_.faults;
  health_.last_fault_at = Now();
  health_.last_fault = what;
}

bool Store::ReleaseReserve() {
  std::error_code ec;
  return fs::remove(reserve_path_, ec);
}

void Store::RestoreReserve() {
  std::error_code ec;
  if (fs::exists(reserve_path_, ec)) return;
  const std::string tmp = reserve_path_ + ".tmp";
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return;
  // Written, not only allocated: every file system then holds the blocks for it.
  const std::string zeros(1 << 20, '\0');
  bool ok = true;
  for (int64_t done = 0; ok && done < kReserveBytes; done += static_cast<int64_t>(zeros.size())) {
    ok = write(fd, zeros.data(), zeros.size()) == static_cast<ssize_t>(zeros.size());
  }
  ok = ok && fsync(fd) == 0;
  close(fd);
  if (ok) fs::rename(tmp, reserve_path_, ec);
  if (!ok || ec) fs::remove(tmp, ec);
}

Store::Health Store::GetHealth() {
  Health h;
  {
    std::lock_guard lock(health_mutex_);
    h = health_;
  }
  struct statvfs st {};
  if (statvfs(data_dir_.c_str(), &st) == 0) h.free_bytes = static_cast<int64_t>(st.f_bavail) * static_cast<int64_t>(st.f_frsize);
  return h;
}

Store::~Store() {
  if (lock_fd_ >= 0) close(lock_fd_);
}

std::string Store::ArtifactDir(int64_t job_id) const { return data_dir_ + "/artifacts/" + JobName(job_id); }
std::string Store::WorkDir(int64_t job_id) const { return data_dir_ + "/work/" + JobName(job_id); }
std::string Store::UploadDir() const { return data_dir_ + "/uploads"; }
std::string Store::LogPath(int64_t job_id) const { return data_dir_ + "/logs/" + JobName(job_id) + ".log"; }

CreateResult Store::CreateExperiment(const Json& spec, const Expansion& expansion, const std::string& key,
                                     const std::string& body_hash) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  if (!key.empty()) {
    Stmt q(db.get(), "SELECT id, body_hash FROM experiments WHERE idempotency_key = ?");
    q.Bind(1, key);
    if (q.Step()) {
      CreateResult r;
      r.id = q.Int(0);
      r.kind = q.Text(1) == body_hash ? CreateResult::kExisting : CreateResult::kKeyConflict;
      return r;
    }
  }
  Stmt ins(db.get(),
           "INSERT INTO experiments(name, spec, created_at, idempotency_key, body_hash) VALUES(?, ?, ?, ?, ?)");
  ins.Bind(1, spec.value("name", std::string()))
      .Bind(2, spec.dump())
      .Bind(3, Now())
      .Bind(4, key.empty() ? std::optional<std::string>() : std::optional<std::string>(key))
      .Bind(5, body_hash);
  ins.Exec();
  const int64_t exp_id = db.LastInsertId();
  std::vector<int64_t> ids;
  Stmt job(db.get(),
           "INSERT INTO jobs(experiment_id, kind, policies, seed, layout, pedestrians, spec, depends_on, inputs, "
           "state, weight) VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  for (const auto& j : expansion.jobs) {
    std::vector<int64_t> deps;
    for (int d : j.depends_on) deps.push_back(ids.at(d));
    Json inputs = Json::object();
    for (auto it = j.inputs.begin(); it != j.inputs.end(); ++it) {
      if (it.value().contains("job")) {
        inputs[it.key()] = {{"job", ids.at(it.value()["job"].get<int>())}, {"artifact", it.value()["artifact"]}};
      } else {
        inputs[it.key()] = it.value();  // {"model": name, "artifact": file}: served from the models folder
      }
    }
    job.Bind(1, exp_id).Bind(2, j.kind).Bind(3, Json(j.policies).dump());
    if (j.seed) job.Bind(4, static_cast<int64_t>(*j.seed)); else job.BindNull(4);
    job.Bind(5, j.layout);
    if (j.pedestrians) job.Bind(6, *j.pedestrians); else job.BindNull(6);
    job.Bind(7, j.spec.dump()).Bind(8, Json(deps).dump()).Bind(9, inputs.dump());
    job.Bind(10, deps.empty() ? "queued" : "pending").Bind(11, j.weight);
    job.Exec();
    ids.push_back(db.LastInsertId());
  }
  tx.Commit();
  return {CreateResult::kCreated, exp_id};
}

std::optional<std::pair<int64_t, std::string>> Store::FindByIdempotencyKey(const std::string& key) {
  auto db = Reader();
  Stmt q(db->get(), "SELECT id, body_hash FROM experiments WHERE idempotency_key = ?");
  q.Bind(1, key);
  if (!q.Step()) return std::nullopt;
  return std::make_pair(q.Int(0), q.Text(1));
}

std::optional<ExperimentRow> Store::GetExperiment(int64_t id) {
  auto db = Reader();
  Stmt q(db->get(), "SELECT id, name, spec, created_at, cancel_requested FROM experiments WHERE id = ?");
  q.Bind(1, id);
  if (!q.Step()) return std::nullopt;
  return ExperimentRow{q.Int(0), q.Text(1), Json::parse(q.Text(2)), q.Real(3), q.Int(4) != 0};
}

std::vector<ExperimentRow> Store::ListExperiments(int limit, int64_t before, bool with_spec) {
  auto db = Reader();
  Stmt q(db->get(),
         std::string("SELECT id, name, ") + (with_spec ? "spec" : "NULL") +
             ", created_at, cancel_requested FROM experiments WHERE id < ? ORDER BY id DESC LIMIT ?");
  q.Bind(1, before > 0 ? before : INT64_MAX).Bind(2, limit);
  std::vector<ExperimentRow> out;
  while (q.Step()) {
    out.push_back({q.Int(0), q.Text(1), with_spec ? Json::parse(q.Text(2)) : Json(), q.Real(3), q.Int(4) != 0});
  }
  return out;
}

std::map<int64_t, std::vector<JobStateTotals>> Store::JobTotals(int64_t first, int64_t last) {
  auto db = Reader();
  Stmt q(db->get(),
         "SELECT experiment_id, state, COUNT(*), SUM(weight), SUM(weight * MIN(MAX(progress, 0.0), 1.0)), "
         "MIN(started_at), MAX(finished_at) FROM jobs WHERE experiment_id BETWEEN ? AND ? "
         "GROUP BY experiment_id, state");
  q.Bind(1, first).Bind(2, last);
  std::map<int64_t, std::vector<JobStateTotals>> out;
  while (q.Step()) {
    JobStateTotals t;
    t.state = q.Text(1);
    t.n = q.Int(2);
    t.weight = q.Real(3);
    t.weighted_progress = q.Real(4);
    if (!q.IsNull(5)) t.first_started = q.Real(5);
    if (!q.IsNull(6)) t.last_finished = q.Real(6);
    out[q.Int(0)].push_back(std::move(t));
  }
  return out;
}

std::vector<JobRow> Store::ExperimentJobs(int64_t experiment_id) {
  auto db = Reader();
  Stmt q(db->get(), std::string("SELECT ") + kJobColumns + " FROM jobs WHERE experiment_id = ? ORDER BY id");
  q.Bind(1, experiment_id);
  std::vector<JobRow> out;
  while (q.Step()) out.push_back(ReadJob(q));
  return out;
}

bool Store::RequestCancel(int64_t experiment_id) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  Stmt e(db.get(), "UPDATE experiments SET cancel_requested = 1 WHERE id = ?");
  e.Bind(1, experiment_id).Exec();
  if (db.Changes() == 0) return false;
  const double now = Now();
  Stmt j(db.get(),
         "UPDATE jobs SET state = 'cancelled', finished_at = ?, error = 'cancelled' WHERE experiment_id = ? AND "
         "state IN ('pending', 'queued')");
  j.Bind(1, now).Bind(2, experiment_id).Exec();
  Stmt r(db.get(), "UPDATE jobs SET cancel_requested = 1 WHERE experiment_id = ? AND state = 'running'");
  r.Bind(1, experiment_id).Exec();
  tx.Commit();
  return true;
}

bool Store::RequestCancelJob(int64_t job_id) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  Stmt j(db.get(),
         "UPDATE jobs SET state = 'cancelled', finished_at = ?, error = 'cancelled' WHERE id = ? AND "
         "state IN ('pending', 'queued')");
  j.Bind(1, Now()).Bind(2, job_id).Exec();
  Stmt r(db.get(), "UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND state = 'running'");
  r.Bind(1, job_id).Exec();
  Stmt c(db.get(), "SELECT 1 FROM jobs WHERE id = ?");
  c.Bind(1, job_id);
  const bool exists = c.Step();
  c.Reset();
  tx.Commit();
  return exists;
}

void Store::DeleteExperiment(int64_t experiment_id) {
  std::vector<int64_t> jobs;
  {
    std::lock_guard lock(write_mutex_);
    Db& db = *writer_;
    Transaction tx(db);
    Stmt q(db.get(), "SELECT id FROM jobs WHERE experiment_id = ?");
    q.Bind(1, experiment_id);
    while (q.Step()) jobs.push_back(q.Int(0));
    q.Reset();
    for (int64_t id : jobs) {
      Stmt m(db.get(), "DELETE FROM metrics WHERE series_id IN (SELECT id FROM series WHERE job_id = ?)");
      m.Bind(1, id).Exec();
    }
    Stmt d(db.get(), "DELETE FROM experiments WHERE id = ?");
    d.Bind(1, experiment_id).Exec();
    tx.Commit();
  }
  std::error_code ec;
  for (int64_t id : jobs) {
    fs::remove_all(ArtifactDir(id), ec);
    fs::remove_all(WorkDir(id), ec);
    fs::remove(LogPath(id), ec);
  }
}

std::optional<JobRow> Store::GetJob(int64_t id) {
  auto db = Reader();
  Stmt q(db->get(), std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?");
  q.Bind(1, id);
  if (!q.Step()) return std::nullopt;
  return ReadJob(q);
}

std::vector<JobRow> Store::JobsInState(const std::string& state) {
  auto db = Reader();
  Stmt q(db->get(), std::string("SELECT ") + kJobColumns + " FROM jobs WHERE state = ? ORDER BY id");
  q.Bind(1, state);
  std::vector<JobRow> out;
  while (q.Step()) out.push_back(ReadJob(q));
  return out;
}

std::vector<ArtifactRow> Store::Artifacts(int64_t job_id) {
  auto db = Reader();
  Stmt q(db->get(), "SELECT name, path, bytes FROM artifacts WHERE job_id = ? ORDER BY name");
  q.Bind(1, job_id);
  std::vector<ArtifactRow> out;
  while (q.Step()) out.push_back({q.Text(0), q.Text(1), q.Int(2)});
  return out;
}

std::optional<ArtifactRow> Store::Artifact(int64_t job_id, const std::string& name) {
  auto db = Reader();
  Stmt q(db->get(), "SELECT name, path, bytes FROM artifacts WHERE job_id = ? AND name = ?");
  q.Bind(1, job_id).Bind(2, name);
  if (!q.Step()) return std::nullopt;
  return ArtifactRow{q.Text(0), q.Text(1), q.Int(2)};
}

std::vector<std::pair<int64_t, ArtifactRow>> Store::TakeSucceededCheckpoints(double finished_before) {
  const std::string which =
      " FROM jobs j JOIN artifacts a ON a.job_id = j.id AND a.name = 'checkpoint' WHERE j.state = 'succeeded' AND "
      "j.finished_at <= ?";
  {
    // The scheduler asks every sweep (every second at the default retention): the write lock only when there
    // is something to take.
    auto db = Reader();
    Stmt any(db->get(), "SELECT 1" + which + " LIMIT 1");
    any.Bind(1, finished_before);
    if (!any.Step()) return {};
  }
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  Stmt q(db.get(), "SELECT a.job_id, a.name, a.path, a.bytes" + which + " ORDER BY a.job_id");
  q.Bind(1, finished_before);
  std::vector<std::pair<int64_t, ArtifactRow>> out;
  while (q.Step()) out.push_back({q.Int(0), ArtifactRow{q.Text(1), q.Text(2), q.Int(3)}});
  q.Reset();
  Stmt d(db.get(), "DELETE FROM artifacts WHERE name = 'checkpoint' AND job_id IN (SELECT j.id" + which + ")");
  d.Bind(1, finished_before).Exec();
  tx.Commit();
  return out;
}

int Store::PromotePending() {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  Stmt q(db.get(), "SELECT id, depends_on FROM jobs WHERE state = 'pending'");
  std::vector<std::pair<int64_t, std::vector<int64_t>>> pending;
  while (q.Step()) pending.emplace_back(q.Int(0), Json::parse(q.Text(1)).get<std::vector<int64_t>>());
  q.Reset();
  int changed = 0;
  const double now = Now();
  Stmt st(db.get(), "SELECT state FROM jobs WHERE id = ?");
  Stmt up(db.get(), "UPDATE jobs SET state = ?, error = ?, finished_at = ? WHERE id = ?");
  for (const auto& [id, deps] : pending) {
    bool all_ok = true;
    std::string end_state, why;
    for (int64_t d : deps) {
      st.Bind(1, d);
      const std::string s = st.Step() ? st.Text(0) : std::string("failed");
      st.Reset();
      if (s != "succeeded") all_ok = false;
      if (s == "failed" || s == "cancelled") {
        end_state = s;
        why = "dependency " + JobName(d) + " " + s;
      }
    }
    if (!end_state.empty()) {
      up.Bind(1, end_state).Bind(2, why).Bind(3, now).Bind(4, id).Exec();
      ++changed;
    } else if (all_ok) {
      up.Bind(1, "queued").Bind(2, "").BindNull(3).Bind(4, id).Exec();
      ++changed;
    }
  }
  tx.Commit();
  return changed;
}

std::vector<JobRow> Store::ReadyJobs(int limit, double now) {
  auto db = Reader();
  Stmt q(db->get(), std::string("SELECT ") + kJobColumns +
                        " FROM jobs WHERE state = 'queued' AND not_before <= ? ORDER BY id LIMIT ?");
  q.Bind(1, now).Bind(2, limit);
  std::vector<JobRow> out;
  while (q.Step()) out.push_back(ReadJob(q));
  return out;
}

bool Store::StartAttempt(int64_t job_id, const std::string& lease, double lease_expires, double now) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Stmt up(db.get(),
          "UPDATE jobs SET state = 'running', attempts = attempts + 1, lease = ?, lease_expires = ?, pid = 0, "
          "started_at = COALESCE(started_at, ?), message = 'starting' WHERE id = ? AND state = 'queued'");
  up.Bind(1, lease).Bind(2, lease_expires).Bind(3, now).Bind(4, job_id).Exec();
  return db.Changes() > 0;
}

void Store::RecordSlurmJob(int64_t job_id, const Json& info) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  Stmt q(db.get(), "SELECT slurm, attempts FROM jobs WHERE id = ?");
  q.Bind(1, job_id);
  if (!q.Step()) return;
  Json list = Json::parse(q.Text(0));
  const int64_t attempts = q.Int(1);
  auto it = std::find_if(list.begin(), list.end(), [&](const Json& e) { return e.value("job_id", "") == info["job_id"]; });
  if (it == list.end()) {
    Json entry = info;
    entry["attempt"] = attempts;
    list.push_back(entry);
  } else {
    for (auto kv = info.begin(); kv != info.end(); ++kv) (*it)[kv.key()] = kv.value();
  }
  Stmt up(db.get(), "UPDATE jobs SET slurm = ? WHERE id = ?");
  up.Bind(1, list.dump()).Bind(2, job_id).Exec();
  tx.Commit();
}

void Store::SetPid(int64_t job_id, const std::string& lease, int64_t pid) {
  std::lock_guard lock(write_mutex_);
  Stmt up(writer_->get(), "UPDATE jobs SET pid = ? WHERE id = ? AND lease = ?");
  up.Bind(1, pid).Bind(2, job_id).Bind(3, lease).Exec();
}

std::string Store::EndAttemptWithoutResult(int64_t job_id, const std::string& lease, const std::string& reason,
                                           bool count_failure, int max_failures, double backoff_s, double now) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  Stmt q(db.get(), "SELECT state, failures, cancel_requested, lease FROM jobs WHERE id = ?");
  q.Bind(1, job_id);
  if (!q.Step()) return "";
  const std::string state = q.Text(0);
  const int failures = static_cast<int>(q.Int(1)) + (count_failure ? 1 : 0);
  const bool cancel = q.Int(2) != 0;
  const std::string current = q.Text(3);
  q.Reset();
  if (state != "running" || (!lease.empty() && current != lease)) return state;
  std::string next;
  double not_before = 0;
  if (cancel) {
    next = "cancelled";
  } else if (failures >= max_failures) {
    next = "failed";
  } else {
    next = "queued";
    not_before = count_failure ? now + backoff_s * std::pow(2.0, std::max(0, failures - 1)) : now;
  }
  Stmt up(db.get(),
          "UPDATE jobs SET state = ?, failures = ?, lease = '', pid = 0, not_before = ?, error = ?, "
          "message = ?, finished_at = ? WHERE id = ?");
  up.Bind(1, next).Bind(2, failures).Bind(3, not_before).Bind(4, reason);
  up.Bind(5, next == "queued" ? "retrying after: " + reason : reason);
  if (next == "queued") up.BindNull(6); else up.Bind(6, now);
  up.Bind(7, job_id).Exec();
  tx.Commit();
  return next;
}

bool Store::LeaseIsCurrent(Db& db, int64_t job_id, const std::string& lease) {
  Stmt q(db.get(), "SELECT 1 FROM jobs WHERE id = ? AND state = 'running' AND lease = ? AND lease <> ''");
  q.Bind(1, job_id).Bind(2, lease);
  return q.Step();
}

std::optional<JobRow> Store::Claim(int64_t job_id, const std::string& lease, const std::string& new_lease,
                                   double lease_expires, double now) {
  {
    std::lock_guard lock(write_mutex_);
    Db& db = *writer_;
    Transaction tx(db);
    Stmt q(db.get(), "SELECT state, lease FROM jobs WHERE id = ?");
    q.Bind(1, job_id);
    if (!q.Step()) return std::nullopt;
    const std::string state = q.Text(0), current = q.Text(1);
    q.Reset();
    if (state == "queued" && lease.empty()) {
      Stmt up(db.get(),
              "UPDATE jobs SET state = 'running', attempts = attempts + 1, lease = ?, lease_expires = ?, "
              "started_at = COALESCE(started_at, ?), pid = 0 WHERE id = ?");
      up.Bind(1, new_lease).Bind(2, lease_expires).Bind(3, now).Bind(4, job_id).Exec();
    } else if (state == "running" && !lease.empty() && lease == current) {
      Stmt up(db.get(), "UPDATE jobs SET lease_expires = ?, message = 'claimed' WHERE id = ?");
      up.Bind(1, lease_expires).Bind(2, job_id).Exec();
    } else {
      return std::nullopt;
    }
    tx.Commit();
  }
  return GetJob(job_id);
}

std::optional<JobRow> Store::Heartbeat(int64_t job_id, const std::string& lease, double progress,
                                       const std::string& message, double lease_expires) {
  {
    std::lock_guard lock(write_mutex_);
    Stmt up(writer_->get(),
            "UPDATE jobs SET lease_expires = ?, progress = ?, message = ? WHERE id = ? AND state = 'running' AND "
            "lease = ? AND lease <> ''");
    up.Bind(1, lease_expires).Bind(2, std::clamp(progress, 0.0, 1.0)).Bind(3, message).Bind(4, job_id);
    up.Bind(5, lease).Exec();
    if (writer_->Changes() == 0) return std::nullopt;
  }
  return GetJob(job_id);
}

void Store::InsertMetrics(Db& db, int64_t job_id, const std::string& lease, const Json& points) {
  if (!points.is_array()) throw std::invalid_argument("points: expected an array");
  // Group by series, keeping arrival order within a series.
  std::map<std::string, std::vector<std::array<double, 3>>> by_series;
  for (size_t i = 0; i < points.size(); ++i) {
    const Json& p = points[i];
    const std::string where = "points[" + std::to_string(i) + "]";
    if (!p.is_object() || !p.contains("series") || !p["series"].is_string() || !p.contains("step") ||
        !p["step"].is_number() || !p.contains("value") || !p["value"].is_number()) {
      throw std::invalid_argument(where + ": expected {\"series\": string, \"step\": number, \"value\": number, "
                                          "\"wall_time\": number}");
    }
    const double value = p["value"].get<double>();
    const double step = p["step"].get<double>();
    // Steps are stored as 64-bit integers: a step outside [0, 2^53] would wrap (1e30 became INT64_MIN).
    if (!(step >= 0 && step <= kMaxStep)) {
      throw std::invalid_argument(where + ".step: must be in [0, 2^53], got " + p["step"].dump());
    }
    const double wall = p.contains("wall_time") && p["wall_time"].is_number() ? p["wall_time"].get<double>() : 0.0;
    const std::string name = p["series"];
    if (name.empty() || name.size() > 100) throw std::invalid_argument(where + ".series: 1 to 100 characters");
    if (!std::isfinite(value)) continue;  // numerical trouble is the job's to count; a curve skips it
    by_series[name].push_back({std::floor(step), value, std::isfinite(wall) ? wall : 0.0});
  }
  Stmt find(db.get(), "SELECT id, n, next_seq, max_step, lease, skip_until FROM series WHERE job_id = ? AND name = ?");
  Stmt create(db.get(), "INSERT INTO series(job_id, name) VALUES(?, ?)");
  Stmt last(db.get(),
            "SELECT c_n, c_step, c_value, c_wall FROM metrics WHERE series_id = ? AND step < ? ORDER BY step DESC, "
            "seq DESC LIMIT 1");
  Stmt ins(db.get(),
           "INSERT INTO metrics(series_id, step, seq, value, wall_time, c_n, c_step, c_value, c_wall) "
           "VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?)");
  Stmt upd(db.get(),
           "UPDATE series SET n = n + ?, next_seq = ?, min_step = MIN(COALESCE(min_step, ?), ?), "
           "max_step = MAX(COALESCE(max_step, ?), ?) WHERE id = ?");
  for (auto& [name, pts] : by_series) {
    find.Bind(1, job_id).Bind(2, name);
    int64_t sid, seq;
    std::optional<int64_t> max_step;
    std::string series_lease;
    std::optional<int64_t> skip_until;
    if (find.Step()) {
      sid = find.Int(0);
      seq = find.Int(2);
      if (!find.IsNull(3)) max_step = find.Int(3);
      series_lease = find.Text(4);
      if (!find.IsNull(5)) skip_until = find.Int(5);
      find.Reset();
    } else {
      find.Reset();
      create.Bind(1, job_id).Bind(2, name).Exec();
      sid = db.LastInsertId();
      seq = 0;
    }
    std::stable_sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a[0] < b[0]; });
    if (!lease.empty() && lease != series_lease) {
      // The first batch of a new attempt in this series. An attempt resumed from a checkpoint repeats the
      // steps after it: what the earlier attempts stored up to their last step stays (it was acknowledged),
      // and this attempt's points up to that step are dropped instead of stored twice.
      skip_until = max_step;
      Stmt mark(db.get(), "UPDATE series SET lease = ?, skip_until = ? WHERE id = ?");
      mark.Bind(1, lease).Bind(3, sid);
      if (skip_until) mark.Bind(2, *skip_until); else mark.BindNull(2);
      mark.Exec();
    }
    if (skip_until) {
      pts.erase(std::remove_if(pts.begin(), pts.end(), [&](const auto& p) { return p[0] <= static_cast<double>(*skip_until); }),
                pts.end());
      if (pts.empty()) continue;
    }
    const int64_t first_step = static_cast<int64_t>(pts.front()[0]);
    const bool append = !max_step || first_step >= *max_step;
    // Running sums before the first new point.
    double cn = 0, cs = 0, cv = 0, cw = 0;
    last.Bind(1, sid).Bind(2, append ? first_step + 1 : first_step);
    if (last.Step()) {
      cn = static_cast<double>(last.Int(0));
      cs = last.Real(1);
      cv = last.Real(2);
      cw = last.Real(3);
    }
    last.Reset();
    int64_t min_s = first_step, max_s = first_step;
    for (const auto& pt : pts) {
      const int64_t step = static_cast<int64_t>(pt[0]);
      min_s = std::min(min_s, step);
      max_s = std::max(max_s, step);
      cn += 1;
      cs += pt[0];
      cv += pt[1];
      cw += pt[2];
      ins.Bind(1, sid).Bind(2, step).Bind(3, seq++).Bind(4, pt[1]).Bind(5, pt[2]);
      ins.Bind(6, static_cast<int64_t>(cn)).Bind(7, cs).Bind(8, cv).Bind(9, cw).Exec();
    }
    upd.Bind(1, static_cast<int64_t>(pts.size())).Bind(2, seq).Bind(3, min_s).Bind(4, min_s).Bind(5, max_s);
    upd.Bind(6, max_s).Bind(7, sid).Exec();
    if (!append) {
      // Points arrived behind the series' end (a retried attempt resumed from an older checkpoint): recompute
      // the running sums from the first new step on. Rare, and bounded by the points since the checkpoint.
      double rn = 0, rs = 0, rv = 0, rw = 0;
      last.Bind(1, sid).Bind(2, first_step);
      if (last.Step()) {
        rn = static_cast<double>(last.Int(0));
        rs = last.Real(1);
        rv = last.Real(2);
        rw = last.Real(3);
      }
      last.Reset();
      Stmt rows(db.get(),
                "SELECT step, seq, value, wall_time FROM metrics WHERE series_id = ? AND step >= ? ORDER BY step, seq");
      rows.Bind(1, sid).Bind(2, first_step);
      std::vector<std::array<double, 4>> tail;
      while (rows.Step()) tail.push_back({rows.Real(0), rows.Real(1), rows.Real(2), rows.Real(3)});
      rows.Reset();
      Stmt fix(db.get(),
               "UPDATE metrics SET c_n = ?, c_step = ?, c_value = ?, c_wall = ? WHERE series_id = ? AND step = ? "
               "AND seq = ?");
      for (const auto& r : tail) {
        rn += 1;
        rs += r[0];
        rv += r[2];
        rw += r[3];
        fix.Bind(1, static_cast<int64_t>(rn)).Bind(2, rs).Bind(3, rv).Bind(4, rw).Bind(5, sid);
        fix.Bind(6, static_cast<int64_t>(r[0])).Bind(7, static_cast<int64_t>(r[1])).Exec();
      }
    }
  }
}

bool Store::AddMetrics(int64_t job_id, const std::string& lease, const Json& points) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  if (!LeaseIsCurrent(db, job_id, lease)) return false;
  InsertMetrics(db, job_id, lease, points);
  tx.Commit();
  return true;
}

void Store::AddMetricsUnchecked(int64_t job_id, const Json& points) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  InsertMetrics(db, job_id, "", points);
  tx.Commit();
}

bool Store::AddArtifact(int64_t job_id, const std::string& lease, const std::string& name, const std::string& path,
                        int64_t bytes) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  if (!LeaseIsCurrent(db, job_id, lease)) return false;
  Stmt up(db.get(),
          "INSERT INTO artifacts(job_id, name, path, bytes, created_at) VALUES(?, ?, ?, ?, ?) "
          "ON CONFLICT(job_id, name) DO UPDATE SET path = excluded.path, bytes = excluded.bytes, "
          "created_at = excluded.created_at");
  up.Bind(1, job_id).Bind(2, name).Bind(3, path).Bind(4, bytes).Bind(5, Now()).Exec();
  if (name.rfind("episodes/", 0) == 0) {
    Stmt ep(db.get(), "INSERT OR IGNORE INTO episodes(job_id, artifact) VALUES(?, ?)");
    ep.Bind(1, job_id).Bind(2, name).Exec();
  }
  tx.Commit();
  return true;
}

std::optional<std::string> Store::Finish(int64_t job_id, const std::string& lease, const std::string& outcome,
                                         const Json& result, const std::string& error, double now) {
  std::lock_guard lock(write_mutex_);
  Db& db = *writer_;
  Transaction tx(db);
  if (!LeaseIsCurrent(db, job_id, lease)) return std::nullopt;
  Stmt q(db.get(), "SELECT cancel_requested FROM jobs WHERE id = ?");
  q.Bind(1, job_id);
  q.Step();
  const bool cancel = q.Int(0) != 0;
  q.Reset();
  std::string next;
  if (outcome == "succeeded") {
    next = "succeeded";
  } else if (outcome == "stopped") {
    next = cancel ? "cancelled" : "queued";
  } else {
    next = cancel ? "cancelled" : "failed";
  }
  Stmt up(db.get(),
          "UPDATE jobs SET state = ?, lease = '', pid = 0, result = ?, error = ?, finished_at = ?, progress = ?, "
          "message = ?, not_before = ? WHERE id = ?");
  up.Bind(1, next);
  if (result.is_null()) up.BindNull(2); else up.Bind(2, result.dump());
  up.Bind(3, error);
  if (next == "queued") up.BindNull(4); else up.Bind(4, now);
  if (next == "succeeded") up.Bind(5, 1.0); else up.Bind(5, 0.0);
  up.Bind(6, next == "queued" ? std::string("requeued: the worker stopped") : next);
  up.Bind(7, now).Bind(8, job_id).Exec();
  tx.Commit();
  return next;
}

std::optional<std::pair<int64_t, std::string>> Store::Episode(int64_t episode_id) {
  auto db = Reader();
  Stmt q(db->get(), "SELECT job_id, artifact FROM episodes WHERE id = ?");
  q.Bind(1, episode_id);
  if (!q.Step()) return std::nullopt;
  return std::make_pair(q.Int(0), q.Text(1));
}

std::vector<std::pair<int64_t, std::string>> Store::JobEpisodes(int64_t job_id) {
  auto db = Reader();
  Stmt q(db->get(), "SELECT id, artifact FROM episodes WHERE job_id = ? ORDER BY id");
  q.Bind(1, job_id);
  std::vector<std::pair<int64_t, std::string>> out;
  while (q.Step()) out.emplace_back(q.Int(0), q.Text(1));
  return out;
}

std::vector<SeriesInfo> Store::CurveSeries(int64_t experiment_id, const std::string& series_filter) {
  auto db = Reader();
  Stmt q(db->get(),
         "SELECT s.id, s.job_id, s.name, s.n, s.min_step, s.max_step FROM series s JOIN jobs j ON j.id = s.job_id "
         "WHERE j.experiment_id = ? AND j.kind = 'train' AND s.n > 0 ORDER BY s.job_id, s.name");
  q.Bind(1, experiment_id);
  std::vector<SeriesInfo> list;
  while (q.Step()) {
    if (!series_filter.empty() && q.Text(2) != series_filter) continue;
    list.push_back({q.Int(0), q.Int(1), q.Text(2), q.Int(3), q.Int(4), q.Int(5)});
  }
  return list;
}

std::vector<std::array<double, 3>> Store::SeriesCurve(const SeriesInfo& s, int max_points) {
  auto db = Reader();
  std::vector<std::array<double, 3>> points;
  if (s.n <= max_points) {
    Stmt all(db->get(), "SELECT step, value, wall_time FROM metrics WHERE series_id = ? ORDER BY step, seq");
    all.Bind(1, s.id);
    while (all.Step()) points.push_back({all.Real(0), all.Real(1), all.Real(2)});
    return points;
  }
  // Buckets of equal step width over [lo, hi]; each bucket's mean is a difference of running sums, read at
  // the last point before each bucket edge.
  Stmt before(db->get(),
              "SELECT c_n, c_step, c_value, c_wall FROM metrics WHERE series_id = ? AND step < ? ORDER BY step DESC, "
              "seq DESC LIMIT 1");
  const double span = static_cast<double>(s.max_step - s.min_step + 1);
  std::array<double, 4> prev{0, 0, 0, 0};
  for (int k = 1; k <= max_points; ++k) {
    std::array<double, 4> cur{0, 0, 0, 0};
    const int64_t edge = s.min_step + static_cast<int64_t>(std::ceil(span * k / max_points));
    before.Bind(1, s.id).Bind(2, edge);
    if (before.Step()) cur = {static_cast<double>(before.Int(0)), before.Real(1), before.Real(2), before.Real(3)};
    before.Reset();
    const double n = cur[0] - prev[0];
    if (n > 0) points.push_back({(cur[1] - prev[1]) / n, (cur[2] - prev[2]) / n, (cur[3] - prev[3]) / n});
    prev = cur;
  }
  return points;
}

std::vector<SeriesPoints> Store::Curves(int64_t experiment_id, int max_points, const std::string& series_filter) {
  std::vector<SeriesPoints> out;
  for (const SeriesInfo& s : CurveSeries(experiment_id, series_filter)) {
    out.push_back({s.job_id, s.name, SeriesCurve(s, max_points)});
  }
  return out;
}

std::vector<std::pair<std::string, int64_t>> Store::JobCountsByState() {
  auto db = Reader();
  Stmt q(db->get(), "SELECT state, COUNT(*) FROM jobs GROUP BY state");
  std::vector<std::pair<std::string, int64_t>> out;
  while (q.Step()) out.emplace_back(q.Text(0), q.Int(1));
  return out;
}

int64_t Store::MetricPointCount() {
  auto db = Reader();
  Stmt q(db->get(), "SELECT COALESCE(SUM(n), 0) FROM series");
  q.Step();
  return q.Int(0);
}

int64_t Store::ExperimentCount() {
  auto db = Reader();
  Stmt q(db->get(), "SELECT COUNT(*) FROM experiments");
  q.Step();
  return q.Int(0);
}

}  // namespace socnav::server
