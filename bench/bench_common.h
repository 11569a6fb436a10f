// What the benchmark programs share: the machine's name for their JSON, and a layout's scene.
#pragma once
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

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

}  // namespace socnav::bench
