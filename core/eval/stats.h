// Evaluation statistics: per-run episode counts pooled into the paper's metrics with 95% intervals.
//
// Library socnav_eval_stats: depends on nlohmann_json only (and the header-only core/base/status.h), so the
// server can pool results over runs and seeds without linking the simulator.
//
// Metrics of a cell (paper, Sec. V): S, C, PC, OC, TO in % of episodes; PSO in cm (mean over episodes of the
// per-episode mean personal-space overlap); path_length (m) and time_to_goal (s) averaged over successes.
// Rates are pooled over every episode of every run (equal to the mean over runs when runs have equal
// episode counts, as in the paper's "mean over 3 runs of 100 episodes"); their intervals are Wilson score
// intervals on the pooled counts. PSO's interval is the normal interval on the mean over episodes.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::eval {

// What one run of one cell counted. Every episode has exactly one outcome:
// success + pedestrian_collision + obstacle_collision + timeout == episodes.
struct RunCounts {
  int run = 0;
  long episodes = 0;
  long success = 0;
  long pedestrian_collision = 0;
  long obstacle_collision = 0;
  long timeout = 0;
  double pso_sum = 0.0;            // sum over episodes of the episode's PSO, cm
  double pso_sumsq = 0.0;          // sum over episodes of PSO^2, cm^2
  double path_length_sum = 0.0;    // m, over successful episodes only
  double time_to_goal_sum = 0.0;   // s, over successful episodes only

  // The docs/jobs.md form {"run", "episodes", "success", ...}; FromJson rejects unknown keys, negative
  // counts and counts that do not add up.
  nlohmann::json ToJson() const;
  static Result<RunCounts> FromJson(const nlohmann::json& j, const std::string& path = "run");
  RunCounts& operator+=(const RunCounts& other);  // pools counts (keeps this run number)
};

struct Interval {
  double lo = 0.0;
  double hi = 0.0;
};

// The two-sided 95% Wilson score interval of a proportion k / n, as fractions in [0, 1]; n must be >= 0 and
// 0 <= k <= n. n == 0 gives [0, 1].
Interval WilsonInterval(long k, long n, double z = 1.959963984540054);

// A cell's pooled metrics.
struct CellSummary {
  int runs = 0;
  long episodes = 0;
  double S = 0, C = 0, PC = 0, OC = 0, TO = 0;           // %
  Interval S_ci, C_ci, PC_ci, OC_ci, TO_ci;              // %
  double PSO = 0;                                        // cm
  Interval PSO_ci;                                       // cm, mean +- z * sd / sqrt(n), clipped at 0
  double path_length = 0;                                // m, mean over successes (0 without any)
  double time_to_goal = 0;                               // s, mean over successes (0 without any)
  std::vector<double> S_runs;                            // % per run, in input order
  double S_run_std = 0;                                  // sample std of S_runs (0 for one run)

  // {"runs", "episodes", "S", "C", ..., "S_ci": [lo, hi], ..., "PSO_ci", "path_length", "time_to_goal",
  //  "S_runs", "S_run_std"}
  nlohmann::json ToJson() const;
};

// Pools any number of runs (of one cell, possibly of several training seeds).
CellSummary Summarize(const std::vector<RunCounts>& runs);

// Reads the "runs" array of a result row (docs/jobs.md) and summarises it. Errors name the field.
Result<CellSummary> SummarizeJson(const nlohmann::json& runs_array, const std::string& path = "runs");

// A metric's distribution over many layouts (one value per layout, e.g. S of each procedural test layout):
// {"layouts", "mean", "median", "q25", "q75", "p10" (linear-interpolated quantiles), "worst_decile_mean" (the
// mean of the lowest tenth of the values, at least one), "min"}; the statistics are null when `values` is
// empty.
nlohmann::json LayoutDistribution(std::vector<double> values);

}  // namespace socnav::eval
