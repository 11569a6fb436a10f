// socnav-layouts: checks and draws the shipped layouts.
//
//   socnav-layouts check          loads every layout in LayoutDir() and prints its summary or its error
//   socnav-layouts svg OUTDIR     writes OUTDIR/NAME.svg for every layout (docs/layouts/ holds the committed ones)
//   socnav-layouts proc FIRST COUNT [OUTDIR] [--json]
//                                 generates PROC-FIRST .. PROC-(FIRST+COUNT-1), prints each one's summary and
//                                 features (or one JSON line each), optionally draws OUTDIR/PROC-SEED.svg, and
//                                 the generation time
//   socnav-layouts flat FIRST COUNT [OUTDIR] [--json]
//                                 the same for the apartments FLAT-FIRST .. FLAT-(FIRST+COUNT-1)
//   socnav-layouts rooms FIRST COUNT [OUTDIR] [--json]
//                                 the same for the apartments of rooms ROOMS-FIRST .. ROOMS-(FIRST+COUNT-1)
//
// Exit status 0 when every layout loaded (and every picture was written), 1 otherwise, 2 on bad usage.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/layout/layout.h"
#include "core/layout/procedural.h"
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
  std::fprintf(stderr, "usage: socnav-layouts check\n       socnav-layouts svg OUTDIR\n"
                       "       socnav-layouts proc FIRST COUNT [OUTDIR] [--json]\n"
                       "       socnav-layouts flat FIRST COUNT [OUTDIR] [--json]\n"
                       "       socnav-layouts rooms FIRST COUNT [OUTDIR] [--json]\n");
  return 2;
}

// family: "proc", "flat" or "rooms".
int Proc(int argc, char** argv, const std::string& family) {
  std::vector<std::string> args;
  bool json = false;
  for (int i = 2; i < argc; ++i) {
    if (std::string(argv[i]) == "--json") json = true;
    else args.push_back(argv[i]);
  }
  if (args.size() < 2 || args.size() > 3) return Usage();
  char* end = nullptr;
  const unsigned long long first = std::strtoull(args[0].c_str(), &end, 10);
  if (*end) return Usage();
  const long count = std::strtol(args[1].c_str(), &end, 10);
  if (*end || count < 1 || count > 100000) return Usage();
  int failures = 0;
  double total_ms = 0.0, worst_ms = 0.0;
  for (long k = 0; k < count; ++k) {
    const uint64_t seed = first + static_cast<unsigned long long>(k);
    const std::string name = family == "flat"    ? socnav::layout::FlatName(seed)
                             : family == "rooms" ? socnav::layout::RoomsName(seed)
                                                 : socnav::layout::ProcName(seed);
    const auto t0 = std::chrono::steady_clock::now();
    auto g = socnav::layout::GenerateNamed(name);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    total_ms += ms;
    worst_ms = std::max(worst_ms, ms);
    if (!g.ok()) {
      std::printf("%-14s ERROR %s\n", name.c_str(), g.status().message().c_str());
      ++failures;
      continue;
    }
    if (json) {
      std::printf("%s\n", nlohmann::json({{"name", name}, {"features", g->features.ToJson()},
                                           {"obstacles", g->layout->obstacles.size()},
                                           {"routes", g->layout->robot_routes.size()},
                                           {"ms", ms}}).dump().c_str());
    } else {
      PrintSummary(*g->layout);
      std::printf("    %s  (%.1f ms)\n", g->features.ToJson().dump().c_str(), ms);
    }
    if (args.size() == 3) {
      std::error_code ec;
      std::filesystem::create_directories(args[2], ec);
      std::ofstream file(std::filesystem::path(args[2]) / (name + ".svg"));
      file << socnav::layout::RenderLayoutSvg(*g->layout);
      if (!file) ++failures;
    }
  }
  std::fprintf(stderr, "%ld layouts, %d failed, generation %.1f ms mean, %.1f ms worst\n", count, failures,
               total_ms / count, worst_ms);
  return failures == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Usage();
  const std::string command = argv[1];
  if (command == "proc" || command == "flat" || command == "rooms") return Proc(argc, argv, command);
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
