// The paper-style results table and the curves of one experiment, as JSON (and CSV), from the store.
#pragma once

#include <string>
#include <vector>

#include "core/base/status.h"
#include "server/report.h"
#include "server/store.h"

namespace socnav::server {

// {"experiment", "rows": [...]} as in docs/api.md: one row per policy x evaluated cell, pooled over the runs of
// every succeeded eval job of that policy (all its seeds). Cells with nothing finished yet have "runs": 0 and
// null metrics; "jobs_done" / "jobs_total" say how far the cell is. "per_run" lists every run's counts with
// the training seed it came from (null for a baseline), which the reproduction report needs.
Json ResultsTable(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs);
// The same table as CSV (header policy,layout,pedestrians,runs,episodes,S,C,PC,OC,TO,PSO,S_lo,S_hi,...).
std::string ResultsCsv(const Json& table);
// {"experiment", "series": [{"policy", "seed", "job", "name", "points": [[step, value, wall_time], ...]}]}
Json CurvesJson(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs, int max_points,
                const std::string& series_filter);

// The reproduction report's inputs from the store: the experiments named in `ids` ("exp-000001,exp-000002";
// empty: every stored experiment, oldest first), each with its spec and results table. An unknown or
// malformed id is an error naming it (the message starts with "no experiment" for an unknown one).
Result<std::vector<report::ExperimentData>> StoredExperiments(Store& store, const std::string& ids,
                                                              const std::string& source);

}  // namespace socnav::server
