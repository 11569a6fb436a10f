// The paper-style results table and the curves of one experiment, as JSON (and CSV), from the store.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "core/base/status.h"
#include "server/report.h"
#include "server/store.h"

namespace socnav::server {

// {"experiment", "rows": [...]} as in docs/api.md: one row per policy x evaluated cell, pooled over the runs of
// every succeeded eval job of that policy (all its seeds). Cells with nothing finished yet have "runs": 0 and
// null metrics; "jobs_done" / "jobs_total" say how far the cell is. "per_run" lists every run's counts with
// the training seed it came from (null for a baseline), which the reproduction report needs. "families":
// per policy, pedestrian count and procedural family (rows name procedural layouts PROC-<seed>; the family
// is the seed range: test, validation, or training and the rest) with two or more cells, the distribution
// of S (%) over them (eval::LayoutDistribution; "layouts" counts the cells with results, "cells" all).
Json ResultsTable(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs);
// The same table as CSV (header policy,layout,pedestrians,runs,episodes,S,C,PC,OC,TO,PSO,S_lo,S_hi,...).
std::string ResultsCsv(const Json& table);
// {"experiment", "series": [{"policy", "seed", "job", "name", "points": [[step, value, wall_time], ...]}]}
Json CurvesJson(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs, int max_points,
                const std::string& series_filter);

// Downsampled curves by (series, points), each kept until its series grows. A stored series only grows (a
// resumed attempt adds no step twice), so (n, max_step) identify its contents: a curve computed for them is
// reused until a new point arrives. A finished experiment's curves are computed once; a running one's, once
// per new batch of metrics. At most `max_bytes` of serialised points are kept (least recently used leave).
// Thread-safe.
class CurveCache {
 public:
  explicit CurveCache(size_t max_bytes = 64u << 20) : max_bytes_(max_bytes) {}
  // The JSON text of the series' points ([[step, value, wall_time], ...]) at most max_points long.
  std::shared_ptr<const std::string> Points(Store& store, const SeriesInfo& series, int max_points);
  size_t bytes() const;
  int64_t hits() const;
  int64_t misses() const;

 private:
  struct Entry {
    int64_t n = 0, max_step = 0;
    std::shared_ptr<const std::string> text;
    uint64_t used = 0;
  };
  size_t max_bytes_;
  mutable std::mutex mutex_;
  std::map<std::pair<int64_t, int>, Entry> entries_;
  size_t bytes_ = 0;
  uint64_t clock_ = 0;
  int64_t hits_ = 0, misses_ = 0;
};

// CurvesJson's document as its JSON text (byte for byte CurvesJson(...).dump() with invalid UTF-8 replaced),
// built from the cache's series texts: no per-point JSON values on a cache hit.
std::string CurvesBody(Store& store, CurveCache& cache, const ExperimentRow& experiment,
                       const std::vector<JobRow>& jobs, int max_points, const std::string& series_filter);

// The reproduction report's inputs from the store: the experiments named in `ids` ("exp-000001,exp-000002";
// empty: every stored experiment, oldest first), each with its spec and results table. An unknown or
// malformed id is an error naming it (the message starts with "no experiment" for an unknown one).
Result<std::vector<report::ExperimentData>> StoredExperiments(Store& store, const std::string& ids,
                                                              const std::string& source);

}  // namespace socnav::server
