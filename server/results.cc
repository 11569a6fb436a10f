#include "server/results.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>
#include <tuple>

#include "core/eval/stats.h"
#include "core/layout/procedural.h"

namespace socnav::server {

namespace {

const char* kMetrics[] = {"S", "C", "PC", "OC", "TO", "PSO"};

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string Num(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_number_integer()) return std::to_string(v.get<long long>());
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v.get<double>());
  return buf;
}

// The pedestrian profile an env override object names ("paper", the default, when it names none).
std::string ProfileOf(const Json& env) {
  if (env.is_object() && env.contains("pedestrians") && env["pedestrians"].is_object()) {
    const Json& p = env["pedestrians"];
    if (p.contains("profile") && p["profile"].is_string()) return p["profile"].get<std::string>();
  }
  return "paper";
}

// The family of a generated layout (rows name them PROC-<seed>, FLAT-<seed> or ROOMS-<seed>; PROC-TEST-N, FLAT-VAL-N and
// the like are resolved to seeds at submit): "<prefix>-TEST" for the test seeds, "<prefix>-VAL" for the
// validation seeds, the prefix alone for the rest; "" for any other layout.
std::string LayoutFamily(const std::string& layout) {
  uint64_t seed = 0;
  std::string prefix;
  if (!layout::ParseGeneratedName(layout, &prefix, &seed)) return "";
  if (seed >= layout::kProcTestFirst) return prefix + "-TEST";
  if (seed >= layout::kProcValidationFirst) return prefix + "-VAL";
  return prefix;
}

// Per policy, procedural family and pedestrian count with at least two evaluated layouts: the distribution
// of S over those layouts (each layout's S pooled over its runs and seeds, as in its row).
Json LayoutFamilies(const Json& rows) {
  struct Group {
    Json head;               // policy, family, pedestrians
    int cells = 0;
    std::vector<double> s;   // the S of each cell with results
  };
  std::vector<Group> groups;  // in the order of the rows
  std::map<std::tuple<std::string, std::string, int64_t>, size_t> index;
  for (const Json& r : rows) {
    const std::string family = LayoutFamily(r["layout"].get<std::string>());
    if (family.empty()) continue;
    const auto key = std::make_tuple(r["policy"].get<std::string>(), family, r["pedestrians"].get<int64_t>());
    auto [it, fresh] = index.try_emplace(key, groups.size());
    if (fresh) {
      Group g;
      g.head = {{"policy", r["policy"]}, {"family", family}, {"pedestrians", r["pedestrians"]}};
      groups.push_back(std::move(g));
    }
    Group& g = groups[it->second];
    ++g.cells;
    if (r["S"].is_number()) g.s.push_back(r["S"].get<double>());
  }
  Json out = Json::array();
  for (Group& g : groups) {
    if (g.cells < 2) continue;
    g.head["cells"] = g.cells;
    g.head["S"] = eval::LayoutDistribution(std::move(g.s));
    out.push_back(std::move(g.head));
  }
  return out;
}

}  // namespace

Json ResultsTable(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs) {
  struct CellKey {
    std::string layout;
    int64_t pedestrians;
    bool operator<(const CellKey& o) const {
      return std::tie(layout, pedestrians) < std::tie(o.layout, o.pedestrians);
    }
  };
  // Cells in the order the spec lists them (the eval jobs were created in that order).
  std::vector<CellKey> cells;
  for (const auto& j : jobs) {
    if (j.kind != "eval" || !j.layout || !j.pedestrians) continue;
    CellKey k{*j.layout, *j.pedestrians};
    if (std::find_if(cells.begin(), cells.end(), [&](const CellKey& c) { return !(c < k) && !(k < c); }) ==
        cells.end()) {
      cells.push_back(k);
    }
  }
  Json rows = Json::array();
  const Json evaluate = experiment.spec.value("evaluate", Json::object());
  const std::string eval_profile = ProfileOf(evaluate.value("env", Json::object()));
  for (const auto& p : experiment.spec["policies"]) {
    const std::string policy = p["name"];
    // Which pedestrians the policy learned among (null for baselines and imported policies).
    const Json train_profile =
        p.contains("train") && p["train"].is_object() ? Json(ProfileOf(p["train"].value("env", Json::object()))) : Json();
    for (const CellKey& cell : cells) {
      std::vector<eval::RunCounts> runs;
      Json per_run = Json::array();  // each run's counts with the training seed it came from (null: baseline)
      std::vector<int64_t> seeds;
      Json episodes = Json::array();
      int done = 0, total = 0;
      long redrawn = 0;  // episodes drawn again because their first draw could not be set up
      for (const auto& j : jobs) {
        if (j.kind != "eval" || !j.layout || *j.layout != cell.layout || *j.pedestrians != cell.pedestrians) continue;
        const auto& ps = j.policies;
        if (std::find(ps.begin(), ps.end(), policy) == ps.end()) continue;
        ++total;
        if (j.state != "succeeded" || !j.result.is_object()) continue;
        ++done;
        if (j.seed) seeds.push_back(*j.seed);
        for (const auto& row : j.result.value("rows", Json::array())) {
          if (row.value("layout", "") != cell.layout || row.value("pedestrians", -1) != cell.pedestrians) continue;
          if (const auto it = row.find("redrawn"); it != row.end() && it->is_number_integer()) {
            redrawn += it->get<long>();
          }
          for (const auto& r : row.value("runs", Json::array())) {
            auto rc = eval::RunCounts::FromJson(r);
            if (!rc.ok()) continue;
            runs.push_back(*rc);
            Json counts = rc->ToJson();
            counts["seed"] = j.seed ? Json(*j.seed) : Json();
            per_run.push_back(std::move(counts));
          }
        }
        for (const auto& [id, name] : store.JobEpisodes(j.id)) episodes.push_back(EpisodeName(id));
      }
      std::sort(seeds.begin(), seeds.end());
      Json row = {{"policy", policy},          {"layout", cell.layout}, {"pedestrians", cell.pedestrians},
                  {"profile", eval_profile},   {"train_profile", train_profile},
                  {"seeds", seeds},            {"jobs_done", done},     {"jobs_total", total},
                  {"complete", done == total}, {"redrawn", redrawn},       {"episodes_recorded", episodes},
                  {"per_run", per_run}};
      if (runs.empty()) {
        row["runs"] = 0;
        row["episodes"] = 0;
        for (const char* m : kMetrics) {
          row[m] = nullptr;
          row[std::string(m) + "_ci"] = nullptr;
        }
        row["path_length"] = nullptr;
        row["time_to_goal"] = nullptr;
      } else {
        const Json s = eval::Summarize(runs).ToJson();
        for (auto it = s.begin(); it != s.end(); ++it) row[it.key()] = it.value();
        row["runs"] = static_cast<int>(runs.size());
      }
      rows.push_back(std::move(row));
    }
  }
  return {{"experiment", ExperimentName(experiment.id)},
          {"profile", eval_profile},
          {"rows", rows},
          {"families", LayoutFamilies(rows)}};
}

std::string ResultsCsv(const Json& table) {
  std::ostringstream os;
  os << "policy,layout,pedestrians,profile,runs,episodes";
  for (const char* m : kMetrics) os << ',' << m;
  for (const char* m : kMetrics) os << ',' << m << "_lo," << m << "_hi";
  os << ",path_length,time_to_goal\n";
  for (const auto& r : table["rows"]) {
    os << CsvField(r["policy"].get<std::string>()) << ',' << CsvField(r["layout"].get<std::string>()) << ','
       << r["pedestrians"].get<int64_t>() << ',' << CsvField(r.value("profile", "paper")) << ','
       << Num(r["runs"]) << ',' << Num(r["episodes"]);
    for (const char* m : kMetrics) os << ',' << Num(r.value(m, Json()));
    for (const char* m : kMetrics) {
      const Json ci = r.value(std::string(m) + "_ci", Json());
      os << ',' << (ci.is_array() ? Num(ci[0]) : "") << ',' << (ci.is_array() ? Num(ci[1]) : "");
    }
    os << ',' << Num(r.value("path_length", Json())) << ',' << Num(r.value("time_to_goal", Json())) << '\n';
  }
  return os.str();
}

Json CurvesJson(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs, int max_points,
                const std::string& series_filter) {
  std::map<int64_t, const JobRow*> by_id;
  for (const auto& j : jobs) by_id[j.id] = &j;
  Json series = Json::array();
  for (auto& s : store.Curves(experiment.id, max_points, series_filter)) {
    auto it = by_id.find(s.job_id);
    if (it == by_id.end()) continue;
    Json points = Json::array();
    for (const auto& p : s.points) points.push_back({p[0], p[1], p[2]});
    for (const auto& policy : it->second->policies) {
      series.push_back({{"policy", policy},
                        {"seed", it->second->seed ? Json(*it->second->seed) : Json()},
                        {"job", JobName(s.job_id)},
                        {"name", s.name},
                        {"points", points}});
    }
  }
  return {{"experiment", ExperimentName(experiment.id)}, {"series", series}};
}

std::shared_ptr<const std::string> CurveCache::Points(Store& store, const SeriesInfo& series, int max_points) {
  const auto key = std::make_pair(series.id, max_points);
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(key);
    if (it != entries_.end() && it->second.n == series.n && it->second.max_step == series.max_step) {
      it->second.used = ++clock_;
      ++hits_;
      return it->second.text;
    }
    ++misses_;
  }
  // Computed outside the lock: two requests may compute the same curve at once; both results are equal.
  Json points = Json::array();
  for (const auto& p : store.SeriesCurve(series, max_points)) points.push_back({p[0], p[1], p[2]});
  auto text = std::make_shared<const std::string>(points.dump(-1, ' ', false, Json::error_handler_t::replace));
  std::lock_guard lock(mutex_);
  Entry& e = entries_[key];
  if (e.text) bytes_ -= e.text->size();
  e = {series.n, series.max_step, text, ++clock_};
  bytes_ += text->size();
  while (bytes_ > max_bytes_ && entries_.size() > 1) {
    auto oldest = entries_.begin();
    for (auto it = entries_.begin(); it != entries_.end(); ++it) {
      if (it->second.used < oldest->second.used) oldest = it;
    }
    bytes_ -= oldest->second.text->size();
    entries_.erase(oldest);
  }
  return text;
}

size_t CurveCache::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}
int64_t CurveCache::hits() const {
  std::lock_guard lock(mutex_);
  return hits_;
}
int64_t CurveCache::misses() const {
  std::lock_guard lock(mutex_);
  return misses_;
}

std::string CurvesBody(Store& store, CurveCache& cache, const ExperimentRow& experiment,
                       const std::vector<JobRow>& jobs, int max_points, const std::string& series_filter) {
  auto text = [](const Json& j) { return j.dump(-1, ' ', false, Json::error_handler_t::replace); };
  std::map<int64_t, const JobRow*> by_id;
  for (const auto& j : jobs) by_id[j.id] = &j;
  // Keys in nlohmann::json's (sorted) order: experiment, series; job, name, points, policy, seed.
  std::string out = "{\"experiment\":" + text(ExperimentName(experiment.id)) + ",\"series\":[";
  bool first = true;
  for (const SeriesInfo& s : store.CurveSeries(experiment.id, series_filter)) {
    auto it = by_id.find(s.job_id);
    if (it == by_id.end()) continue;
    const auto points = cache.Points(store, s, max_points);
    const std::string seed = it->second->seed ? text(*it->second->seed) : std::string("null");
    const std::string head = "{\"job\":" + text(JobName(s.job_id)) + ",\"name\":" + text(s.name) + ",\"points\":";
    for (const auto& policy : it->second->policies) {
      if (!first) out += ',';
      first = false;
      out += head;
      out += *points;
      out += ",\"policy\":" + text(policy) + ",\"seed\":" + seed + "}";
    }
  }
  out += "]}";
  return out;
}

Result<std::vector<report::ExperimentData>> StoredExperiments(Store& store, const std::string& ids,
                                                              const std::string& source) {
  std::vector<ExperimentRow> chosen;
  if (ids.empty()) {
    int64_t before = 0;
    for (;;) {
      auto page = store.ListExperiments(500, before);
      if (page.empty()) break;
      for (auto& e : page) chosen.push_back(std::move(e));
      before = chosen.back().id;
    }
    std::reverse(chosen.begin(), chosen.end());
  } else {
    std::stringstream ss(ids);
    std::string name;
    while (std::getline(ss, name, ',')) {
      if (name.empty()) continue;
      auto id = ParseId(name, "exp");
      if (!id) return Status::Error("experiments: \"" + name + "\" is not an experiment id (exp-000001)");
      auto e = store.GetExperiment(*id);
      if (!e) return Status::Error("no experiment " + name);
      chosen.push_back(std::move(*e));
    }
    if (chosen.empty()) return Status::Error("experiments: no experiment id given");
  }
  std::vector<report::ExperimentData> out;
  for (const auto& e : chosen) {
    report::ExperimentData d;
    d.id = ExperimentName(e.id);
    d.source = source;
    d.spec = e.spec;
    d.results = ResultsTable(store, e, store.ExperimentJobs(e.id));
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace socnav::server
