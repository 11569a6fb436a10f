// Eigen (through layout.h) must come before httplib.h: <resolv.h> defines a macro `_res` that breaks Eigen.
#include "core/layout/layout.h"
#include "server/api.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "server/results.h"

namespace socnav::server {

namespace fs = std::filesystem;
using httplib::Request;
using httplib::Response;

namespace {

constexpr const char* kLeaseHeader = "X-Socnav-Lease";

std::string IsoTime(double t) {
  const std::time_t s = static_cast<std::time_t>(t);
  std::tm tm{};
  gmtime_r(&s, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

Json OptTime(const std::optional<double>& t) { return t ? Json(IsoTime(*t)) : Json(); }

void SendJson(Response& res, int status, const Json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

Json ErrorList(const std::vector<FieldError>& errors) {
  Json list = Json::array();
  for (const auto& e : errors) list.push_back({{"field", e.field}, {"message", e.message}});
  return list;
}

const char* Title(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 406: return "Not Acceptable";
    case 409: return "Conflict";
    case 413: return "Content Too Large";
    case 415: return "Unsupported Media Type";
    case 422: return "Unprocessable Content";
    case 500: return "Internal Server Error";
    case 503: return "Service Unavailable";
    default: return "Error";
  }
}

void Problem(Response& res, int status, const std::string& detail, const std::vector<FieldError>& errors = {}) {
  Json body = {{"type", "about:blank"}, {"title", Title(status)}, {"status", status}, {"detail", detail}};
  if (!errors.empty()) body["errors"] = ErrorList(errors);
  res.status = status;
  res.set_content(body.dump(), "application/problem+json");
}

bool IsFinished(const std::string& state) {
  return state == "succeeded" || state == "failed" || state == "cancelled";
}

// Experiment status and progress, derived from its jobs.
struct Summary {
  std::string status;
  double progress = 0;
  Json eta = nullptr;
  std::map<std::string, int> counts;
  std::optional<double> started_at, finished_at;
};

Summary Summarise(const ExperimentRow& e, const std::vector<JobRow>& jobs) {
  Summary s;
  double wsum = 0, wdone = 0;
  bool all_done = true, any_failed = false, any_cancelled = false, any_started = false;
  for (const auto& j : jobs) {
    ++s.counts[j.state];
    const bool done = IsFinished(j.state);
    all_done = all_done && done;
    any_failed = any_failed || j.state == "failed";
    any_cancelled = any_cancelled || j.state == "cancelled";
    any_started = any_started || j.state == "running" || j.state == "succeeded";
    wsum += j.weight;
    wdone += j.weight * (done ? 1.0 : (j.state == "running" ? std::clamp(j.progress, 0.0, 1.0) : 0.0));
    if (j.started_at && (!s.started_at || *j.started_at < *s.started_at)) s.started_at = j.started_at;
    if (j.finished_at && (!s.finished_at || *j.finished_at > *s.finished_at)) s.finished_at = j.finished_at;
  }
  s.progress = wsum > 0 ? wdone / wsum : 1.0;
  if (all_done) {
    s.status = any_failed ? "failed" : (any_cancelled || e.cancel_requested) ? "cancelled" : "succeeded";
    s.progress = 1.0;
    s.eta = 0.0;
  } else {
    s.status = any_started ? "running" : "queued";
    s.finished_at.reset();
    if (s.started_at && s.progress > 0.005) {
      const double elapsed = Now() - *s.started_at;
      s.eta = std::round(elapsed * (1.0 - s.progress) / s.progress * 10.0) / 10.0;
    }
  }
  return s;
}

Json JobBrief(const JobRow& j) {
  Json deps = Json::array();
  for (int64_t d : j.depends_on) deps.push_back(JobName(d));
  return {{"id", JobName(j.id)},
          {"kind", j.kind},
          {"policy", j.policies.empty() ? Json() : j.policies[0]},
          {"policies", j.policies},
          {"seed", j.seed ? Json(*j.seed) : Json()},
          {"layout", j.layout ? Json(*j.layout) : Json()},
          {"pedestrians", j.pedestrians ? Json(*j.pedestrians) : Json()},
          {"state", j.state},
          {"attempts", j.attempts},
          {"failures", j.failures},
          {"progress", IsFinished(j.state) && j.state == "succeeded" ? 1.0 : j.progress},
          {"message", j.message},
          {"depends_on", deps}};
}

Json ExperimentJson(const ExperimentRow& e, const std::vector<JobRow>& jobs, bool full) {
  const Summary s = Summarise(e, jobs);
  Json out = {{"id", ExperimentName(e.id)},
              {"name", e.name},
              {"status", s.status},
              {"created_at", IsoTime(e.created_at)},
              {"started_at", OptTime(s.started_at)},
              {"finished_at", OptTime(s.finished_at)},
              {"progress", std::round(s.progress * 10000.0) / 10000.0},
              {"eta_seconds", s.eta},
              {"cancel_requested", e.cancel_requested},
              {"job_counts", s.counts},
              {"url", "/v1/experiments/" + ExperimentName(e.id)}};
  if (full) {
    out["spec"] = e.spec;
    Json list = Json::array();
    for (const auto& j : jobs) list.push_back(JobBrief(j));
    out["jobs"] = list;
  }
  return out;
}

std::string ReadFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string MimeFor(const std::string& name) {
  auto ends = [&](const char* ext) {
    const std::string e = ext;
    return name.size() >= e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0;
  };
  if (ends(".json")) return "application/json";
  if (ends(".csv")) return "text/csv";
  if (ends(".txt") || ends(".log")) return "text/plain";
  return "application/octet-stream";
}

// Artifact names are relative paths of safe characters, never escaping the job's folder.
bool ValidArtifactName(const std::string& name) {
  if (name.empty() || name.size() > 200 || name.front() == '/' || name.back() == '/') return false;
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' || c == '/')) return false;
  }
  std::stringstream ss(name);
  std::string part;
  while (std::getline(ss, part, '/')) {
    if (part.empty() || part == "." || part == "..") return false;
  }
  return true;
}

bool IsMutating(const std::string& method) { return method != "GET" && method != "HEAD" && method != "OPTIONS"; }

bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char d = 0;
  for (size_t i = 0; i < a.size(); ++i) d |= static_cast<unsigned char>(a[i] ^ b[i]);
  return d == 0;
}

class Routes {
 public:
  explicit Routes(Service& s) : s_(s) {}

  void Register(httplib::Server& http);

 private:
  // Parses a JSON body of a route that takes one; false after answering with a problem.
  bool ParseBody(const Request& req, Response& res, Json* out) {
    if (req.body.size() > s_.options.max_body_bytes) {
      Problem(res, 413, "request body over " + std::to_string(s_.options.max_body_bytes) + " bytes");
      return false;
    }
    try {
      *out = Json::parse(req.body.empty() ? std::string("{}") : req.body);
    } catch (const Json::parse_error& e) {
      Problem(res, 400, "the body is not valid JSON", {{"$", e.what()}});
      return false;
    }
    return true;
  }

  std::optional<ExperimentRow> FindExperiment(const Request& req, Response& res) {
    auto id = ParseId(req.matches[1], "exp");
    std::optional<ExperimentRow> e;
    if (id) e = s_.store->GetExperiment(*id);
    if (!e) Problem(res, 404, "no experiment " + std::string(req.matches[1]));
    return e;
  }
  std::optional<JobRow> FindJob(const Request& req, Response& res) {
    auto id = ParseId(req.matches[1], "job");
    std::optional<JobRow> j;
    if (id) j = s_.store->GetJob(*id);
    if (!j) Problem(res, 404, "no job " + std::string(req.matches[1]));
    return j;
  }
  static std::string Lease(const Request& req) { return req.get_header_value(kLeaseHeader); }
  static void StaleLease(Response& res, const JobRow& job) {
    Problem(res, 409, JobName(job.id) + " is " + job.state + " and not leased to this worker (attempt superseded)");
  }

  void SubmitExperiment(const Request& req, Response& res);
  void ExperimentDetail(const Request& req, Response& res);
  void ListExperiments(const Request& req, Response& res);
  void JobDetail(const Request& req, Response& res);
  void Claim(const Request& req, Response& res);
  void UploadArtifact(const Request& req, Response& res, const httplib::ContentReader& reader);
  void Result(const Request& req, Response& res);
  void PrometheusMetrics(const Request& req, Response& res);

  Service& s_;
};

void Routes::SubmitExperiment(const Request& req, Response& res) {
  Json spec;
  if (!ParseBody(req, res, &spec)) return;
  const std::string key = req.get_header_value("Idempotency-Key");
  if (key.size() > 200) {
    Problem(res, 400, "Idempotency-Key is longer than 200 characters");
    return;
  }
  const std::string hash = BodyHash(spec.dump());
  std::shared_ptr<std::mutex> key_lock;
  std::unique_lock<std::mutex> held;
  if (!key.empty()) {
    {
      std::lock_guard lock(s_.keys_mutex);
      auto& weak = s_.key_locks[key];
      key_lock = weak.lock();
      if (!key_lock) weak = key_lock = std::make_shared<std::mutex>();
      for (auto it = s_.key_locks.begin(); it != s_.key_locks.end();) {
        it = it->second.expired() ? s_.key_locks.erase(it) : std::next(it);
      }
    }
    held = std::unique_lock(*key_lock);
    // A retry of a stored submit answers at once, without validating again.
    if (auto existing = s_.store->FindByIdempotencyKey(key)) {
      if (existing->second != hash) {
        Problem(res, 422, "Idempotency-Key \"" + key + "\" was used for a different experiment " +
                              ExperimentName(existing->first));
        return;
      }
      auto e = s_.store->GetExperiment(existing->first);
      res.set_header("Location", "/v1/experiments/" + ExperimentName(existing->first));
      SendJson(res, 200, ExperimentJson(*e, s_.store->ExperimentJobs(existing->first), true));
      return;
    }
  }
  std::vector<FieldError> errors = ValidateExperiment(spec, s_.catalog);
  if (errors.empty()) {
    const Expansion expansion = Expand(spec, s_.catalog);
    errors = ValidateJobs(expansion, [&](const Json& job) { return s_.validator->Validate(job); });
    if (errors.empty()) {
      const CreateResult r = s_.store->CreateExperiment(spec, expansion, key, hash);
      if (r.kind == CreateResult::kKeyConflict) {
        Problem(res, 422, "Idempotency-Key \"" + key + "\" was used for a different experiment");
        return;
      }
      auto e = s_.store->GetExperiment(r.id);
      res.set_header("Location", "/v1/experiments/" + ExperimentName(r.id));
      SendJson(res, r.kind == CreateResult::kCreated ? 201 : 200, ExperimentJson(*e, s_.store->ExperimentJobs(r.id), true));
      s_.scheduler->Wake();
      return;
    }
  }
  Problem(res, 422,
          std::to_string(errors.size()) + " field" + (errors.size() == 1 ? "" : "s") +
              " of the experiment spec are invalid; nothing was stored",
          errors);
}

void Routes::ListExperiments(const Request& req, Response& res) {
  int limit = 50;
  int64_t before = 0;
  if (req.has_param("limit")) {
    try {
      limit = std::stoi(req.get_param_value("limit"));
    } catch (...) {
      limit = -1;
    }
    if (limit < 1 || limit > 200) {
      Problem(res, 400, "limit must be an integer in [1, 200]", {{"limit", "must be an integer in [1, 200]"}});
      return;
    }
  }
  if (req.has_param("cursor") && !req.get_param_value("cursor").empty()) {
    auto c = ParseId(req.get_param_value("cursor"), "exp");
    if (!c) {
      Problem(res, 400, "malformed cursor", {{"cursor", "expected a next_cursor value from a previous page"}});
      return;
    }
    before = *c;
  }
  Json items = Json::array();
  const auto rows = s_.store->ListExperiments(limit, before);
  for (const auto& e : rows) items.push_back(ExperimentJson(e, s_.store->ExperimentJobs(e.id), false));
  Json next = static_cast<int>(rows.size()) == limit && !rows.empty() ? Json(ExperimentName(rows.back().id)) : Json();
  SendJson(res, 200, {{"items", items}, {"next_cursor", next}});
}

void Routes::ExperimentDetail(const Request& req, Response& res) {
  auto e = FindExperiment(req, res);
  if (!e) return;
  SendJson(res, 200, ExperimentJson(*e, s_.store->ExperimentJobs(e->id), true));
}

void Routes::JobDetail(const Request& req, Response& res) {
  auto j = FindJob(req, res);
  if (!j) return;
  Json out = JobBrief(*j);
  out["experiment"] = ExperimentName(j->experiment_id);
  out["spec"] = j->spec;
  out["started_at"] = OptTime(j->started_at);
  out["finished_at"] = OptTime(j->finished_at);
  out["error"] = j->error.empty() ? Json() : Json(j->error);
  out["result"] = j->result;
  Json arts = Json::array();
  for (const auto& a : s_.store->Artifacts(j->id)) {
    arts.push_back({{"name", a.name}, {"url", "/v1/jobs/" + JobName(j->id) + "/artifacts/" + a.name}, {"bytes", a.bytes}});
  }
  out["artifacts"] = arts;
  Json eps = Json::array();
  for (const auto& [id, name] : s_.store->JobEpisodes(j->id)) {
    eps.push_back({{"id", EpisodeName(id)}, {"artifact", name}, {"url", "/v1/episodes/" + EpisodeName(id)}});
  }
  out["episodes"] = eps;
  out["log_url"] = "/v1/jobs/" + JobName(j->id) + "/log";
  out["worker_pid"] = j->pid > 0 ? Json(j->pid) : Json();  // local executor only
  if (!j->slurm.empty()) out["slurm"] = j->slurm;           // Slurm executor: one entry per attempt
  SendJson(res, 200, out);
}

void Routes::Claim(const Request& req, Response& res) {
  auto j = FindJob(req, res);
  if (!j) return;
  const std::string lease = Lease(req);
  const double now = Now();
  const std::string new_lease = lease.empty() ? BodyHash(JobName(j->id) + std::to_string(now) +
                                                         std::to_string(reinterpret_cast<uintptr_t>(&req)))
                                              : lease;
  auto claimed = s_.store->Claim(j->id, lease, new_lease, now + s_.options.lease_timeout_s, now);
  if (!claimed) {
    StaleLease(res, *j);
    return;
  }
  Json inputs = Json::array();
  for (auto it = claimed->inputs.begin(); it != claimed->inputs.end(); ++it) {
    const std::string name = it.value()["artifact"];
    const std::string url = it.value().contains("model")
                                ? "/v1/models/" + it.value()["model"].get<std::string>() + "/" + name
                                : "/v1/jobs/" + JobName(it.value()["job"].get<int64_t>()) + "/artifacts/" + name;
    inputs.push_back({{"pointer", it.key()}, {"name", name}, {"url", url}});
  }
  Json restore = Json::array();
  for (const auto& a : s_.store->Artifacts(j->id)) {
    if (a.name.rfind("checkpoint", 0) == 0) {
      restore.push_back({{"name", a.name}, {"bytes", a.bytes}, {"url", "/v1/jobs/" + JobName(j->id) + "/artifacts/" + a.name}});
    }
  }
  std::ofstream(s_.store->LogPath(j->id), std::ios::app)
      << "socnavd: " << JobName(j->id) << " attempt " << claimed->attempts << " claimed"
      << (restore.empty() ? "" : ", resuming from its checkpoint") << "\n";
  SendJson(res, 200,
           {{"job", JobName(j->id)},
            {"lease", claimed->lease},
            {"attempt", claimed->attempts},
            {"spec", claimed->spec},
            {"inputs", inputs},
            {"restore", restore},
            {"lease_timeout_s", s_.options.lease_timeout_s},
            {"heartbeat_interval_s", std::max(0.2, s_.options.lease_timeout_s / 5.0)}});
}

void Routes::UploadArtifact(const Request& req, Response& res, const httplib::ContentReader& reader) {
  auto j = FindJob(req, res);
  if (!j) return;
  const std::string name = req.matches[2];
  if (!ValidArtifactName(name)) {
    Problem(res, 400, "bad artifact name", {{"name", "letters, digits, . _ - and / between parts only"}});
    return;
  }
  const std::string lease = Lease(req);
  if (j->state != "running" || lease.empty() || lease != j->lease) {
    StaleLease(res, *j);
    return;
  }
  const std::string dir = s_.store->ArtifactDir(j->id);
  const std::string path = dir + "/" + name;
  const std::string tmp = path + ".part-" + lease;
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  int64_t bytes = 0;
  bool too_big = false;
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    reader([&](const char* data, size_t len) {
      bytes += static_cast<int64_t>(len);
      if (static_cast<size_t>(bytes) > s_.options.max_artifact_bytes) {
        too_big = true;
        return false;
      }
      out.write(data, static_cast<std::streamsize>(len));
      return static_cast<bool>(out);
    });
    out.flush();
    if (!out || too_big) {
      fs::remove(tmp, ec);
      if (too_big) {
        Problem(res, 413, "artifact over " + std::to_string(s_.options.max_artifact_bytes) + " bytes");
      } else {
        Problem(res, 500, "cannot write artifact " + name);
      }
      return;
    }
  }
  // Make the file durable before the database says it exists.
  if (FILE* f = std::fopen(tmp.c_str(), "rb")) {
    fsync(fileno(f));
    std::fclose(f);
  }
  fs::rename(tmp, path, ec);
  if (ec || !s_.store->AddArtifact(j->id, lease, name, path, bytes)) {
    if (ec) {
      Problem(res, 500, "cannot store artifact " + name + ": " + ec.message());
    } else {
      StaleLease(res, *j);
    }
    return;
  }
  SendJson(res, 201, {{"name", name}, {"bytes", bytes}, {"url", "/v1/jobs/" + JobName(j->id) + "/artifacts/" + name}});
}

void Routes::Result(const Request& req, Response& res) {
  auto j = FindJob(req, res);
  if (!j) return;
  Json body;
  if (!ParseBody(req, res, &body)) return;
  const std::string outcome = body.value("outcome", "");
  if (outcome != "succeeded" && outcome != "failed" && outcome != "stopped") {
    Problem(res, 422, "outcome must be succeeded, failed or stopped", {{"outcome", "succeeded | failed | stopped"}});
    return;
  }
  Json result = body.value("result", Json());
  if (outcome == "succeeded" && j->kind == "eval" && !result.is_object()) {
    if (auto a = s_.store->Artifact(j->id, "result.json")) {
      try {
        result = Json::parse(ReadFile(a->path));
      } catch (...) {
      }
    }
    if (!result.is_object()) {
      Problem(res, 422, "an eval job's result must carry its result table", {{"result", "required for eval jobs"}});
      return;
    }
  }
  std::string error = body.value("error", "");
  if (error.size() > 10000) error.resize(10000);
  auto next = s_.store->Finish(j->id, Lease(req), outcome, result, error, Now());
  if (!next) {
    StaleLease(res, *j);
    return;
  }
  std::ofstream(s_.store->LogPath(j->id), std::ios::app)
      << "socnavd: worker reported " << outcome << (error.empty() ? "" : ": " + error) << " -> " << *next << "\n";
  s_.scheduler->Wake();
  SendJson(res, 200, {{"state", *next}});
}

void Routes::PrometheusMetrics(const Request&, Response& res) {
  std::ostringstream os;
  std::map<std::string, int64_t> counts;
  for (const char* s : {"pending", "queued", "running", "succeeded", "failed", "cancelled"}) counts[s] = 0;
  for (const auto& [state, n] : s_.store->JobCountsByState()) counts[state] = n;
  os << "# HELP socnav_queue_depth Jobs waiting to run (queued, plus pending on dependencies).\n"
     << "# TYPE socnav_queue_depth gauge\n"
     << "socnav_queue_depth " << counts["queued"] + counts["pending"] << "\n"
     << "# HELP socnav_jobs_running Jobs with a running attempt.\n# TYPE socnav_jobs_running gauge\n"
     << "socnav_jobs_running " << counts["running"] << "\n"
     << "# HELP socnav_jobs Jobs by state.\n# TYPE socnav_jobs gauge\n";
  for (const auto& [state, n] : counts) os << "socnav_jobs{state=\"" << state << "\"} " << n << "\n";
  os << "# HELP socnav_job_outcomes_total Finished jobs by outcome.\n# TYPE socnav_job_outcomes_total counter\n";
  for (const char* s : {"succeeded", "failed", "cancelled"}) {
    os << "socnav_job_outcomes_total{outcome=\"" << s << "\"} " << counts[s] << "\n";
  }
  const auto& c = s_.scheduler->counters();
  os << "# HELP socnav_attempts_started_total Worker attempts started since the daemon started.\n"
     << "# TYPE socnav_attempts_started_total counter\nsocnav_attempts_started_total " << c.attempts_started << "\n"
     << "# HELP socnav_attempts_lost_total Attempts lost to worker crashes or expired leases.\n"
     << "# TYPE socnav_attempts_lost_total counter\nsocnav_attempts_lost_total " << c.attempts_lost << "\n"
     << "# HELP socnav_workers_running Workers the executor runs (local processes or Slurm jobs).\n"
     << "# TYPE socnav_workers_running gauge\nsocnav_workers_running " << s_.scheduler->running() << "\n"
     << "# HELP socnav_executor_up 1 when the executor can start workers (the Slurm controller answers).\n"
     << "# TYPE socnav_executor_up gauge\nsocnav_executor_up{executor=\"" << s_.scheduler->executor().Name()
     << "\"} " << (s_.scheduler->executor().Health().empty() ? 1 : 0) << "\n"
     << "# HELP socnav_experiments Stored experiments.\n# TYPE socnav_experiments gauge\n"
     << "socnav_experiments " << s_.store->ExperimentCount() << "\n"
     << "# HELP socnav_metric_points Stored metric points.\n# TYPE socnav_metric_points gauge\n"
     << "socnav_metric_points " << s_.store->MetricPointCount() << "\n"
     << "# HELP socnav_uptime_seconds Seconds since the daemon started.\n# TYPE socnav_uptime_seconds gauge\n"
     << "socnav_uptime_seconds " << Now() - s_.started_at << "\n"
     << "# HELP socnav_http_responses_total HTTP responses by status code.\n"
     << "# TYPE socnav_http_responses_total counter\n";
  {
    std::lock_guard lock(s_.counters_mutex);
    for (const auto& [code, n] : s_.responses_by_status) {
      os << "socnav_http_responses_total{code=\"" << code << "\"} " << n << "\n";
    }
  }
  res.set_content(os.str(), "text/plain; version=0.0.4");
}

void Routes::Register(httplib::Server& http) {
  const std::string id = R"(([A-Za-z0-9-]+))";
  http.Get("/healthz", [this](const Request&, Response& res) {
    const Executor& ex = s_.scheduler->executor();
    const std::string problem = ex.Health();
    Json executor = {{"kind", ex.Name()}, {"ok", problem.empty()}};
    if (!problem.empty()) executor["error"] = problem;
    SendJson(res, problem.empty() ? 200 : 503, {{"status", problem.empty() ? "ok" : "degraded"}, {"executor", executor}});
  });
  http.Get("/metrics", [this](const Request& q, Response& r) { PrometheusMetrics(q, r); });
  http.Get("/v1/openapi.json", [](const Request&, Response& res) {
    res.set_content(OpenApiDocument(), "application/json");
  });

  http.Post("/v1/experiments", [this](const Request& q, Response& r) { SubmitExperiment(q, r); });
  http.Get("/v1/experiments", [this](const Request& q, Response& r) { ListExperiments(q, r); });
  http.Get("/v1/experiments/" + id, [this](const Request& q, Response& r) { ExperimentDetail(q, r); });
  http.Post("/v1/experiments/" + id + "/cancel", [this](const Request& q, Response& res) {
    auto e = FindExperiment(q, res);
    if (!e) return;
    s_.store->RequestCancel(e->id);
    s_.scheduler->Wake();
    SendJson(res, 202, ExperimentJson(*s_.store->GetExperiment(e->id), s_.store->ExperimentJobs(e->id), true));
  });
  http.Delete("/v1/experiments/" + id, [this](const Request& q, Response& res) {
    auto e = FindExperiment(q, res);
    if (!e) return;
    const auto jobs = s_.store->ExperimentJobs(e->id);
    if (!std::all_of(jobs.begin(), jobs.end(), [](const JobRow& j) { return IsFinished(j.state); })) {
      Problem(res, 409, ExperimentName(e->id) + " is not finished; cancel it first");
      return;
    }
    s_.store->DeleteExperiment(e->id);
    res.status = 204;
  });
  http.Get("/v1/experiments/" + id + "/results", [this](const Request& q, Response& res) {
    auto e = FindExperiment(q, res);
    if (!e) return;
    const Json table = ResultsTable(*s_.store, *e, s_.store->ExperimentJobs(e->id));
    const std::string accept = q.get_header_value("Accept");
    if (accept.find("text/csv") != std::string::npos || q.get_param_value("format") == "csv") {
      res.set_content(ResultsCsv(table), "text/csv");
    } else {
      SendJson(res, 200, table);
    }
  });
  // The reproduction ledger (docs/reproduction-method.md) over ?experiments=exp-1,exp-2, or every experiment.
  http.Get("/v1/report", [this](const Request& q, Response& res) {
    auto stored = StoredExperiments(*s_.store, q.get_param_value("experiments"), "socnavd");
    if (!stored.ok()) {
      const std::string& m = stored.status().message();
      Problem(res, m.rfind("no experiment", 0) == 0 ? 404 : 400, m, {{"experiments", m}});
      return;
    }
    static const auto paper = report::ParsePaperTable(report::BundledPaperTable());
    if (!paper.ok()) throw std::runtime_error(paper.status().message());
    const Json rep = report::BuildReport(*paper, *stored);
    if (q.get_header_value("Accept").find("text/markdown") != std::string::npos ||
        q.get_param_value("format") == "markdown") {
      res.set_content(report::RenderMarkdown(rep), "text/markdown; charset=utf-8");
    } else {
      SendJson(res, 200, rep);
    }
  });
  http.Get("/v1/experiments/" + id + "/curves", [this](const Request& q, Response& res) {
    auto e = FindExperiment(q, res);
    if (!e) return;
    int points = 500;
    if (q.has_param("points")) {
      try {
        points = std::stoi(q.get_param_value("points"));
      } catch (...) {
        points = 0;
      }
      if (points < 2 || points > 5000) {
        Problem(res, 400, "points must be an integer in [2, 5000]", {{"points", "must be an integer in [2, 5000]"}});
        return;
      }
    }
    SendJson(res, 200, CurvesJson(*s_.store, *e, s_.store->ExperimentJobs(e->id), points, q.get_param_value("series")));
  });

  http.Get("/v1/jobs/" + id, [this](const Request& q, Response& r) { JobDetail(q, r); });
  http.Post("/v1/jobs/" + id + "/cancel", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    s_.store->RequestCancelJob(j->id);
    s_.scheduler->Wake();
    SendJson(res, 202, JobBrief(*s_.store->GetJob(j->id)));
  });
  http.Get("/v1/jobs/" + id + "/log", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    res.set_content(ReadFile(s_.store->LogPath(j->id)), "text/plain; charset=utf-8");
  });
  http.Get("/v1/jobs/" + id + "/artifacts/(.+)", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    auto a = s_.store->Artifact(j->id, q.matches[2]);
    if (!a) {
      Problem(res, 404, JobName(j->id) + " has no artifact " + std::string(q.matches[2]));
      return;
    }
    const std::string path = a->path;
    const size_t size = static_cast<size_t>(a->bytes);
    res.set_content_provider(size, MimeFor(a->name), [path](size_t offset, size_t length, httplib::DataSink& sink) {
      std::ifstream f(path, std::ios::binary);
      f.seekg(static_cast<std::streamoff>(offset));
      std::vector<char> buf(std::min<size_t>(length, 1 << 16));
      f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
      const auto n = f.gcount();
      if (n <= 0) return false;
      sink.write(buf.data(), static_cast<size_t>(n));
      return true;
    });
  });

  // Worker calls (X-Socnav-Lease names the attempt).
  http.Post("/v1/jobs/" + id + "/claim", [this](const Request& q, Response& r) { Claim(q, r); });
  http.Post("/v1/jobs/" + id + "/heartbeat", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    Json body;
    if (!ParseBody(q, res, &body)) return;
    const double progress = body.value("progress", 0.0);
    std::string message = body.value("message", "");
    if (message.size() > 500) message.resize(500);
    auto after = s_.store->Heartbeat(j->id, Lease(q), progress, message, Now() + s_.options.lease_timeout_s);
    if (!after) {
      StaleLease(res, *j);
      return;
    }
    SendJson(res, 200, {{"cancel", after->cancel_requested}, {"lease_timeout_s", s_.options.lease_timeout_s}});
  });
  http.Post("/v1/jobs/" + id + "/metrics", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    Json body;
    if (!ParseBody(q, res, &body)) return;
    const Json points = body.is_array() ? body : body.value("points", Json());
    try {
      if (!s_.store->AddMetrics(j->id, Lease(q), points)) {
        StaleLease(res, *j);
        return;
      }
    } catch (const std::invalid_argument& e) {
      Problem(res, 400, "malformed metric batch; nothing stored", {{"points", e.what()}});
      return;
    }
    SendJson(res, 200, {{"stored", points.size()}});
  });
  http.Post("/v1/jobs/" + id + "/log", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    Json body;
    if (!ParseBody(q, res, &body)) return;
    if (j->state != "running" || Lease(q).empty() || Lease(q) != j->lease) {
      StaleLease(res, *j);
      return;
    }
    std::ofstream out(s_.store->LogPath(j->id), std::ios::app);
    for (const auto& line : body.value("lines", Json::array())) {
      if (line.is_string()) out << line.get<std::string>() << "\n";
    }
    res.status = 204;
  });
  http.Put("/v1/jobs/" + id + "/artifacts/(.+)",
           [this](const Request& q, Response& r, const httplib::ContentReader& reader) { UploadArtifact(q, r, reader); });
  http.Post("/v1/jobs/" + id + "/result", [this](const Request& q, Response& r) { Result(q, r); });

  // Exported policies (the models folder): the list, and each one's policy.json for evaluation jobs.
  http.Get("/v1/models", [this](const Request&, Response& res) {
    Json list = Json::array();
    for (const std::string& name : s_.catalog.models) {
      list.push_back({{"name", name}, {"url", "/v1/models/" + name + "/policy.json"}});
    }
    SendJson(res, 200, {{"models", list}});
  });
  http.Get("/v1/models/([A-Za-z0-9_.-]+)/policy.json", [this](const Request& q, Response& res) {
    const std::string name = q.matches[1];
    if (!s_.catalog.models.count(name)) {
      Problem(res, 404, "no model " + name + " in the models folder");
      return;
    }
    const std::string body = ReadFile(s_.options.models_dir + "/" + name + "/policy.json");
    if (body.empty()) {
      Problem(res, 503, "model " + name + ": its policy.json cannot be read now");
      return;
    }
    res.set_content(body, "application/json");
  });
  http.Get("/v1/layouts", [this](const Request&, Response& res) {
    Json items = Json::array();
    for (const auto& [name, info] : s_.layouts) items.push_back(info.summary);
    SendJson(res, 200, {{"items", items}});
  });
  http.Get("/v1/layouts/([A-Za-z0-9_.-]+)", [this](const Request& q, Response& res) {
    auto it = s_.layouts.find(q.matches[1]);
    if (it == s_.layouts.end()) {
      Problem(res, 404, "no layout " + std::string(q.matches[1]));
      return;
    }
    SendJson(res, 200, it->second.drawing);
  });
  http.Get("/v1/episodes/" + id, [this](const Request& q, Response& res) {
    auto eid = ParseId(q.matches[1], "ep");
    std::optional<std::pair<int64_t, std::string>> ep;
    if (eid) ep = s_.store->Episode(*eid);
    std::optional<ArtifactRow> a;
    if (ep) a = s_.store->Artifact(ep->first, ep->second);
    if (!a) {
      Problem(res, 404, "no episode " + std::string(q.matches[1]));
      return;
    }
    res.set_content(ReadFile(a->path), "application/json");
  });

  // Without a built dashboard, "/" says how to get one (the mount serves index.html when it exists).
  http.Get("/", [](const Request&, Response& res) {
    res.set_content(
        "<!doctype html><title>socnav</title><h1>socnavd</h1><p>The dashboard is not built (cd web && npm ci && "
        "npm run build). The API: <a href=\"/v1/experiments\">/v1/experiments</a>, <a "
        "href=\"/v1/openapi.json\">/v1/openapi.json</a>.</p>",
        "text/html");
  });
}

}  // namespace

void LoadModels(Service& service) {
  std::error_code ec;
  const std::string& dir = service.options.models_dir;
  if (dir.empty() || !fs::is_directory(dir, ec)) return;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    const bool plain = !name.empty() && name[0] != '.' &&
                       std::all_of(name.begin(), name.end(), [](char ch) {
                         return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.';
                       });
    if (plain && fs::is_regular_file(entry.path() / "policy.json", ec)) service.catalog.models.insert(name);
  }
}

void LoadLayouts(Service& service) {
  for (const char* set : {"T1", "T2", "T3", "T4"}) service.catalog.training_sets[set] = layout::TrainingSet(set);
  for (const std::string& name : layout::LayoutNames()) {
    auto l = layout::LoadNamed(name);
    if (!l.ok()) {
      std::cerr << "socnavd: layout " << name << " skipped: " << l.status().message() << "\n";
      continue;
    }
    const auto& L = **l;
    service.catalog.max_pedestrians[name] = L.max_pedestrians;
    LayoutInfo info;
    info.summary = {{"name", name},
                    {"description", L.description},
                    {"default_pedestrians", L.default_pedestrians},
                    {"max_pedestrians", L.max_pedestrians},
                    {"test", L.test},
                    {"url", "/v1/layouts/" + name}};
    info.drawing = layout::ToDrawingJson(L);
    service.layouts[name] = std::move(info);
  }
}

void RegisterRoutes(httplib::Server& http, Service& service) {
  auto* s = &service;
  http.set_payload_max_length(service.options.max_artifact_bytes);
  http.set_pre_routing_handler([s](const Request& req, Response& res) {
    if (IsMutating(req.method)) {
      if (!s->options.token.empty()) {
        const std::string auth = req.get_header_value("Authorization");
        if (!ConstantTimeEquals(auth, "Bearer " + s->options.token)) {
          res.set_header("WWW-Authenticate", "Bearer");
          Problem(res, 401, "this call needs \"Authorization: Bearer <token>\"");
          return httplib::Server::HandlerResponse::Handled;
        }
      }
      const bool upload = req.method == "PUT" && req.path.find("/artifacts/") != std::string::npos;
      const size_t cap = upload ? s->options.max_artifact_bytes : s->options.max_body_bytes;
      if (req.has_header("Content-Length")) {
        size_t length = 0;
        try {
          length = std::stoull(req.get_header_value("Content-Length"));
        } catch (...) {
        }
        if (length > cap) {
          Problem(res, 413, "request body of " + std::to_string(length) + " bytes is over the cap of " +
                                std::to_string(cap) + " bytes");
          res.set_header("Connection", "close");
          return httplib::Server::HandlerResponse::Handled;
        }
      }
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  http.set_error_handler([](const Request& req, Response& res) {
    if (!res.body.empty()) return;
    Problem(res, res.status, res.status == 404 ? "no route " + req.method + " " + req.path : Title(res.status));
  });
  http.set_exception_handler([](const Request& req, Response& res, std::exception_ptr ep) {
    std::string what = "unknown error";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    std::cerr << "socnavd: " << req.method << " " << req.path << ": " << what << "\n";
    Problem(res, 500, what);
  });
  const bool quiet = service.options.quiet;
  http.set_logger([s, quiet](const Request& req, const Response& res) {
    {
      std::lock_guard lock(s->counters_mutex);
      ++s->responses_by_status[res.status];
    }
    if (!quiet) std::cerr << "socnavd: " << req.method << " " << req.path << " " << res.status << "\n";
  });
  if (!service.options.static_dir.empty() && fs::is_directory(service.options.static_dir)) {
    http.set_mount_point("/ui", service.options.static_dir);
    http.set_mount_point("/", service.options.static_dir);
  }
  static std::vector<std::unique_ptr<Routes>> keep;  // handlers capture it; lives as long as the process
  keep.push_back(std::make_unique<Routes>(service));
  keep.back()->Register(http);
}

}  // namespace socnav::server
