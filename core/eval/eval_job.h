// Evaluation jobs: a policy x cells (layout, pedestrian count) x runs x episodes on fixed episode seeds
// (docs/jobs.md, "Eval"). No torch: SAC policies run through the plain C++ actor of policy.json.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "core/base/job_sink.h"
#include "core/base/status.h"

namespace socnav::env { class NavEnv; }

namespace socnav::eval {

// Resets `env` for the protocol's episode `episode_seed` (EpisodeSeed) with `pedestrians`. A first draw that
// cannot be set up (its pedestrians do not fit beside the robot's start, no start and goal with a path) is
// drawn again from RedrawSeed, up to env::kEpisodeSetupDraws draws in all; an episode that can is its first draw.
// Whether a draw can be set up depends on the seed and the layout only, so every policy meets the same
// episodes. *seed (when given) receives the seed the episode runs from; *redraws (when given) grows by the
// extra draws. After the last failed draw the error is the setup's, saying how many draws were made.
Status ResetProtocolEpisode(env::NavEnv& env, uint64_t episode_seed, int pedestrians, uint64_t* seed = nullptr,
                            long* redraws = nullptr);

// Checks an eval spec without running it: every key known, values in range, layouts loadable, the policy
// file readable (type "sac") or the baseline registered (type "baseline"). Errors name the field.
Status ValidateEvalJob(const nlohmann::json& spec);

// Runs every episode of the spec and returns the result table (also written as WorkDir()/result.json and
// handed to sink.Artifact("result.json", ...)); recorded episodes go to sink.Artifact("episodes/NAME.json").
// Episode seeds depend only on (seed, layout, pedestrians, run, episode), never on the policy. Stops early
// with an error starting "stopped" when sink.StopRequested() turns true.
Result<nlohmann::json> RunEvalJob(const nlohmann::json& spec, JobSink& sink);

}  // namespace socnav::eval
