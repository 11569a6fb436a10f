// socnav-layouts: checks and draws the shipped layouts.
//
//   socnav-layouts check          loads every layout in LayoutDir() and prints its summary or its error
//   socnav-layouts svg OUTDIR     writes OUTDIR/NAME.svg for every layout (docs/layouts/ holds the committed ones)
//
// Exit status 0 when every layout loaded (and every picture was written), 1 otherwise, 2 on bad usage.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/layout/layout.h"
#include "core/layout/svg.h"

namespace {

using socnav::layout::Layout;

void PrintSummary(const Layout& l) {
  // The world's border is 4 of the obstacles.
  std::printf("%-8s %s  obstacles %zu (walls %zu)  segments %zu  routes %zu%s  pedestrians %d (max %d)  "
              "areas %zu start, %zu end\n",
              l.name.c_str(), l.test ? "test " : "train", l.obstacles.size(), l.obstacles.size() - 4,
              l.segments.size(), l.robot_routes.size(), l.routes_reversible ? " reversible" : "",
              l.default_pedestrians, l.max_pedestrians, l.pedestrian_starts.size(), l.pedestrian_ends.size());
}

int Usage() {
  std::fprintf(stderr, "usage: socnav-layouts check\n       socnav-layouts svg OUTDIR\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Usage();
  const std::string command = argv[1];
  if (command != "check" && command != "svg") return Usage();
  if (command == "svg" && argc != 3) return Usage();
  if (command == "check" && argc != 2) return Usage();
  const std::string dir = socnav::layout::LayoutDir();
  const auto names = socnav::layout::LayoutNames();
  if (names.empty()) {
    std::fprintf(stderr, "no layouts in %s\n", dir.c_str());
    return 1;
  }
  int failures = 0;
  for (const std::string& name : names) {
    const std::string path = dir + "/" + name + ".json";
    auto loaded = socnav::layout::LoadLayoutFile(path);
    if (!loaded.ok()) {
      std::printf("%-8s ERROR %s\n", name.c_str(), loaded.status().message().c_str());
      ++failures;
      continue;
    }
    const Layout& layout = **loaded;
    if (layout.name != name) {
      std::printf("%-8s ERROR %s: name \"%s\" differs from the file name\n", name.c_str(), path.c_str(),
                  layout.name.c_str());
      ++failures;
      continue;
    }
    if (command == "check") {
      PrintSummary(layout);
      continue;
    }
    const std::filesystem::path out_dir = argv[2];
    std::error_code ec;
    std::filesystem::create_directories(out_dir, ec);
    const std::filesystem::path out = out_dir / (name + ".svg");
    std::ofstream file(out);
    file << socnav::layout::RenderLayoutSvg(layout);
    if (!file) {
      std::printf("%-8s ERROR cannot write %s\n", name.c_str(), out.string().c_str());
      ++failures;
      continue;
    }
    std::printf("%-8s -> %s\n", name.c_str(), out.string().c_str());
  }
  return failures == 0 ? 0 : 1;
}
