// What the benchmark programs share: the machine's name for their JSON, and a layout's scene.
#pragma once
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/env/nav_env.h"
#include "core/env/scene.h"
#include "core/layout/layout.h"

namespace socnav::bench {

// The CPU's model name from /proc/cpuinfo ("unknown" where it has none).
inline std::string CpuName() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown";
}

// Prints a benchmark's figures as one JSON document: the machine, the benchmark's name, its results.
inline void PrintJson(const std::string& benchmark, const nlohmann::json& results) {
  const nlohmann::json out = {{"machine", {{"cpu", CpuName()}, {"cores", std::thread::hardware_concurrency()}}},
                              {"benchmark", benchmark},
                              {"results", results}};
  std::printf("%s\n", out.dump(2).c_str());
}

// The scene of the named layout under `config`; null, with the reason on stderr, when the layout does not
// load or compile.
inline std::shared_ptr<const env::Scene> LoadScene(const std::string& name, const env::EnvConfig& config) {
  auto layout = layout::LoadNamed(name);
  if (!layout.ok()) {
    std::fprintf(stderr, "%s\n", layout.status().message().c_str());
    return nullptr;
  }
  auto scene = env::BuildScene(*layout, config);
  if (!scene.ok()) {
    std::fprintf(stderr, "%s\n", scene.status().message().c_str());
    return nullptr;
  }
  return *scene;
}

// Whether `only` (a --layout value; empty: every workload) names the layout of one of `workloads` (items
// with a `layout` name); otherwise says so on stderr, listing them, and returns false.
template <typename Workloads>
bool KnownWorkloadLayout(const char* program, const std::string& only, const Workloads& workloads) {
  std::string names;
  for (const auto& w : workloads) {
    if (only.empty() || only == w.layout) return true;
    if (names.find(w.layout) == std::string::npos) names += std::string(names.empty() ? "" : ", ") + w.layout;
  }
  std::fprintf(stderr, "%s: --layout %s is none of the workloads' (%s)\n", program, only.c_str(), names.c_str());
  return false;
}

}  // namespace socnav::bench
