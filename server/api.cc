// Eigen (through layout.h) must come before httplib.h: <resolv.h> defines a macro `_res` that breaks Eigen.
#include "core/layout/layout.h"
#include "core/layout/procedural.h"
#include "server/api.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <regex>
#include <sstream>

#include "core/base/job_sink.h"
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

// Serialises an answer. Strings that are not valid UTF-8 (a path or header echoed back, bytes a worker
// sent) are written with U+FFFD in place of the bad bytes: nlohmann::json would otherwise throw, and an
// exception outside a route handler ends the process.
std::string Dump(const Json& j) { return j.dump(-1, ' ', false, Json::error_handler_t::replace); }

void SendJson(Response& res, int status, const Json& body) {
  res.status = status;
  res.set_content(Dump(body), "application/json");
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
    case 408: return "Request Timeout";
    case 409: return "Conflict";
    case 410: return "Gone";
    case 413: return "Content Too Large";
    case 415: return "Unsupported Media Type";
    case 422: return "Unprocessable Content";
    case 500: return "Internal Server Error";
    case 503: return "Service Unavailable";
    case 507: return "Insufficient Storage";
    default: return "Error";
  }
}

void Problem(Response& res, int status, const std::string& detail, const std::vector<FieldError>& errors = {}) {
  Json body = {{"type", "about:blank"}, {"title", Title(status)}, {"status", status}, {"detail", detail}};
  if (!errors.empty()) body["errors"] = ErrorList(errors);
  res.status = status;
  res.set_content(Dump(body), "application/problem+json");
}

// A query parameter that must be an integer in [lo, hi] as a whole ("5x" is not 5).
std::optional<long> StrictInt(const std::string& text, long lo, long hi) {
  if (text.empty() || text.size() > 18) return std::nullopt;
  size_t i = text[0] == '-' ? 1 : 0;
  if (i == text.size()) return std::nullopt;
  for (size_t k = i; k < text.size(); ++k) {
    if (text[k] < '0' || text[k] > '9') return std::nullopt;
  }
  const long v = std::stol(text);
  if (v < lo || v > hi) return std::nullopt;
  return v;
}

// Header values the daemon stores or echoes (Idempotency-Key): visible ASCII only.
bool PrintableAscii(const std::string& s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return c >= 0x20 && c <= 0x7e; });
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

Summary Summarise(const std::vector<JobStateTotals>& totals) {
  Summary s;
  double wsum = 0, wdone = 0;
  bool all_done = true, any_failed = false, any_cancelled = false, any_started = false;
  for (const auto& t : totals) {
    if (t.n == 0) continue;
    s.counts[t.state] += static_cast<int>(t.n);
    const bool done = IsFinished(t.state);
    all_done = all_done && done;
    any_failed = any_failed || t.state == "failed";
    any_cancelled = any_cancelled || t.state == "cancelled";
    any_started = any_started || t.state == "running" || t.state == "succeeded";
    wsum += t.weight;
    wdone += done ? t.weight : (t.state == "running" ? t.weighted_progress : 0.0);
    if (t.first_started && (!s.started_at || *t.first_started < *s.started_at)) s.started_at = t.first_started;
    if (t.last_finished && (!s.finished_at || *t.last_finished > *s.finished_at)) s.finished_at = t.last_finished;
  }
  s.progress = wsum > 0 ? wdone / wsum : 1.0;
  if (all_done) {
    // A cancel that came after every job had finished changes nothing: the jobs say what happened.
    s.status = any_failed ? "failed" : any_cancelled ? "cancelled" : "succeeded";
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

// The same from the job rows (what Store::JobTotals sums in SQL).
Summary Summarise(const std::vector<JobRow>& jobs) {
  std::map<std::string, JobStateTotals> by_state;
  for (const auto& j : jobs) {
    JobStateTotals& t = by_state[j.state];
    t.state = j.state;
    ++t.n;
    t.weight += j.weight;
    t.weighted_progress += j.weight * std::clamp(j.progress, 0.0, 1.0);
    if (j.started_at && (!t.first_started || *j.started_at < *t.first_started)) t.first_started = j.started_at;
    if (j.finished_at && (!t.last_finished || *j.finished_at > *t.last_finished)) t.last_finished = j.finished_at;
  }
  std::vector<JobStateTotals> totals;
  for (auto& [state, t] : by_state) totals.push_back(std::move(t));
  return Summarise(totals);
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

Json ExperimentJson(const ExperimentRow& e, const Summary& s) {
  return {{"id", ExperimentName(e.id)},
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
}

Json ExperimentJson(const ExperimentRow& e, const std::vector<JobRow>& jobs, bool full) {
  Json out = ExperimentJson(e, Summarise(jobs));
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

  // Methods that have a route for `path` ("GET, HEAD"): a 404 for a path that exists under another
  // method is a 405 with this as its Allow header.
  std::string AllowedMethods(const std::string& path) const {
    std::string out;
    for (const auto& [method, pattern] : table_) {
      if (std::regex_match(path, pattern) && out.find(method) == std::string::npos) {
        out += (out.empty() ? "" : ", ") + method + (method == "GET" ? ", HEAD" : "");
      }
    }
    return out;
  }

 private:
  using Handler = httplib::Server::Handler;
  void Get(httplib::Server& http, const std::string& pattern, Handler h) {
    table_.emplace_back("GET", std::regex(pattern));
    http.Get(pattern, std::move(h));
  }
  void Post(httplib::Server& http, const std::string& pattern, Handler h) {
    table_.emplace_back("POST", std::regex(pattern));
    http.Post(pattern, std::move(h));
  }
  void Delete(httplib::Server& http, const std::string& pattern, Handler h) {
    table_.emplace_back("DELETE", std::regex(pattern));
    http.Delete(pattern, std::move(h));
  }
  void Put(httplib::Server& http, const std::string& pattern, httplib::Server::HandlerWithContentReader h) {
    table_.emplace_back("PUT", std::regex(pattern));
    http.Put(pattern, std::move(h));
  }
  std::vector<std::pair<std::string, std::regex>> table_;
  std::atomic<uint64_t> upload_seq_{0};  // names the uploads in flight apart (handlers run concurrently)

  // Parses a JSON body of a route that takes one; false after answering with a problem.
  bool ParseBody(const Request& req, Response& res, Json* out) {
    if (req.body.size() > s_.options.max_body_bytes) {
      Problem(res, 413, "request body over " + std::to_string(s_.options.max_body_bytes) + " bytes");
      return false;
    }
    if (JsonNestingDepth(req.body) > kMaxJsonDepth) {
      Problem(res, 400, "the body is nested deeper than " + std::to_string(kMaxJsonDepth) + " levels",
              {{"$", "at most " + std::to_string(kMaxJsonDepth) + " levels of [ and {"}});
      return false;
    }
    try {
      *out = Json::parse(req.body.empty() ? std::string("{}") : req.body);
    } catch (const Json::exception& e) {  // parse_error, and out_of_range for numbers like 1e400
      Problem(res, 400, "the body is not valid JSON", {{"$", e.what()}});
      return false;
    }
    return true;
  }
  // ParseBody for routes whose body is a JSON object.
  bool ParseObject(const Request& req, Response& res, Json* out) {
    if (!ParseBody(req, res, out)) return false;
    if (!out->is_object()) {
      Problem(res, 400, "the body must be a JSON object", {{"$", std::string("expected an object, got ") + out->type_name()}});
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
  // Cores one worker may use now (its training's second lane; docs/server.md): on Slurm what each job asks
  // for; here the machine's cores shared among the workers running on it, so a job alone gets them all.
  int WorkerCpus() const {
    if (s_.options.executor == "slurm") return s_.options.slurm.cpus_per_job;
    const int running = s_.scheduler ? std::max(1, s_.scheduler->running()) : 1;
    return std::max(1, MachineCores() / running);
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
  if (key.size() > 200 || !PrintableAscii(key)) {
    Problem(res, 400, "Idempotency-Key must be 1 to 200 visible ASCII characters",
            {{"Idempotency-Key", "1 to 200 characters in the range 0x20-0x7e"}});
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
  SpecLimits limits;
  limits.max_job_memory_bytes = s_.options.max_job_memory_gib > 0
                                    ? s_.options.max_job_memory_gib * 1073741824.0
                                    : static_cast<double>(sysconf(_SC_PHYS_PAGES)) * sysconf(_SC_PAGESIZE) / 2;
  limits.max_checkpoint_bytes = static_cast<double>(s_.options.max_artifact_bytes);
  // The models folder as it is now: a model exported after the daemon started is evaluated by name at once.
  LayoutCatalog catalog = s_.catalog;
  catalog.models = ScanModels(s_.options.models_dir);
  std::vector<FieldError> errors = ValidateExperiment(spec, catalog, limits);
  if (errors.empty()) {
    const Expansion expansion = Expand(spec, catalog);
    errors = ValidateJobs(expansion, [&](const Json& job) { return s_.validator->Validate(job); });
    if (errors.empty()) {
      AnnotateModels(s_.options.models_dir, &spec);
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
          std::to_string(errors.size()) +
              (errors.size() == 1 ? " field of the experiment spec is" : " fields of the experiment spec are") +
              " invalid; nothing was stored",
          errors);
}

void Routes::ListExperiments(const Request& req, Response& res) {
  int limit = 50;
  int64_t before = 0;
  if (req.has_param("limit")) {
    const auto v = StrictInt(req.get_param_value("limit"), 1, 200);
    if (!v) {
      Problem(res, 400, "limit must be an integer in [1, 200]", {{"limit", "must be an integer in [1, 200]"}});
      return;
    }
    limit = static_cast<int>(*v);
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
  const auto rows = s_.store->ListExperiments(limit, before, false);
  const auto totals = rows.empty() ? std::map<int64_t, std::vector<JobStateTotals>>()
                                   : s_.store->JobTotals(rows.back().id, rows.front().id);
  for (const auto& e : rows) {
    auto t = totals.find(e.id);
    items.push_back(ExperimentJson(e, Summarise(t == totals.end() ? std::vector<JobStateTotals>() : t->second)));
  }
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
  // Only the attempt's own secret claims it: the scheduler issues it with the attempt and hands it to the
  // worker it launches. Neither the user token nor a guess claims a job.
  const std::string lease = Lease(req);
  if (lease.empty()) {
    Problem(res, 401, "a claim needs the attempt's secret in " + std::string(kLeaseHeader));
    return;
  }
  const double now = Now();
  auto claimed = s_.store->Claim(j->id, lease, lease, now + s_.options.lease_timeout_s, now);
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
    std::error_code ec;
    if (a.name.rfind("checkpoint", 0) == 0 && fs::file_size(a.path, ec) == static_cast<uintmax_t>(a.bytes) && !ec) {
      restore.push_back({{"name", a.name}, {"bytes", a.bytes}, {"url", "/v1/jobs/" + JobName(j->id) + "/artifacts/" + a.name}});
    }
  }
  AppendJobLog(s_.store->LogPath(j->id), "socnavd: " + JobName(j->id) + " attempt " +
                                            std::to_string(claimed->attempts) + " claimed" +
                                            (restore.empty() ? "" : ", resuming from its checkpoint") + "\n");
  SendJson(res, 200,
           {{"job", JobName(j->id)},
            {"lease", claimed->lease},
            {"attempt", claimed->attempts},
            {"spec", claimed->spec},
            {"inputs", inputs},
            {"restore", restore},
            {"lease_timeout_s", s_.options.lease_timeout_s},
            {"max_artifact_bytes", s_.options.max_artifact_bytes},
            {"heartbeat_interval_s", std::max(0.2, s_.options.lease_timeout_s / 5.0)},
            {"cpus", WorkerCpus()}});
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
  // The body goes to the uploads folder (emptied at start-up) and is renamed into place once whole, so that a
  // cut-off upload leaves neither a truncated artifact nor a stray file beside the artifacts.
  const std::string uploads = s_.store->UploadDir();
  const std::string tmp = uploads + "/" + JobName(j->id) + "-" + lease + "-" + std::to_string(++upload_seq_);
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  fs::create_directories(uploads, ec);
  int64_t bytes = 0;
  bool too_big = false, whole = false;
  {
    // Close-on-exec ("e"): a worker or validator started meanwhile must not keep the file.
    std::FILE* out = std::fopen(tmp.c_str(), "wbe");
    int err = out == nullptr ? errno : 0;  // the first failure's
    whole = out != nullptr && reader([&](const char* data, size_t len) {
      bytes += static_cast<int64_t>(len);
      if (static_cast<size_t>(bytes) > s_.options.max_artifact_bytes) {
        too_big = true;
        return false;
      }
      if (std::fwrite(data, 1, len, out) == len) return true;
      err = errno != 0 ? errno : EIO;
      return false;
    });
    if (out != nullptr) {
      if (std::fflush(out) != 0 && err == 0) err = errno != 0 ? errno : EIO;
      if (std::fclose(out) != 0 && err == 0) err = errno != 0 ? errno : EIO;
    }
    if (err != 0 || too_big) {
      fs::remove(tmp, ec);
      if (too_big) {
        Problem(res, 413, "artifact over " + std::to_string(s_.options.max_artifact_bytes) + " bytes");
      } else {
        // Nothing was acknowledged: the worker retries, the attempt goes on or is lost visibly.
        const std::string what = "cannot write artifact " + name + " of " + JobName(j->id) + ": " + std::strerror(err);
        s_.store->RecordFault(what);
        Problem(res, err == ENOSPC ? 507 : 503, what);
      }
      return;
    }
  }
  if (!whole) {
    // The client went away (or the body ended early): nothing is stored, the artifact keeps its last whole
    // version.
    fs::remove(tmp, ec);
    Problem(res, 400, "upload of " + name + " cut off after " + std::to_string(bytes) + " bytes");
    return;
  }
  // Make the file durable before the database says it exists.
  if (FILE* f = std::fopen(tmp.c_str(), "rbe")) {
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
  if (!ParseObject(req, res, &body)) return;
  for (const char* key : {"outcome", "error"}) {
    if (body.contains(key) && !body[key].is_string()) {
      Problem(res, 400, "malformed result", {{key, "expected a string"}});
      return;
    }
  }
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
  // A job that fails while the data folder is short of space or failing writes may have failed for the disk's
  // sake (a checkpoint it could not write), not its own: the attempt is lost and retried (counted against
  // --max-failures; no attempt starts while the disk stays low) instead of failing the job for good.
  if (outcome == "failed" && j->state == "running" && j->lease == Lease(req) && !Lease(req).empty()) {
    const auto problems = HealthProblems(*s_.store, s_.options);
    if (!problems.empty()) {
      const std::string reason = "worker failed while the data folder was unhealthy (" + problems.front() +
                                 "): " + error + "; retried";
      const std::string next = s_.store->EndAttemptWithoutResult(j->id, j->lease, reason, true, s_.options.max_failures,
                                                                 s_.options.retry_backoff_s, Now());
      AppendJobLog(s_.store->LogPath(j->id), "socnavd: " + reason + " -> " + next + "\n");
      s_.scheduler->Wake();
      SendJson(res, 200, {{"state", next}});
      return;
    }
  }
  auto next = s_.store->Finish(j->id, Lease(req), outcome, result, error, Now());
  if (!next) {
    StaleLease(res, *j);
    return;
  }
  AppendJobLog(s_.store->LogPath(j->id),
               "socnavd: worker reported " + outcome + (error.empty() ? "" : ": " + error) + " -> " + *next + "\n");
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
     << "# HELP socnav_healthy 1 when /healthz says ok, 0 when degraded.\n# TYPE socnav_healthy gauge\n"
     << "socnav_healthy " << (HealthProblems(*s_.store, s_.options).empty() ? 1 : 0) << "\n"
     << "# HELP socnav_storage_faults_total Failed database or file writes (disk full, I/O errors).\n"
     << "# TYPE socnav_storage_faults_total counter\nsocnav_storage_faults_total " << s_.store->GetHealth().faults << "\n"
     << "# HELP socnav_data_free_bytes Free space on the data folder's file system.\n"
     << "# TYPE socnav_data_free_bytes gauge\nsocnav_data_free_bytes " << s_.store->GetHealth().free_bytes << "\n"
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
  Get(http, "/healthz", [this](const Request&, Response& res) {
    auto problems = HealthProblems(*s_.store, s_.options);
    const Executor& ex = s_.scheduler->executor();
    const std::string problem = ex.Health();
    Json executor = {{"kind", ex.Name()}, {"ok", problem.empty()}};
    if (!problem.empty()) {
      executor["error"] = problem;
      problems.push_back("executor: " + problem);
    }
    const auto h = s_.store->GetHealth();
    SendJson(res, problems.empty() ? 200 : 503,
             {{"status", problems.empty() ? "ok" : "degraded"},
              {"problems", problems},
              {"executor", executor},
              {"disk_free_bytes", h.free_bytes},
              {"storage_faults", h.faults}});
  });
  Get(http, "/metrics", [this](const Request& q, Response& r) { PrometheusMetrics(q, r); });
  Get(http, "/v1/openapi.json", [](const Request&, Response& res) {
    res.set_content(OpenApiDocument(), "application/json");
  });

  Post(http, "/v1/experiments", [this](const Request& q, Response& r) { SubmitExperiment(q, r); });
  Get(http, "/v1/experiments", [this](const Request& q, Response& r) { ListExperiments(q, r); });
  Get(http, "/v1/experiments/" + id, [this](const Request& q, Response& r) { ExperimentDetail(q, r); });
  Post(http, "/v1/experiments/" + id + "/cancel", [this](const Request& q, Response& res) {
    auto e = FindExperiment(q, res);
    if (!e) return;
    const auto jobs = s_.store->ExperimentJobs(e->id);
    if (std::all_of(jobs.begin(), jobs.end(), [](const JobRow& j) { return IsFinished(j.state); })) {
      Problem(res, 409, ExperimentName(e->id) + " has finished (" + Summarise(jobs).status + "); nothing to cancel");
      return;
    }
    s_.store->RequestCancel(e->id);
    s_.scheduler->Wake();
    SendJson(res, 202, ExperimentJson(*s_.store->GetExperiment(e->id), s_.store->ExperimentJobs(e->id), true));
  });
  Delete(http, "/v1/experiments/" + id, [this](const Request& q, Response& res) {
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
  Get(http, "/v1/experiments/" + id + "/results", [this](const Request& q, Response& res) {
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
  Get(http, "/v1/report", [this](const Request& q, Response& res) {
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
  Get(http, "/v1/experiments/" + id + "/curves", [this](const Request& q, Response& res) {
    auto e = FindExperiment(q, res);
    if (!e) return;
    int points = 500;
    if (q.has_param("points")) {
      const auto v = StrictInt(q.get_param_value("points"), 2, 5000);
      if (!v) {
        Problem(res, 400, "points must be an integer in [2, 5000]", {{"points", "must be an integer in [2, 5000]"}});
        return;
      }
      points = static_cast<int>(*v);
    }
    res.status = 200;
    res.set_content(CurvesBody(*s_.store, s_.curve_cache, *e, s_.store->ExperimentJobs(e->id), points,
                               q.get_param_value("series")),
                    "application/json");
  });

  Get(http, "/v1/jobs/" + id, [this](const Request& q, Response& r) { JobDetail(q, r); });
  Post(http, "/v1/jobs/" + id + "/cancel", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    if (IsFinished(j->state)) {
      Problem(res, 409, JobName(j->id) + " has finished (" + j->state + "); nothing to cancel");
      return;
    }
    s_.store->RequestCancelJob(j->id);
    s_.scheduler->Wake();
    SendJson(res, 202, JobBrief(*s_.store->GetJob(j->id)));
  });
  Get(http, "/v1/jobs/" + id + "/log", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    res.set_content(ReadJobLog(s_.store->LogPath(j->id)), "text/plain; charset=utf-8");
  });
  Get(http, "/v1/jobs/" + id + "/artifacts/(.+)", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    auto a = s_.store->Artifact(j->id, q.matches[2]);
    if (!a) {
      Problem(res, 404, JobName(j->id) + " has no artifact " + std::string(q.matches[2]));
      return;
    }
    // The file is opened before the answer starts: a file that is gone (or no longer the size the store
    // recorded) is an error the client sees, never a 200 with a Content-Length and missing bytes.
    auto file = std::make_shared<std::ifstream>(a->path, std::ios::binary);
    std::error_code ec;
    const auto on_disk = fs::file_size(a->path, ec);
    if (!*file || ec || on_disk != static_cast<uintmax_t>(a->bytes)) {
      std::cerr << "socnavd: artifact " << a->path << " is missing or truncated on disk\n";
      Problem(res, 410, JobName(j->id) + ": the file of artifact " + a->name + " is missing or damaged on disk");
      return;
    }
    const size_t size = static_cast<size_t>(a->bytes);
    res.set_content_provider(size, MimeFor(a->name), [file](size_t offset, size_t length, httplib::DataSink& sink) {
      file->seekg(static_cast<std::streamoff>(offset));
      std::vector<char> buf(std::min<size_t>(length, 1 << 16));
      file->read(buf.data(), static_cast<std::streamsize>(buf.size()));
      const auto n = file->gcount();
      if (n <= 0) return false;  // cut short: cpp-httplib closes the connection, the client sees the error
      sink.write(buf.data(), static_cast<size_t>(n));
      return true;
    });
  });

  // Worker calls (X-Socnav-Lease names the attempt).
  Post(http, "/v1/jobs/" + id + "/claim", [this](const Request& q, Response& r) { Claim(q, r); });
  Post(http, "/v1/jobs/" + id + "/heartbeat", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    Json body;
    if (!ParseObject(q, res, &body)) return;
    std::vector<FieldError> errors;
    double progress = 0;
    std::string message;
    if (body.contains("progress")) {
      if (body["progress"].is_number() && std::isfinite(body["progress"].get<double>())) {
        progress = body["progress"].get<double>();
      } else {
        errors.push_back({"progress", "expected a number in [0, 1]"});
      }
    }
    if (body.contains("message")) {
      if (body["message"].is_string()) message = body["message"].get<std::string>();
      else errors.push_back({"message", "expected a string"});
    }
    if (!errors.empty()) {
      Problem(res, 400, "malformed heartbeat", errors);
      return;
    }
    if (message.size() > 500) message.resize(500);
    auto after = s_.store->Heartbeat(j->id, Lease(q), progress, message, Now() + s_.options.lease_timeout_s);
    if (!after) {
      StaleLease(res, *j);
      return;
    }
    SendJson(res, 200, {{"cancel", after->cancel_requested},
                        {"lease_timeout_s", s_.options.lease_timeout_s},
                        {"cpus", WorkerCpus()}});
  });
  Post(http, "/v1/jobs/" + id + "/metrics", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    Json body;
    if (!ParseBody(q, res, &body)) return;
    const Json points = body.is_array() ? body : body.is_object() ? body.value("points", Json()) : Json();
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
  Post(http, "/v1/jobs/" + id + "/log", [this](const Request& q, Response& res) {
    auto j = FindJob(q, res);
    if (!j) return;
    Json body;
    if (!ParseObject(q, res, &body)) return;
    if (body.contains("lines") && !body["lines"].is_array()) {
      Problem(res, 400, "malformed log batch", {{"lines", "expected a list of strings"}});
      return;
    }
    if (j->state != "running" || Lease(q).empty() || Lease(q) != j->lease) {
      StaleLease(res, *j);
      return;
    }
    std::string text;
    for (const auto& line : body.value("lines", Json::array())) {
      if (line.is_string()) text += line.get<std::string>() + "\n";
    }
    AppendJobLog(s_.store->LogPath(j->id), text);
    res.status = 204;
  });
  Put(http, "/v1/jobs/" + id + "/artifacts/(.+)",
           [this](const Request& q, Response& r, const httplib::ContentReader& reader) { UploadArtifact(q, r, reader); });
  Post(http, "/v1/jobs/" + id + "/result", [this](const Request& q, Response& r) { Result(q, r); });

  // Exported policies (the models folder): the list, and each one's policy.json for evaluation jobs.
  Get(http, "/v1/models", [this](const Request&, Response& res) {
    Json list = Json::array();
    for (const std::string& name : ScanModels(s_.options.models_dir)) {
      list.push_back({{"name", name}, {"url", "/v1/models/" + name + "/policy.json"}});
    }
    SendJson(res, 200, {{"models", list}});
  });
  Get(http, "/v1/models/([A-Za-z0-9_.-]+)/policy.json", [this](const Request& q, Response& res) {
    const std::string name = q.matches[1];
    if (!IsModel(s_.options.models_dir, name)) {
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
  Get(http, "/v1/layouts", [this](const Request&, Response& res) {
    Json items = Json::array();
    for (const auto& [name, info] : s_.layouts) items.push_back(info.summary);
    SendJson(res, 200, {{"items", items}});
  });
  Get(http, "/v1/layouts/([A-Za-z0-9_.-]+)", [this](const Request& q, Response& res) {
    const std::string name = q.matches[1];
    auto it = s_.layouts.find(name);
    if (it != s_.layouts.end()) {
      SendJson(res, 200, it->second.drawing);
      return;
    }
    // A procedural layout (episodes name them PROC-<seed>): generated for the answer (10-50 ms), not kept.
    if (uint64_t seed = 0; layout::ParseProcName(name, &seed)) {
      auto generated = layout::GenerateNamed(name);
      if (generated.ok()) {
        SendJson(res, 200, layout::ToDrawingJson(*generated->layout));
        return;
      }
      Problem(res, 404, "no layout " + name + ": " + generated.status().message());
      return;
    }
    Problem(res, 404, "no layout " + name);
  });
  Get(http, "/v1/episodes/" + id, [this](const Request& q, Response& res) {
    auto eid = ParseId(q.matches[1], "ep");
    std::optional<std::pair<int64_t, std::string>> ep;
    if (eid) ep = s_.store->Episode(*eid);
    std::optional<ArtifactRow> a;
    if (ep) a = s_.store->Artifact(ep->first, ep->second);
    if (!a) {
      Problem(res, 404, "no episode " + std::string(q.matches[1]));
      return;
    }
    std::error_code ec;
    if (fs::file_size(a->path, ec) != static_cast<uintmax_t>(a->bytes) || ec) {
      Problem(res, 410, "the file of episode " + std::string(q.matches[1]) + " is missing or damaged on disk");
      return;
    }
    res.set_content(ReadFile(a->path), "application/json");
  });

  // Without a built dashboard, "/" says how to get one (the mount serves index.html when it exists).
  Get(http, "/", [](const Request&, Response& res) {
    res.set_content(
        "<!doctype html><title>socnav</title><h1>socnavd</h1><p>The dashboard is not built (cd web && npm ci && "
        "npm run build). The API: <a href=\"/v1/experiments\">/v1/experiments</a>, <a "
        "href=\"/v1/openapi.json\">/v1/openapi.json</a>.</p>",
        "text/html");
  });
}

}  // namespace

bool IsModel(const std::string& dir, const std::string& name) {
  const bool plain = !dir.empty() && !name.empty() && name[0] != '.' &&
                     std::all_of(name.begin(), name.end(), [](char ch) {
                       return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.';
                     });
  std::error_code ec;
  return plain && fs::is_regular_file(fs::path(dir) / name / "policy.json", ec);
}

std::set<std::string> ScanModels(const std::string& dir) {
  std::set<std::string> models;
  std::error_code ec;
  if (dir.empty() || !fs::is_directory(dir, ec)) return models;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (IsModel(dir, name)) models.insert(name);
  }
  return models;
}

std::vector<std::string> HealthProblems(Store& store, const ServerOptions& options) {
  std::vector<std::string> out;
  const auto h = store.GetHealth();
  if (h.last_fault_at > 0 && Now() - h.last_fault_at < 60) out.push_back("storage fault: " + h.last_fault);
  if (h.free_bytes >= 0 && static_cast<double>(h.free_bytes) < options.min_free_disk_mib * 1048576.0) {
    out.push_back("disk nearly full: " + std::to_string(h.free_bytes / 1048576) + " MiB free on the data folder, " +
                  "less than " + std::to_string(static_cast<long>(options.min_free_disk_mib)) + " MiB");
  }
  return out;
}

void LoadLayouts(Service& service) {
  for (const std::string& set : layout::TrainingSetNames()) service.catalog.training_sets[set] = layout::TrainingSet(set);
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

namespace {

// Worker calls are authorised by the attempt's secret (X-Socnav-Lease, checked by each handler against the
// job's current attempt), not by the user token.
bool IsWorkerCall(const Request& req) {
  static const std::regex worker_post(R"(/v1/jobs/[A-Za-z0-9-]+/(claim|heartbeat|metrics|log|result))");
  static const std::regex worker_put(R"(/v1/jobs/[A-Za-z0-9-]+/artifacts/.+)");
  return (req.method == "POST" && std::regex_match(req.path, worker_post)) ||
         (req.method == "PUT" && std::regex_match(req.path, worker_put));
}

bool IsLoopbackName(const std::string& host) {
  return host == "127.0.0.1" || host == "localhost" || host == "[::1]" || host == "::1" ||
         (host.size() > 10 && host.compare(host.size() - 10, 10, ".localhost") == 0) ||
         host.rfind("127.", 0) == 0;
}

// "name:port" -> (name, port); port -1 when absent or malformed.
std::pair<std::string, int> SplitHostPort(const std::string& hp) {
  const size_t colon = hp.rfind(':');
  if (colon == std::string::npos || hp.find(']', colon) != std::string::npos) return {hp, -1};
  const auto port = StrictInt(hp.substr(colon + 1), 0, 65535);
  return {hp.substr(0, colon), port ? static_cast<int>(*port) : -1};
}

// A browser on another site may send simple requests (text/plain bodies, any Origin) to a daemon on this
// machine, and with DNS rebinding even name it by another host. Mutating calls therefore need a JSON body
// (or none), an Origin that is the daemon itself when one is sent, and (without a token) a Host that names
// the daemon on loopback. Returns the problem, or "" when the request may go on.
std::string BrowserProblem(const Request& req, const Service& s, int* status) {
  const std::string type = req.get_header_value("Content-Type");
  const bool has_body = (req.has_header("Content-Length") && req.get_header_value("Content-Length") != "0") ||
                        req.has_header("Transfer-Encoding");
  if (has_body) {
    const std::string media = type.substr(0, type.find(';'));
    const bool json = media == "application/json" ||
                      (media.size() > 5 && media.compare(media.size() - 5, 5, "+json") == 0);
    if (!json) {
      *status = 415;
      return "a request body must be JSON (Content-Type: application/json), not \"" + media + "\"";
    }
  }
  const std::string host = req.get_header_value("Host");
  if (s.options.token.empty() && !host.empty()) {
    const auto [name, port] = SplitHostPort(host);
    const bool own_name = IsLoopbackName(name) || name == s.options.host;
    if (!own_name || (port != -1 && port != s.port && port != s.worker_port)) {
      *status = 403;
      return "Host \"" + host + "\" is not this daemon (without a token, mutating calls must name it on loopback)";
    }
  }
  if (req.has_header("Origin")) {
    const std::string origin = req.get_header_value("Origin");
    if (origin != "http://" + host && origin != "https://" + host) {
      *status = 403;
      return "Origin \"" + origin + "\" is not this daemon's own: mutating calls from other sites are refused";
    }
  }
  return "";
}

}  // namespace

void RegisterRoutes(HttpServer& http, Service& service) {
  auto* s = &service;
  static std::vector<std::unique_ptr<Routes>> keep;  // handlers capture it; lives as long as the process
  keep.push_back(std::make_unique<Routes>(service));
  Routes* routes = keep.back().get();
  http.set_payload_max_length(service.options.max_artifact_bytes);
  http.body_policy = [s](const Request& req) {
    BodyPolicy p;
    p.upload = req.method == "PUT";
    p.max_bytes = p.upload ? s->options.max_artifact_bytes : s->options.max_body_bytes;
    return p;
  };
  http.set_pre_routing_handler([s](const Request& req, Response& res) {
    if (IsMutating(req.method)) {
      const bool worker = IsWorkerCall(req);
      if (!worker) {
        int status = 0;
        const std::string problem = BrowserProblem(req, *s, &status);
        if (!problem.empty()) {
          Problem(res, status, problem);
          return httplib::Server::HandlerResponse::Handled;
        }
      }
      if (!worker && !s->options.token.empty()) {
        const std::string auth = req.get_header_value("Authorization");
        if (!ConstantTimeEquals(auth, "Bearer " + s->options.token)) {
          res.set_header("WWW-Authenticate", "Bearer");
          Problem(res, 401, "this call needs \"Authorization: Bearer <token>\"");
          return httplib::Server::HandlerResponse::Handled;
        }
      }
      if (worker && req.get_header_value(kLeaseHeader).empty()) {
        Problem(res, 401, "worker calls need the attempt's secret in " + std::string(kLeaseHeader));
        return httplib::Server::HandlerResponse::Handled;
      }
      const bool upload = req.method == "PUT";
      const size_t cap = upload ? s->options.max_artifact_bytes : s->options.max_body_bytes;
      if (req.has_header("Content-Length")) {
        const std::string text = req.get_header_value("Content-Length");
        const auto length = StrictInt(text, 0, std::numeric_limits<long>::max());
        if (!length || static_cast<size_t>(*length) > cap) {
          Problem(res, length ? 413 : 400,
                  length ? "request body of " + text + " bytes is over the cap of " + std::to_string(cap) + " bytes"
                         : "malformed Content-Length");
          res.set_header("Connection", "close");
          return httplib::Server::HandlerResponse::Handled;
        }
      }
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  http.set_error_handler([s, routes](const Request& req, Response& res) {
    if (HttpServer::BodyOverBudget()) {
      const bool upload = req.method == "PUT";
      const size_t cap = upload ? s->options.max_artifact_bytes : s->options.max_body_bytes;
      res.status = 413;
      res.set_header("Connection", "close");
      Problem(res, 413, "request body over the cap of " + std::to_string(cap) + " bytes");
      return;
    }
    if (HttpServer::TimedOut() && res.body.empty()) {
      res.status = 408;
      res.set_header("Connection", "close");
      Problem(res, 408, "the request did not arrive in time");
      return;
    }
    if (!res.body.empty()) return;
    if (res.status == 404) {
      const std::string allow = routes->AllowedMethods(req.path);
      if (!allow.empty()) {
        res.set_header("Allow", allow);
        Problem(res, 405, req.method + " is not allowed on " + req.path + " (allowed: " + allow + ")");
        return;
      }
    }
    Problem(res, res.status, res.status == 404 ? "no route " + req.method + " " + req.path : Title(res.status));
  });
  http.set_exception_handler([s](const Request& req, Response& res, std::exception_ptr ep) {
    std::string what = "unknown error";
    int status = 500;
    try {
      std::rethrow_exception(ep);
    } catch (const Json::exception& e) {
      // A JSON value of the wrong type that a handler did not check: bad input, not a daemon fault.
      what = e.what();
      status = 400;
    } catch (const SqliteError& e) {
      // The database could not be read or written (disk full, I/O error): nothing was acknowledged, the
      // caller may retry (workers do).
      what = std::string("storage unavailable: ") + e.what();
      status = 503;
      s->store->RecordFault(what);
    } catch (const std::filesystem::filesystem_error& e) {
      what = std::string("storage unavailable: ") + e.what();
      status = 503;
      s->store->RecordFault(what);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    const std::string line = s->log_limiter.Filter(std::to_string(status) + what.substr(0, 60),
                                                   "socnavd: " + req.method + " " + req.path + ": " + what);
    if (!line.empty()) std::cerr << line << "\n";
    Problem(res, status, what);
  });
  const bool quiet = service.options.quiet;
  http.set_logger([s, quiet](const Request& req, const Response& res) {
    {
      std::lock_guard lock(s->counters_mutex);
      ++s->responses_by_status[res.status];
    }
    if (!quiet && s->request_log) s->request_log->Write(IsoTime(Now()) + " " + req.remote_addr + " " + req.method + " " + req.path + " " + std::to_string(res.status));
  });
  if (!service.options.static_dir.empty() && fs::is_directory(service.options.static_dir)) {
    http.set_mount_point("/ui", service.options.static_dir);
    http.set_mount_point("/", service.options.static_dir);
  }
  routes->Register(http);
}

}  // namespace socnav::server
