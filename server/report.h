// The reproduction report: every cell of the paper's tables (configs/paper/results.csv) beside what finished
// experiments measured, a verdict per cell and one per claim of the paper (docs/reproduction-method.md).
//
// Library socnav_report: nlohmann_json and socnav_eval_stats only (no store, no HTTP), so that socnavd
// (GET /v1/report), the socnav-report command and tests build the same report from the same inputs: the
// paper's table and, per experiment, its spec and its results table as GET /v1/experiments/{id}/results
// serves it (rows with "per_run" counts). The report is a pure function of those inputs.
//
// The claims and their tests are fixed in report.cc (Claims()), written before any result they judge; the
// method, the verdict rule and the name mapping are documented in docs/reproduction-method.md.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"
#include "core/eval/stats.h"

namespace socnav::server::report {

using Json = nlohmann::json;

// The metrics of the paper's tables, in column order. S is better higher; the others better lower.
extern const char* const kMetrics[6];
bool HigherIsBetter(const std::string& metric);

// One row of results.csv: table,policy,trained_on,test,pedestrians,S,C,PC,OC,TO,PSO (rates in %, PSO cm).
struct PaperRow {
  std::string table;       // "I", "II", "III", "IV", "circle"
  std::string policy;      // the paper's name: "PI_T1", "ROS-NAV", "SARL"
  std::string trained_on;  // "WALLS-A+B+F", "MESH-MARKET", "none"
  std::string test;        // the paper's layout name: "WALLS-H", "MESH-HOME", "CIRCLE"
  int pedestrians = 0;
  std::map<std::string, double> values;  // metric -> value; metrics left empty in the CSV are absent
};

// Parses the CSV text; errors name the line and column.
Result<std::vector<PaperRow>> ParsePaperTable(const std::string& csv);
// configs/paper/results.csv as it was when this binary was built.
const std::string& BundledPaperTable();

// Name mapping (docs/reproduction-method.md, "Names"). The paper's policy "PI_X" is our policy "X"; the
// paper's MESH-MARKET / MESH-HOME (3D scans) are our REAL-MARKET / REAL-HOME floor plans, and a policy
// trained there may carry either name. Returns "" for a name the paper has no counterpart of.
std::string PaperPolicyName(const std::string& ours);
std::string PaperLayoutName(const std::string& ours);
std::string OurLayoutName(const std::string& paper);
// What a spec policy was trained on, in the paper's spelling: set "T1" -> "WALLS-A+B+F", layouts
// ["REAL-HOME"] -> "MESH-HOME", a baseline -> "none", an exported model -> "model NAME" (its training is not
// in the spec, so it stands for no paper policy).
std::string TrainedOn(const Json& spec_policy);

// The pedestrian profile a spec's policy was trained and evaluated under ("paper" where the spec names
// none), and the group of the report its figures belong to: the evaluation profile, or
// "trained <a>, evaluated <b>" when the two differ.
std::string TrainProfile(const Json& spec_policy);
std::string EvalProfile(const Json& spec);
std::string ProfileGroup(const Json& spec, const Json& spec_policy);

// The paper table an experiment reproduces, from its spec's name: "Table II" as a word in it ("Paper suite:
// Table II, ...") -> "II"; a name beginning "Circle" -> "circle"; "" for any other name ("Tables II-IV").
std::string ExperimentTable(const Json& spec);

// One finished (or partly finished) experiment.
struct ExperimentData {
  std::string id;      // "exp-000004", or the folder name of an exported experiment
  std::string source;  // where it was read from, shown in the report
  Json spec;           // the experiment spec as submitted
  Json results;        // GET /v1/experiments/{id}/results
};
// Checks the parts the report reads (spec.policies[].name, results.rows[] with per_run counts); the error
// names the experiment and the field.
Status CheckExperiment(const ExperimentData& e);

// One seed's (or a baseline's) counts for a cell, pooled over its runs.
struct SeedCounts {
  std::optional<long> seed;  // nullopt: a baseline (no training seed)
  eval::RunCounts counts;
  int runs = 0;
};

// Our estimate of one metric of one cell.
struct Estimate {
  double mean = 0;         // mean over seeds of each seed's value (its pooled episodes)
  eval::Interval ci;       // 95 %, over seeds and episodes (docs/reproduction-method.md)
  double n_eff = 0;        // rates: the effective number of episodes the interval stands for
  double sd_episode = 0;   // PSO: per-episode standard deviation, pooled (cm)
  int seeds = 0;           // groups behind the mean (a baseline counts as 1)
  int runs = 0;
  long episodes = 0;
};
// The estimate of `metric` from per-seed counts (at least one with episodes > 0).
Estimate EstimateMetric(const std::vector<SeedCounts>& groups, const std::string& metric);

// The paper's own 95 % interval for its value: rates, the Wilson interval of p = value at 300 episodes;
// PSO, value +- 1.96 * sd / sqrt(300) with sd = max(value, our per-episode sd) (the paper gives no spread).
eval::Interval PaperInterval(const std::string& metric, double value, double our_sd_episode = 0);

// "reproduced" when the two intervals overlap (the paper's value lies in ours widened by the paper's
// interval), else "better" / "worse" by the metric's direction.
std::string CellVerdict(const std::string& metric, const eval::Interval& ours, const eval::Interval& paper);

// A claim of the paper as a list of conditions, all of which must hold.
struct CellRef {
  std::string table, policy, test;  // the paper's names
  int pedestrians = 0;
  std::string metric;
};
struct Condition {
  enum class Kind {
    kAboveSeparated,     // a's interval lies wholly above b's (a.lo > b.hi)
    kNotBelowSeparated,  // a's interval does not lie wholly below b's (a.hi >= b.lo)
    kAboveMean,          // a's mean above b's mean
    kVerdictNotWorse,    // a's cell verdict is "reproduced" or "better"
    kVerdictReproduced,  // a's cell verdict is "reproduced"
  };
  Kind kind;
  CellRef a;
  CellRef b;         // unused by the verdict kinds
  std::string text;  // the test in words
};
struct Claim {
  int number = 0;
  std::string statement;  // PAPER.md's wording
  std::string paper_numbers;
  std::vector<Condition> conditions;
};
const std::vector<Claim>& Claims();

// The whole report (format "socnav-reproduction/1", docs/reproduction-method.md "The report's JSON").
Json BuildReport(const std::vector<PaperRow>& paper, const std::vector<ExperimentData>& experiments);
// docs/reproduction.md from BuildReport's JSON.
std::string RenderMarkdown(const Json& report);

}  // namespace socnav::server::report
