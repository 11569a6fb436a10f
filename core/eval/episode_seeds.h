// Episode seeds of the evaluation protocol: a function of (root seed, layout, pedestrians, run, episode) only,
// never of the policy, so that every policy meets the same episodes.
#pragma once

#include <cstdint>
#include <string>

#include "core/base/rng.h"

namespace socnav::eval {

// FNV-1a of the layout name: stable across platforms and standard libraries (std::hash is not).
inline uint64_t NameHash(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ULL;
  return h;
}

inline uint64_t EpisodeSeed(uint64_t seed, const std::string& layout, int pedestrians, int run, int episode) {
  uint64_t s = DeriveSeed(seed, NameHash(layout));
  s = DeriveSeed(s, static_cast<uint64_t>(pedestrians));
  s = DeriveSeed(s, static_cast<uint64_t>(run));
  return DeriveSeed(s, static_cast<uint64_t>(episode));
}

// The seed of an episode's `attempt`-th redraw (attempt >= 1), for an episode whose first draw cannot be set up
// (its pedestrians do not fit beside the robot's start): still a function of the cell, run and episode only.
inline uint64_t RedrawSeed(uint64_t episode_seed, int attempt) {
  return DeriveSeed(episode_seed, static_cast<uint64_t>(attempt));
}

}  // namespace socnav::eval
