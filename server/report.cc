#include "server/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

namespace socnav::server::report {

const char* const kMetrics[6] = {"S", "C", "PC", "OC", "TO", "PSO"};

namespace {

constexpr double kZ95 = 1.959963984540054;
constexpr long kPaperEpisodes = 300;  // the paper's cells: 3 runs x 100 episodes

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::stringstream ss(line);
  while (std::getline(ss, field, ',')) out.push_back(Trim(field));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

std::string Fixed(double v, int digits = 1) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// The Wilson score interval of a proportion p observed on n (possibly fractional, effective) episodes.
eval::Interval WilsonP(double p, double n) {
  if (n <= 0) return {0.0, 1.0};
  const double z2 = kZ95 * kZ95;
  const double denom = 1.0 + z2 / n;
  const double centre = (p + z2 / (2.0 * n)) / denom;
  const double half = kZ95 * std::sqrt(std::max(0.0, p * (1.0 - p)) / n + z2 / (4.0 * n * n)) / denom;
  return {p <= 0 ? 0.0 : std::max(0.0, centre - half), p >= 1 ? 1.0 : std::min(1.0, centre + half)};
}

long RateCount(const eval::RunCounts& c, const std::string& metric) {
  if (metric == "S") return c.success;
  if (metric == "C") return c.pedestrian_collision + c.obstacle_collision;
  if (metric == "PC") return c.pedestrian_collision;
  if (metric == "OC") return c.obstacle_collision;
  return c.timeout;  // "TO"
}

double SampleVariance(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - m) * (x - m);
  return ss / static_cast<double>(v.size() - 1);
}

Json IntervalJson(const eval::Interval& i) { return Json::array({i.lo, i.hi}); }
eval::Interval IntervalFrom(const Json& j) { return {j[0].get<double>(), j[1].get<double>()}; }

const std::map<std::string, std::string>& PaperToOurLayouts() {
  static const std::map<std::string, std::string> m = {{"MESH-MARKET", "REAL-MARKET"}, {"MESH-HOME", "REAL-HOME"}};
  return m;
}

// The training sets of PAPER.md ("Training sets"), as the paper spells trained_on.
const std::map<std::string, std::string>& TrainingSetNames() {
  static const std::map<std::string, std::string> m = {
      {"T1", "WALLS-A+B+F"}, {"T2", "WALLS-A+B+D"}, {"T3", "WALLS-A+D+F"}, {"T4", "WALLS-A+D+E"}};
  return m;
}

std::string ProfileAt(const Json& holder) {
  // holder["env"]["pedestrians"]["profile"], "paper" where absent. Any other environment override changes the
  // task the profile defines (e.g. {"pedestrians": {"collision": "contact"}}): the group then names it, so
  // that such figures never fill the profile's own ledger.
  if (!holder.is_object()) return "paper";
  auto env = holder.find("env");
  if (env == holder.end() || !env->is_object()) return "paper";
  std::string profile = "paper";
  Json rest = *env;
  if (auto peds = rest.find("pedestrians"); peds != rest.end() && peds->is_object()) {
    if (auto p = peds->find("profile"); p != peds->end() && p->is_string()) profile = p->get<std::string>();
    peds->erase("profile");
    if (peds->empty()) rest.erase("pedestrians");
  }
  return rest.empty() ? profile : profile + " with env " + rest.dump();
}

}  // namespace

bool HigherIsBetter(const std::string& metric) { return metric == "S"; }

Result<std::vector<PaperRow>> ParsePaperTable(const std::string& csv) {
  std::stringstream ss(csv);
  std::string line;
  if (!std::getline(ss, line)) return Status::Error("paper table: empty");
  const std::vector<std::string> head = SplitCsvLine(line);
  auto col = [&](const std::string& name) -> int {
    auto it = std::find(head.begin(), head.end(), name);
    return it == head.end() ? -1 : static_cast<int>(it - head.begin());
  };
  for (const char* required : {"table", "policy", "trained_on", "test", "pedestrians"}) {
    if (col(required) < 0) return Status::Error(std::string("paper table: no column \"") + required + "\"");
  }
  std::vector<PaperRow> rows;
  int line_no = 1;
  while (std::getline(ss, line)) {
    ++line_no;
    if (Trim(line).empty()) continue;
    const std::vector<std::string> f = SplitCsvLine(line);
    const std::string where = "paper table line " + std::to_string(line_no);
    if (f.size() != head.size()) {
      return Status::Error(where + ": " + std::to_string(f.size()) + " fields, the header has " +
                           std::to_string(head.size()));
    }
    PaperRow r;
    r.table = f[col("table")];
    r.policy = f[col("policy")];
    r.trained_on = f[col("trained_on")];
    r.test = f[col("test")];
    try {
      size_t used = 0;
      r.pedestrians = std::stoi(f[col("pedestrians")], &used);
      if (used != f[col("pedestrians")].size() || r.pedestrians < 0) throw std::invalid_argument("");
    } catch (...) {
      return Status::Error(where + ": pedestrians \"" + f[col("pedestrians")] + "\" is not a count");
    }
    for (const char* m : kMetrics) {
      const int c = col(m);
      if (c < 0 || f[c].empty()) continue;
      try {
        size_t used = 0;
        const double v = std::stod(f[c], &used);
        if (used != f[c].size() || !std::isfinite(v) || v < 0 || (std::string(m) != "PSO" && v > 100)) {
          throw std::invalid_argument("");
        }
        r.values[m] = v;
      } catch (...) {
        return Status::Error(where + ": " + m + " \"" + f[c] + "\" is not a number in range");
      }
    }
    if (r.table.empty() || r.policy.empty() || r.test.empty()) {
      return Status::Error(where + ": table, policy and test must not be empty");
    }
    rows.push_back(std::move(r));
  }
  return rows;
}

std::string PaperPolicyName(const std::string& ours) {
  if (ours == "ROS-NAV" || ours == "SARL") return ours;
  static const std::set<std::string> kTrained = {"T1",      "T2",      "T3",          "T4",
                                                 "WALLS-B", "WALLS-F", "MESH-MARKET", "MESH-HOME"};
  if (kTrained.count(ours)) return "PI_" + ours;
  // "T1 (models/t1-tfa)": the paper's name with a note of where the policy came from.
  const size_t note = ours.find(" (");
  if (note != std::string::npos && ours.back() == ')') return PaperPolicyName(ours.substr(0, note));
  if (ours == "REAL-MARKET") return "PI_MESH-MARKET";
  if (ours == "REAL-HOME") return "PI_MESH-HOME";
  return "";
}

std::string PaperLayoutName(const std::string& ours) {
  for (const auto& [paper, our] : PaperToOurLayouts()) {
    if (our == ours) return paper;
  }
  return ours;
}

std::string OurLayoutName(const std::string& paper) {
  auto it = PaperToOurLayouts().find(paper);
  return it == PaperToOurLayouts().end() ? paper : it->second;
}

std::string TrainedOn(const Json& p) {
  // An exported policy evaluated as it is: what it was trained on is what the daemon read from the model's
  // policy.json at submit ("model_info"), else unknown.
  const bool model = p.is_object() && p.contains("model") && p["model"].is_string();
  if (model && !(p.contains("model_info") && p["model_info"].contains("layouts"))) {
    return "model " + p["model"].get<std::string>();
  }
  if (!model && (!p.is_object() || !p.contains("train") || !p["train"].is_object())) return "none";
  const Json& t = model ? p["model_info"] : p["train"];
  std::vector<std::string> layouts;
  if (t.contains("set") && t["set"].is_string()) {
    auto it = TrainingSetNames().find(t["set"].get<std::string>());
    if (it != TrainingSetNames().end()) return it->second;
    return "set " + t["set"].get<std::string>();
  }
  if (t.contains("layouts") && t["layouts"].is_array()) {
    for (const auto& l : t["layouts"]) {
      if (l.is_string()) layouts.push_back(PaperLayoutName(l.get<std::string>()));
    }
  }
  if (layouts.empty()) return "?";
  std::sort(layouts.begin(), layouts.end());
  layouts.erase(std::unique(layouts.begin(), layouts.end()), layouts.end());
  if (layouts.size() == 1) return layouts[0];
  // Several walls layouts: "WALLS-A+B+F", as the paper writes them.
  std::string out;
  bool all_walls = true;
  for (const auto& l : layouts) all_walls = all_walls && l.rfind("WALLS-", 0) == 0 && l.size() == 7;
  for (size_t i = 0; i < layouts.size(); ++i) {
    if (i) out += "+";
    out += all_walls && i > 0 ? layouts[i].substr(6) : layouts[i];
  }
  return out;
}

std::string TrainProfile(const Json& p) {
  if (p.is_object() && p.contains("model_info") && p["model_info"].contains("profile") &&
      p["model_info"]["profile"].is_string()) {
    return p["model_info"]["profile"];
  }
  if (!p.is_object() || !p.contains("train")) return "";
  return ProfileAt(p["train"]);
}

std::string EvalProfile(const Json& spec) {
  return spec.is_object() && spec.contains("evaluate") ? ProfileAt(spec["evaluate"]) : "paper";
}

std::string ProfileGroup(const Json& spec, const Json& p) {
  const std::string eval = EvalProfile(spec);
  const std::string train = TrainProfile(p);
  if (train.empty() || train == eval) return eval;
  return "trained " + train + ", evaluated " + eval;
}

// The paper runs circle crossing in CrowdNav's own domain (PAPER.md, Layouts): its humans (the "crowdnav"
// pedestrian profile) and its 25 s time limit. This is the evaluation environment of that domain, as
// ProfileAt names it.
std::string CrowdNavDomain() {
  return ProfileAt({{"env", {{"pedestrians", {{"profile", "crowdnav"}}}, {"max_steps", 100}}}});
}

// A CIRCLE cell belongs to the paper's ledger when it was evaluated in CrowdNav's domain by a policy trained
// under the paper's pedestrians (or an exported model, whose training the spec does not say). CIRCLE figures
// under the paper's own pedestrians are not that task: they form a group of their own. Other groups keep
// their CIRCLE figures as they are (comparisons beyond the paper).
std::string CircleGroup(const std::string& group, const std::string& paper_layout) {
  if (paper_layout != "CIRCLE") return group;
  const std::string domain = CrowdNavDomain();
  if (group == domain || group == "trained paper, evaluated " + domain) return "paper";
  if (group == "paper") return "paper pedestrians on CIRCLE (not CrowdNav's domain)";
  return group;
}

std::string ExperimentTable(const Json& spec) {
  if (!spec.is_object() || !spec.contains("name") || !spec["name"].is_string()) return "";
  const std::string name = spec["name"];
  // "Table <numeral>" as a word anywhere ("Paper suite: Table I, ..."); "Tables II-IV" names several.
  for (size_t at = name.find("Table "); at != std::string::npos; at = name.find("Table ", at + 1)) {
    if (at > 0 && std::isalnum(static_cast<unsigned char>(name[at - 1]))) continue;
    for (const char* t : {"IV", "III", "II", "I"}) {  // longest first: "II" starts with "I"
      const std::string n = t;
      const size_t end = at + 6 + n.size();
      if (name.compare(at + 6, n.size(), n) == 0 &&
          (end == name.size() || !std::isalnum(static_cast<unsigned char>(name[end])))) {
        return n;
      }
    }
  }
  std::string lower = name.substr(0, 6);
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  return lower == "circle" ? "circle" : "";
}

Status CheckExperiment(const ExperimentData& e) {
  const std::string at = "experiment " + e.id + ": ";
  if (!e.spec.is_object()) return Status::Error(at + "spec: expected an object");
  if (!e.spec.contains("policies") || !e.spec["policies"].is_array()) {
    return Status::Error(at + "spec.policies: expected an array");
  }
  for (size_t i = 0; i < e.spec["policies"].size(); ++i) {
    const Json& p = e.spec["policies"][i];
    if (!p.is_object() || !p.contains("name") || !p["name"].is_string()) {
      return Status::Error(at + "spec.policies[" + std::to_string(i) + "].name: expected a string");
    }
  }
  if (!e.results.is_object() || !e.results.contains("rows") || !e.results["rows"].is_array()) {
    return Status::Error(at + "results.rows: expected an array");
  }
  for (size_t i = 0; i < e.results["rows"].size(); ++i) {
    const Json& r = e.results["rows"][i];
    const std::string path = "results.rows[" + std::to_string(i) + "]";
    if (!r.is_object() || !r.contains("policy") || !r["policy"].is_string() || !r.contains("layout") ||
        !r["layout"].is_string() || !r.contains("pedestrians") || !r["pedestrians"].is_number_integer()) {
      return Status::Error(at + path + ": expected {\"policy\", \"layout\", \"pedestrians\", ...}");
    }
    if (!r.contains("per_run") || !r["per_run"].is_array()) {
      return Status::Error(at + path + ".per_run: required (per-run counts with their seed; served by socnavd "
                           "since the reproduction report exists)");
    }
    for (size_t k = 0; k < r["per_run"].size(); ++k) {
      const std::string rp = path + ".per_run[" + std::to_string(k) + "]";
      Json counts = r["per_run"][k];
      if (!counts.is_object()) return Status::Error(at + rp + ": expected an object");
      if (counts.contains("seed") && !counts["seed"].is_null() && !counts["seed"].is_number_integer()) {
        return Status::Error(at + rp + ".seed: expected an integer or null");
      }
      counts.erase("seed");
      auto rc = eval::RunCounts::FromJson(counts, rp);
      if (!rc.ok()) return rc.status().Context("experiment " + e.id);
    }
  }
  return Status::Ok();
}

Estimate EstimateMetric(const std::vector<SeedCounts>& groups, const std::string& metric) {
  Estimate e;
  std::vector<const SeedCounts*> used;
  for (const auto& g : groups) {
    if (g.counts.episodes > 0) used.push_back(&g);
  }
  e.seeds = static_cast<int>(used.size());
  if (used.empty()) return e;
  const double k = static_cast<double>(used.size());
  std::vector<double> values;
  for (const SeedCounts* g : used) {
    e.runs += g->runs;
    e.episodes += g->counts.episodes;
  }
  if (metric == "PSO") {
    // Per-seed means of the per-episode PSO; within-seed variance from the per-episode spread.
    double within = 0, pooled_ss = 0;
    for (const SeedCounts* g : used) {
      const double n = static_cast<double>(g->counts.episodes);
      const double mean = g->counts.pso_sum / n;
      const double var = n > 1 ? std::max(0.0, (g->counts.pso_sumsq - n * mean * mean) / (n - 1)) : 0.0;
      values.push_back(mean);
      within += var / n;
      pooled_ss += std::max(0.0, g->counts.pso_sumsq - n * mean * mean);
    }
    for (double v : values) e.mean += v;
    e.mean /= k;
    const double v_within = within / (k * k);
    const double v_between = SampleVariance(values) / k;
    const double half = kZ95 * std::sqrt(std::max(v_within, v_between));
    e.ci = {std::max(0.0, e.mean - half), e.mean + half};
    e.sd_episode = e.episodes > 1 ? std::sqrt(pooled_ss / static_cast<double>(e.episodes - 1)) : 0.0;
    e.n_eff = static_cast<double>(e.episodes);
    return e;
  }
  // Rates: the mean of the seeds' proportions; its variance the larger of the binomial (within-seed) and the
  // observed between-seed variance; the Wilson interval at the effective sample size that variance implies.
  double inv_n = 0;
  for (const SeedCounts* g : used) {
    values.push_back(static_cast<double>(RateCount(g->counts, metric)) / static_cast<double>(g->counts.episodes));
    inv_n += 1.0 / static_cast<double>(g->counts.episodes);
  }
  double m = 0;
  for (double v : values) m += v;
  m /= k;
  const double v_within = m * (1.0 - m) * inv_n / (k * k);
  const double v_between = SampleVariance(values) / k;
  const double v = std::max(v_within, v_between);
  e.n_eff = v > 0 && m > 0 && m < 1 ? m * (1.0 - m) / v : static_cast<double>(e.episodes);
  const eval::Interval i = WilsonP(m, e.n_eff);
  e.mean = 100.0 * m;
  e.ci = {100.0 * i.lo, 100.0 * i.hi};
  return e;
}

eval::Interval PaperInterval(const std::string& metric, double value, double our_sd_episode) {
  if (metric == "PSO") {
    // The paper gives no spread of PSO. Per-episode PSO is non-negative and skewed (most episodes near 0,
    // a few large), so its standard deviation is taken as at least its mean (coefficient of variation 1,
    // as for an exponential distribution), or ours where ours is larger.
    const double sd = std::max(value, our_sd_episode);
    const double half = kZ95 * sd / std::sqrt(static_cast<double>(kPaperEpisodes));
    return {std::max(0.0, value - half), value + half};
  }
  const eval::Interval i = WilsonP(value / 100.0, static_cast<double>(kPaperEpisodes));
  return {100.0 * i.lo, 100.0 * i.hi};
}

std::string CellVerdict(const std::string& metric, const eval::Interval& ours, const eval::Interval& paper) {
  if (ours.lo <= paper.hi && paper.lo <= ours.hi) return "reproduced";
  const bool ours_higher = ours.lo > paper.hi;
  return ours_higher == HigherIsBetter(metric) ? "better" : "worse";
}

const std::vector<Claim>& Claims() {
  using K = Condition::Kind;
  auto cell = [](const char* table, const char* policy, const char* test, int peds, const char* metric) {
    return CellRef{table, policy, test, peds, metric};
  };
  // Written down from the paper's own numbers (results.csv) before any of our results existed; each test
  // also holds on the paper's own table read as 300 episodes per cell (report_test checks that).
  static const std::vector<Claim> claims = {
      {1,
       "Single-layout policies drop on the richer unseen layouts (Table I).",
       "WALLS-H: PI_WALLS-F 70, PI_WALLS-B 80, PI_T1 96; WALLS-G: PI_WALLS-B 68, PI_T1 96",
       {{K::kAboveSeparated, cell("II", "PI_T1", "WALLS-H", 6, "S"), cell("I", "PI_WALLS-F", "WALLS-H", 6, "S"),
         "On WALLS-H, PI_T1's S lies above PI_WALLS-F's, intervals separated"},
        {K::kAboveSeparated, cell("II", "PI_T1", "WALLS-H", 6, "S"), cell("I", "PI_WALLS-B", "WALLS-H", 6, "S"),
         "On WALLS-H, PI_T1's S lies above PI_WALLS-B's, intervals separated"},
        {K::kAboveSeparated, cell("II", "PI_T1", "WALLS-G", 3, "S"), cell("I", "PI_WALLS-B", "WALLS-G", 3, "S"),
         "On WALLS-G, PI_T1's S lies above PI_WALLS-B's, intervals separated"}}},
      {2,
       "Multi-layout T1 generalises: 93.5 / 96 / 96 % on I / H / G; T2 and T4, missing the door or crosswalk, "
       "drop on H (Table II).",
       "PI_T1 S: WALLS-G 96, WALLS-H 96, WALLS-I 93.5; WALLS-H: PI_T2 88, PI_T4 78",
       {{K::kVerdictNotWorse, cell("II", "PI_T1", "WALLS-G", 3, "S"), {},
         "PI_T1's S on WALLS-G is not worse than the paper's (cell verdict reproduced or better)"},
        {K::kVerdictNotWorse, cell("II", "PI_T1", "WALLS-H", 6, "S"), {},
         "PI_T1's S on WALLS-H is not worse than the paper's (cell verdict reproduced or better)"},
        {K::kVerdictNotWorse, cell("II", "PI_T1", "WALLS-I", 4, "S"), {},
         "PI_T1's S on WALLS-I is not worse than the paper's (cell verdict reproduced or better)"},
        {K::kAboveSeparated, cell("II", "PI_T1", "WALLS-H", 6, "S"), cell("II", "PI_T2", "WALLS-H", 6, "S"),
         "On WALLS-H, PI_T1's S lies above PI_T2's (no crosswalk), intervals separated"},
        {K::kAboveSeparated, cell("II", "PI_T1", "WALLS-H", 6, "S"), cell("II", "PI_T4", "WALLS-H", 6, "S"),
         "On WALLS-H, PI_T1's S lies above PI_T4's (no door, no crosswalk), intervals separated"}}},
      {3,
       "T1 beats ROS-NAV as pedestrians increase, failing by collisions, not timeouts (Table IV).",
       "WALLS-I S at 12 / 16 pedestrians: PI_T1 88 / 80.5, ROS-NAV 70.33 / 62; ROS-NAV TO 7 at 4, 35 at 16; "
       "PI_T1 at 16: C 19.5, TO 0",
       {{K::kAboveSeparated, cell("IV", "PI_T1", "WALLS-I", 12, "S"), cell("IV", "ROS-NAV", "WALLS-I", 12, "S"),
         "WALLS-I, 12 pedestrians: PI_T1's S lies above ROS-NAV's, intervals separated"},
        {K::kAboveSeparated, cell("IV", "PI_T1", "WALLS-I", 16, "S"), cell("IV", "ROS-NAV", "WALLS-I", 16, "S"),
         "WALLS-I, 16 pedestrians: PI_T1's S lies above ROS-NAV's, intervals separated"},
        {K::kAboveSeparated, cell("IV", "ROS-NAV", "WALLS-I", 16, "TO"), cell("IV", "ROS-NAV", "WALLS-I", 4, "TO"),
         "ROS-NAV's timeouts grow with the crowd: TO at 16 pedestrians lies above TO at 4, intervals separated"},
        {K::kAboveMean, cell("IV", "PI_T1", "WALLS-I", 16, "C"), cell("IV", "PI_T1", "WALLS-I", 16, "TO"),
         "PI_T1's failures at 16 pedestrians are mostly collisions: C above TO"}}},
      {4,
       "T1 transfers to real buildings (77 % market, 66 % home), below training there (75 % / 84 %), while "
       "policies trained on one real building generalise worse elsewhere (Table III).",
       "S: MESH-MARKET: PI_T1 77, PI_MESH-MARKET 75.33; MESH-HOME: PI_T1 66, PI_MESH-HOME 84, PI_MESH-MARKET "
       "43.33; WALLS-H: PI_T1 96, PI_MESH-MARKET 88, PI_MESH-HOME 64",
       {{K::kNotBelowSeparated, cell("III", "PI_T1", "MESH-MARKET", 6, "S"),
         cell("III", "PI_MESH-MARKET", "MESH-MARKET", 6, "S"),
         "On MESH-MARKET, PI_T1's S is not separated below the policy trained there"},
        {K::kAboveSeparated, cell("III", "PI_MESH-HOME", "MESH-HOME", 6, "S"),
         cell("III", "PI_T1", "MESH-HOME", 6, "S"),
         "On MESH-HOME, PI_T1's S lies below the policy trained there, intervals separated"},
        {K::kAboveSeparated, cell("III", "PI_T1", "MESH-HOME", 6, "S"),
         cell("III", "PI_MESH-MARKET", "MESH-HOME", 6, "S"),
         "On MESH-HOME, PI_T1's S lies above PI_MESH-MARKET's, intervals separated"},
        {K::kAboveSeparated, cell("III", "PI_MESH-MARKET", "MESH-MARKET", 6, "S"),
         cell("III", "PI_MESH-MARKET", "MESH-HOME", 6, "S"),
         "PI_MESH-MARKET's S drops from MESH-MARKET to MESH-HOME, intervals separated"},
        {K::kAboveSeparated, cell("III", "PI_T1", "WALLS-H", 6, "S"), cell("III", "PI_MESH-MARKET", "WALLS-H", 6, "S"),
         "On WALLS-H, PI_MESH-MARKET's S lies below PI_T1's, intervals separated"},
        {K::kAboveSeparated, cell("III", "PI_T1", "WALLS-H", 6, "S"), cell("III", "PI_MESH-HOME", "WALLS-H", 6, "S"),
         "On WALLS-H, PI_MESH-HOME's S lies below PI_T1's, intervals separated"}}},
      {5,
       "T1 solves circle crossing zero-shot (100 %).",
       "PI_T1 S on CIRCLE (5 pedestrians): 100",
       {{K::kVerdictReproduced, cell("circle", "PI_T1", "CIRCLE", 5, "S"), {},
         "PI_T1's S on CIRCLE (never trained there) reproduces the paper's 100 % (cell verdict reproduced)"}}},
  };
  return claims;
}

namespace {

// What one spec policy's results row says, with where it came from.
struct Candidate {
  size_t experiment = 0;
  std::string group;
  std::string paper_policy;
  std::string paper_layout;
  std::string trained_on;
  std::string eval_profile;  // the experiment's evaluation profile (EvalProfile)
  const Json* spec_policy = nullptr;
  const Json* row = nullptr;
  long episodes = 0;
};

std::vector<SeedCounts> GroupsOf(const Json& row) {
  std::vector<SeedCounts> groups;
  for (const auto& r : row["per_run"]) {
    Json counts = r;
    std::optional<long> seed;
    if (counts.contains("seed") && counts["seed"].is_number_integer()) seed = counts["seed"].get<long>();
    counts.erase("seed");
    auto rc = eval::RunCounts::FromJson(counts);
    if (!rc.ok()) continue;  // CheckExperiment rejected such input already
    auto it = std::find_if(groups.begin(), groups.end(), [&](const SeedCounts& g) { return g.seed == seed; });
    if (it == groups.end()) {
      groups.push_back({seed, {}, 0});
      it = groups.end() - 1;
    }
    it->counts += *rc;
    ++it->runs;
  }
  std::sort(groups.begin(), groups.end(), [](const SeedCounts& a, const SeedCounts& b) {
    return a.seed.value_or(-1) < b.seed.value_or(-1);
  });
  return groups;
}

long RowEpisodes(const Json& row) {
  long n = 0;
  for (const auto& r : row["per_run"]) n += r.value("episodes", 0L);
  return n;
}

Json RefJson(const CellRef& r) {
  return {{"table", r.table}, {"policy", r.policy}, {"test", r.test}, {"pedestrians", r.pedestrians},
          {"metric", r.metric}};
}

std::string KindName(Condition::Kind k) {
  switch (k) {
    case Condition::Kind::kAboveSeparated: return "above_separated";
    case Condition::Kind::kNotBelowSeparated: return "not_below_separated";
    case Condition::Kind::kAboveMean: return "above_mean";
    case Condition::Kind::kVerdictNotWorse: return "verdict_not_worse";
    case Condition::Kind::kVerdictReproduced: return "verdict_reproduced";
  }
  return "?";
}

// The metric entry of a cell of a group's ledger, or null when the cell is missing.
const Json* FindMetric(const Json& rows, const CellRef& ref) {
  for (const auto& r : rows) {
    if (r["table"] == ref.table && r["policy"] == ref.policy && r["test"] == ref.test &&
        r["pedestrians"] == ref.pedestrians) {
      if (!r["metrics"].contains(ref.metric)) return nullptr;
      const Json& m = r["metrics"][ref.metric];
      return m["verdict"] == "missing" ? nullptr : &m;
    }
  }
  return nullptr;
}

std::string Describe(const CellRef& ref, const Json* m) {
  std::string s = ref.policy + " " + ref.metric + " on " + ref.test + " (" + std::to_string(ref.pedestrians) +
                  (ref.table == "circle" ? ", circle crossing): " : ", Table " + ref.table + "): ");
  if (!m) return s + "not yet run";
  const auto ci = IntervalFrom((*m)["ci"]);
  return s + Fixed((*m)["mean"].get<double>()) + " [" + Fixed(ci.lo) + ", " + Fixed(ci.hi) + "]";
}

Json JudgeClaim(const Claim& claim, const Json& rows) {
  Json conditions = Json::array();
  bool any_fail = false, any_missing = false;
  for (const Condition& c : claim.conditions) {
    const bool pair = c.kind == Condition::Kind::kAboveSeparated || c.kind == Condition::Kind::kNotBelowSeparated ||
                      c.kind == Condition::Kind::kAboveMean;
    const Json* a = FindMetric(rows, c.a);
    const Json* b = pair ? FindMetric(rows, c.b) : nullptr;
    std::string result;
    std::string numbers = Describe(c.a, a);
    if (pair) numbers += "; " + Describe(c.b, b);
    if (!a || (pair && !b)) {
      result = "missing";
    } else {
      const auto ai = IntervalFrom((*a)["ci"]);
      bool ok = false;
      switch (c.kind) {
        case Condition::Kind::kAboveSeparated: ok = ai.lo > IntervalFrom((*b)["ci"]).hi; break;
        case Condition::Kind::kNotBelowSeparated: ok = ai.hi >= IntervalFrom((*b)["ci"]).lo; break;
        case Condition::Kind::kAboveMean: ok = (*a)["mean"].get<double>() > (*b)["mean"].get<double>(); break;
        case Condition::Kind::kVerdictNotWorse: ok = (*a)["verdict"] != "worse"; break;
        case Condition::Kind::kVerdictReproduced: ok = (*a)["verdict"] == "reproduced"; break;
      }
      if (!pair) {
        const auto pi = IntervalFrom((*a)["paper_ci"]);
        numbers += " against the paper's " + Fixed((*a)["paper"].get<double>()) + " [" + Fixed(pi.lo) + ", " +
                   Fixed(pi.hi) + "]: " + (*a)["verdict"].get<std::string>();
      }
      result = ok ? "holds" : "fails";
    }
    any_fail = any_fail || result == "fails";
    any_missing = any_missing || result == "missing";
    Json cj = {{"text", c.text}, {"kind", KindName(c.kind)}, {"a", RefJson(c.a)}, {"result", result},
               {"numbers", numbers}};
    if (pair) cj["b"] = RefJson(c.b);
    conditions.push_back(std::move(cj));
  }
  const std::string verdict = any_fail ? "does not hold" : any_missing ? "not yet run" : "holds";
  return {{"number", claim.number},          {"statement", claim.statement}, {"paper", claim.paper_numbers},
          {"verdict", verdict},              {"conditions", conditions}};
}

Json PolicyInfo(const Json& spec, const Json& p) {
  Json info = {{"name", p["name"]},
               {"paper_name", PaperPolicyName(p["name"].get<std::string>())},
               {"trained_on", TrainedOn(p)},
               {"group", ProfileGroup(spec, p)},
               {"eval_profile", EvalProfile(spec)}};
  if (p.contains("train") && p["train"].is_object()) {
    const Json& t = p["train"];
    info["train_profile"] = TrainProfile(p);
    info["env_steps"] = t.value("env_steps", Json());
    info["seeds"] = t.value("seeds", Json::array({1}));
    info["train_pedestrians"] = t.value("pedestrians", Json());
    if (t.contains("env")) info["train_env"] = t["env"];
    if (t.contains("sac")) info["sac"] = t["sac"];  // the learner's settings beyond the defaults
  } else if (p.contains("model")) {
    info["model"] = p["model"];
  } else {
    info["baseline"] = p.value("baseline", Json());
  }
  return info;
}

}  // namespace

Json BuildReport(const std::vector<PaperRow>& paper, const std::vector<ExperimentData>& experiments) {
  // Every (experiment, policy, results row), with its group and paper names.
  std::vector<Candidate> candidates;
  Json sources = Json::array();
  for (size_t e = 0; e < experiments.size(); ++e) {
    const ExperimentData& x = experiments[e];
    Json policies = Json::array();
    for (const auto& p : x.spec["policies"]) policies.push_back(PolicyInfo(x.spec, p));
    Json src = {{"id", x.id},
                {"name", x.spec.value("name", "")},
                {"description", x.spec.value("description", "")},
                {"source", x.source},
                {"table", ExperimentTable(x.spec)},
                {"eval_profile", EvalProfile(x.spec)},
                {"policies", policies}};
    if (x.spec.contains("evaluate") && x.spec["evaluate"].is_object()) {
      const Json& ev = x.spec["evaluate"];
      src["runs"] = ev.value("runs", Json());
      src["episodes"] = ev.value("episodes", Json());
      if (ev.contains("env")) src["eval_env"] = ev["env"];
    }
    sources.push_back(std::move(src));
    for (const auto& row : x.results["rows"]) {
      const std::string name = row["policy"];
      const Json* sp = nullptr;
      for (const auto& p : x.spec["policies"]) {
        if (p["name"] == name) sp = &p;
      }
      if (!sp) continue;
      Candidate c;
      c.experiment = e;
      c.paper_policy = PaperPolicyName(name);
      c.paper_layout = PaperLayoutName(row["layout"].get<std::string>());
      c.group = CircleGroup(ProfileGroup(x.spec, *sp), c.paper_layout);
      c.trained_on = TrainedOn(*sp);
      c.eval_profile = EvalProfile(x.spec);
      c.spec_policy = sp;
      c.row = &row;
      c.episodes = RowEpisodes(row);
      candidates.push_back(c);
    }
  }
  std::vector<std::string> groups = {"paper"};
  for (const auto& c : candidates) {
    if (std::find(groups.begin(), groups.end(), c.group) == groups.end()) groups.push_back(c.group);
  }
  // A baseline has no training profile: its figures under an evaluation profile also belong to the groups of
  // policies trained under another profile and evaluated under that one (the contact-collision ledger of a
  // T1 trained under the paper's pedestrians compares it with ROS-NAV evaluated the same way).
  const size_t measured = candidates.size();
  for (size_t i = 0; i < measured; ++i) {
    if (candidates[i].spec_policy->contains("train") || candidates[i].spec_policy->contains("model")) continue;
    const std::string suffix = ", evaluated " + candidates[i].eval_profile;
    for (const std::string& g : groups) {
      // (CIRCLE rows keep CircleGroup's placement.)
      if (g.rfind("trained ", 0) == 0 && g.size() > suffix.size() &&
          g.compare(g.size() - suffix.size(), suffix.size(), suffix) == 0 &&
          CircleGroup(g, candidates[i].paper_layout) == g) {
        Candidate copy = candidates[i];
        copy.group = g;
        candidates.push_back(copy);
      }
    }
  }
  std::sort(groups.begin() + 1, groups.end(), [](const std::string& a, const std::string& b) {
    if ((a == "courteous") != (b == "courteous")) return a == "courteous";
    return a < b;
  });

  Json profiles = Json::array();
  for (const std::string& group : groups) {
    Json rows = Json::array();
    std::set<const Json*> used_rows;
    std::map<std::string, int> counts = {{"reproduced", 0}, {"better", 0}, {"worse", 0}, {"missing", 0}};
    for (const PaperRow& pr : paper) {
      // The measurement of this paper row: same profile group, policy, layout, pedestrians and training
      // layouts; prefer one with episodes, then the experiment reproducing this very table, then the most
      // episodes, then the later experiment.
      const Candidate* best = nullptr;
      auto rank = [&](const Candidate& c) {
        return std::make_tuple(c.episodes > 0, ExperimentTable(experiments[c.experiment].spec) == pr.table,
                               c.episodes, c.experiment);
      };
      for (const auto& c : candidates) {
        if (c.group != group || c.paper_policy != pr.policy || c.paper_layout != pr.test ||
            (*c.row)["pedestrians"].get<int>() != pr.pedestrians || c.trained_on != pr.trained_on) {
          continue;
        }
        if (!best || rank(c) > rank(*best)) best = &c;
      }
      Json row = {{"table", pr.table},           {"policy", pr.policy},     {"trained_on", pr.trained_on},
                  {"test", pr.test},             {"pedestrians", pr.pedestrians}};
      std::vector<SeedCounts> seeds;
      if (best) {
        used_rows.insert(best->row);
        seeds = GroupsOf(*best->row);
        Json seed_list = Json::array();
        for (const auto& s : seeds) seed_list.push_back(s.seed ? Json(*s.seed) : Json());
        row["ours"] = {{"experiment", experiments[best->experiment].id},
                       {"policy", (*best->row)["policy"]},
                       {"layout", (*best->row)["layout"]},
                       {"seeds", seed_list},
                       {"complete", best->row->value("complete", true)},
                       {"jobs_done", best->row->value("jobs_done", Json())},
                       {"jobs_total", best->row->value("jobs_total", Json())},
                       {"env_steps", best->spec_policy->contains("train")
                                         ? (*best->spec_policy)["train"].value("env_steps", Json())
                                         : Json()}};
      } else {
        row["ours"] = nullptr;
      }
      Json metrics = Json::object();
      for (const auto& [metric, value] : pr.values) {
        Json m = {{"paper", value}};
        const Estimate est = seeds.empty() ? Estimate{} : EstimateMetric(seeds, metric);
        if (est.episodes == 0) {
          m["paper_ci"] = IntervalJson(PaperInterval(metric, value));
          m["verdict"] = "missing";
        } else {
          const eval::Interval paper_ci = PaperInterval(metric, value, est.sd_episode);
          m["paper_ci"] = IntervalJson(paper_ci);
          m["mean"] = est.mean;
          m["ci"] = IntervalJson(est.ci);
          m["seeds"] = est.seeds;
          m["runs"] = est.runs;
          m["episodes"] = est.episodes;
          m["n_eff"] = est.n_eff;
          Json per_seed = Json::array();
          for (const auto& s : seeds) {
            if (s.counts.episodes == 0) continue;
            per_seed.push_back(EstimateMetric({s}, metric).mean);
          }
          m["per_seed"] = per_seed;
          m["verdict"] = CellVerdict(metric, est.ci, paper_ci);
        }
        ++counts[m["verdict"].get<std::string>()];
        metrics[metric] = std::move(m);
      }
      row["metrics"] = std::move(metrics);
      rows.push_back(std::move(row));
    }
    Json claims = Json::array();
    std::map<std::string, int> claim_counts = {{"holds", 0}, {"does not hold", 0}, {"not yet run", 0}};
    for (const Claim& c : Claims()) {
      claims.push_back(JudgeClaim(c, rows));
      ++claim_counts[claims.back()["verdict"].get<std::string>()];
    }
    // Figures of this group that no paper cell asked for (training layouts, other baselines, ...).
    Json others = Json::array();
    for (const auto& c : candidates) {
      if (c.group != group || used_rows.count(c.row) || c.episodes == 0) continue;
      const std::vector<SeedCounts> seeds = GroupsOf(*c.row);
      Json o = {{"experiment", experiments[c.experiment].id},
                {"policy", (*c.row)["policy"]},
                {"trained_on", c.trained_on},
                {"layout", (*c.row)["layout"]},
                {"pedestrians", (*c.row)["pedestrians"]}};
      for (const char* metric : {"S", "C", "TO"}) {
        const Estimate est = EstimateMetric(seeds, metric);
        o[metric] = est.mean;
        o[std::string(metric) + "_ci"] = IntervalJson(est.ci);
        o["seeds"] = est.seeds;
        o["episodes"] = est.episodes;
      }
      others.push_back(std::move(o));
    }
    profiles.push_back({{"profile", group},
                        {"cells", counts},
                        {"claims_summary", claim_counts},
                        {"rows", rows},
                        {"claims", claims},
                        {"other_figures", others}});
  }
  return {{"format", "socnav-reproduction/1"},
          {"paper", "configs/paper/results.csv"},
          {"method", "docs/reproduction-method.md"},
          {"experiments", sources},
          {"profiles", profiles}};
}

namespace {

std::string Cell(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_integer()) return std::to_string(v.get<long long>());
  if (v.is_number()) return Fixed(v.get<double>(), 2);
  return v.dump();
}

std::string Range(const Json& ci, int digits = 1) {
  return "[" + Fixed(ci[0].get<double>(), digits) + ", " + Fixed(ci[1].get<double>(), digits) + "]";
}

// `unseeded`: what a run without a training seed is (a baseline, an exported model).
std::string SeedsText(const Json& seeds, const std::string& unseeded = "baseline") {
  std::string s;
  for (const auto& v : seeds) s += (s.empty() ? "" : ",") + (v.is_null() ? unseeded : Cell(v));
  return s;
}

std::string ProfileText(const Json& p) {
  const std::string eval = p.value("eval_profile", "paper");
  if (!p.contains("train_profile")) return "evaluated " + eval;
  const std::string train = p["train_profile"];
  return train == eval ? train : "trained " + train + ", evaluated " + eval;
}

std::string TableTitle(const std::string& t) {
  return t == "circle" ? "Circle crossing" : "Table " + t;
}

}  // namespace

std::string RenderMarkdown(const Json& report) {
  std::ostringstream os;
  os << "# Reproduction ledger: every cell and claim of the paper beside our measurements\n\n"
     << "Generated by `socnav-report` (server/report.cc) from the experiments listed under Sources and the "
        "paper's tables (`"
     << report.value("paper", "") << "`); regenerate it, do not edit it. How the intervals, the verdicts and "
     << "the claim tests are defined: `" << report.value("method", "") << "`.\n\n";
  if (report.contains("note") && report["note"].is_string()) os << report["note"].get<std::string>() << "\n\n";

  os << "## Sources\n\n";
  if (report["experiments"].empty()) {
    os << "No experiment was given: every cell is missing and every claim not yet run.\n\n";
  } else {
    os << "| experiment | spec name | read from | table | runs x episodes | policies (profile, seeds, env steps) |\n"
       << "|---|---|---|---|---|---|\n";
    for (const auto& e : report["experiments"]) {
      std::string pols;
      for (const auto& p : e["policies"]) {
        if (!pols.empty()) pols += "; ";
        pols += p["name"].get<std::string>() + " (" + ProfileText(p);
        if (p.contains("seeds")) pols += ", seeds " + SeedsText(p["seeds"]);
        if (p.contains("env_steps") && !p["env_steps"].is_null()) pols += ", " + Cell(p["env_steps"]) + " steps";
        if (p.contains("sac") && p["sac"].is_object() && !p["sac"].empty()) pols += ", sac " + p["sac"].dump();
        if (p.contains("baseline")) pols += ", baseline";
        if (p.contains("model")) pols += ", exported model " + Cell(p["model"]);
        pols += ")";
      }
      os << "| " << e["id"].get<std::string>() << " | " << e["name"].get<std::string>() << " | "
         << e["source"].get<std::string>() << " | " << Cell(e["table"]) << " | " << Cell(e.value("runs", Json()))
         << " x " << Cell(e.value("episodes", Json())) << " | " << pols << " |\n";
    }
    os << "\n";
    for (const auto& e : report["experiments"]) {
      const std::string d = e.value("description", "");
      if (!d.empty()) os << "- " << e["id"].get<std::string>() << ": " << d << "\n";
    }
    os << "\n";
  }

  for (const auto& g : report["profiles"]) {
    const std::string profile = g["profile"];
    const bool paper_profile = profile == "paper";
    os << "## Pedestrian profile: " << profile << "\n\n";
    const auto& c = g["cells"];
    const auto& k = g["claims_summary"];
    os << "Cells: " << c["reproduced"] << " reproduced, " << c["better"] << " better, " << c["worse"] << " worse, "
       << c["missing"] << " missing. Claims: " << k["holds"] << " hold, " << k["does not hold"]
       << " do not hold, " << k["not yet run"] << " not yet run.\n\n";
    os << "### Claims\n\n| claim | verdict |\n|---|---|\n";
    for (const auto& cl : g["claims"]) {
      os << "| " << cl["number"] << ". " << cl["statement"].get<std::string>() << " | **"
         << cl["verdict"].get<std::string>() << "** |\n";
    }
    os << "\n";
    for (const auto& cl : g["claims"]) {
      os << "**Claim " << cl["number"] << ": " << cl["verdict"].get<std::string>() << ".** "
         << cl["statement"].get<std::string>() << " Paper: " << cl["paper"].get<std::string>() << ".\n\n";
      for (const auto& cd : cl["conditions"]) {
        const std::string result = cd["result"] == "missing" ? "not yet run" : cd["result"].get<std::string>();
        os << "- " << result << ": " << cd["text"].get<std::string>() << ". "
           << cd["numbers"].get<std::string>() << ".\n";
      }
      os << "\n";
    }
    std::string table;
    bool any = false;
    for (const auto& r : g["rows"]) {
      if (!paper_profile && r["ours"].is_null()) continue;
      if (r["table"] != table) {
        table = r["table"];
        os << "### " << TableTitle(table) << "\n\n"
           << "| policy (ours) | trained on | test | peds | metric | paper [95 % at 300 ep.] | ours [95 %] | "
              "seeds | episodes | verdict |\n"
           << "|---|---|---|---|---|---|---|---|---|---|\n";
      }
      any = true;
      bool first = true;
      for (const char* metric : kMetrics) {
        if (!r["metrics"].contains(metric)) continue;
        const auto& m = r["metrics"][metric];
        const int digits = std::string(metric) == "PSO" ? 2 : 1;
        std::string who, trained, test, peds;
        if (first) {
          who = r["policy"].get<std::string>();
          if (!r["ours"].is_null()) {
            who += " (" + r["ours"]["policy"].get<std::string>() + ", " + r["ours"]["experiment"].get<std::string>();
            if (!r["ours"]["complete"].get<bool>()) {
              who += ", partial: " + Cell(r["ours"]["jobs_done"]) + " of " + Cell(r["ours"]["jobs_total"]) + " jobs";
            }
            who += ")";
          }
          trained = r["trained_on"];
          test = r["test"].get<std::string>();
          if (OurLayoutName(test) != test) test += " (" + OurLayoutName(test) + ")";
          peds = std::to_string(r["pedestrians"].get<int>());
        }
        first = false;
        os << "| " << who << " | " << trained << " | " << test << " | " << peds << " | " << metric << " | "
           << Fixed(m["paper"].get<double>(), digits) << " " << Range(m["paper_ci"], digits) << " | ";
        if (m["verdict"] == "missing") {
          os << "- | - | - | missing |\n";
          continue;
        }
        std::string per_seed;
        if (m["per_seed"].size() > 1) {
          for (const auto& v : m["per_seed"]) per_seed += (per_seed.empty() ? "" : " / ") + Fixed(v.get<double>(), digits);
          per_seed = " (" + per_seed + ")";
        }
        os << Fixed(m["mean"].get<double>(), digits) << " " << Range(m["ci"], digits) << per_seed << " | "
           << SeedsText(r["ours"]["seeds"], r["trained_on"] == "none" ? "baseline" : "model") << " | " << m["episodes"] << " | " << m["verdict"].get<std::string>()
           << " |\n";
      }
    }
    if (any) os << "\n";
    if (!paper_profile && !any) os << "No cell of the paper's tables was measured under this profile.\n\n";
    if (!paper_profile && any) {
      os << "(Rows of the paper's tables not measured under this profile are left out.)\n\n";
    }
    if (!g["other_figures"].empty()) {
      os << "### Other figures under this profile (no cell of the paper's tables)\n\n"
         << "| policy | trained on | layout | peds | experiment | seeds | episodes | S [95 %] | C [95 %] | TO [95 %] |\n"
         << "|---|---|---|---|---|---|---|---|---|---|\n";
      for (const auto& o : g["other_figures"]) {
        os << "| " << o["policy"].get<std::string>() << " | " << o["trained_on"].get<std::string>() << " | "
           << o["layout"].get<std::string>() << " | " << o["pedestrians"] << " | "
           << o["experiment"].get<std::string>() << " | " << o["seeds"] << " | " << o["episodes"] << " | "
           << Fixed(o["S"].get<double>()) << " " << Range(o["S_ci"]) << " | " << Fixed(o["C"].get<double>()) << " "
           << Range(o["C_ci"]) << " | " << Fixed(o["TO"].get<double>()) << " " << Range(o["TO_ci"]) << " |\n";
      }
      os << "\n";
    }
  }
  return os.str();
}

}  // namespace socnav::server::report
