// The paper-style results table and the curves of one experiment, as JSON (and CSV), from the store.
#pragma once

#include <string>
#include <vector>

#include "server/store.h"

namespace socnav::server {

// {"experiment", "rows": [...]} as in docs/api.md: one row per policy x evaluated cell, pooled over the runs of
// every succeeded eval job of that policy (all its seeds). Cells with nothing finished yet have "runs": 0 and
// null metrics; "jobs_done" / "jobs_total" say how far the cell is.
Json ResultsTable(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs);
// The same table as CSV (header policy,layout,pedestrians,runs,episodes,S,C,PC,OC,TO,PSO,S_lo,S_hi,...).
std::string ResultsCsv(const Json& table);
// {"experiment", "series": [{"policy", "seed", "job", "name", "points": [[step, value, wall_time], ...]}]}
Json CurvesJson(Store& store, const ExperimentRow& experiment, const std::vector<JobRow>& jobs, int max_points,
                const std::string& series_filter);

}  // namespace socnav::server
