#include "core/layout/map_import.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "core/base/rng.h"
#include "core/geom/geom.h"

namespace socnav::layout {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// An office floor 20 x 12 m at 0.05 m/pixel: 0.1 m outer walls, a 2 m corridor along the middle, four
// offices above and three below it behind 0.9 m doors, a 0.4 m pillar in the corridor. `noisy` adds what a
// SLAM map has: 1500 speckles of 1-3 pixels in free space and one-pixel bumps along 30 % of the wall faces.
OccupancyMap Office(bool noisy) {
  OccupancyMap m;
  m.resolution = 0.05;
  m.width = 400, m.height = 240;
  m.solid.assign(static_cast<size_t>(m.width) * m.height, 0);
  auto fill = [&](double x0, double y0, double x1, double y1, uint8_t v) {
    for (int iy = static_cast<int>(std::round(y0 / 0.05)); iy < static_cast<int>(std::round(y1 / 0.05)); ++iy) {
      for (int ix = static_cast<int>(std::round(x0 / 0.05)); ix < static_cast<int>(std::round(x1 / 0.05)); ++ix) {
        if (ix >= 0 && iy >= 0 && ix < m.width && iy < m.height) m.solid[static_cast<size_t>(iy) * m.width + ix] = v;
      }
    }
  };
  fill(0, 0, 20, 0.1, 1), fill(0, 11.9, 20, 12, 1), fill(0, 0, 0.1, 12, 1), fill(19.9, 0, 20, 12, 1);
  fill(0, 4.9, 20, 5.0, 1), fill(0, 7.0, 20, 7.1, 1);  // corridor y 5..7
  for (double x : {5.0, 10.0, 15.0}) fill(x, 7.1, x + 0.1, 11.9, 1);  // four offices above
  for (double x : {6.6, 13.3}) fill(x, 0.1, x + 0.1, 4.9, 1);          // three below
  for (double x : {2.0, 7.0, 12.0, 17.0}) fill(x, 7.0, x + 0.9, 7.1, 0);  // doors
  for (double x : {3.0, 9.5, 16.0}) fill(x, 4.9, x + 0.9, 5.0, 0);
  fill(9.8, 5.8, 10.2, 6.2, 1);  // pillar
  if (!noisy) return m;
  Rng rng(5);
  const OccupancyMap clean = m;
  for (int k = 0; k < 1500;) {
    const int ix = static_cast<int>(rng.Index(m.width)), iy = static_cast<int>(rng.Index(m.height));
    const int s = 1 + static_cast<int>(rng.Index(3));
    bool clear = true;
    for (int dy = -2; dy <= s + 1; ++dy) {
      for (int dx = -2; dx <= s + 1; ++dx) clear = clear && !m.Solid(ix + dx, iy + dy);
    }
    if (!clear) continue;
    for (int dy = 0; dy < s; ++dy) {
      for (int dx = 0; dx < s; ++dx) m.solid[static_cast<size_t>(iy + dy) * m.width + ix + dx] = 1;
    }
    ++k;
  }
  for (int iy = 1; iy < m.height - 1; ++iy) {
    for (int ix = 1; ix < m.width - 1; ++ix) {
      const size_t i = static_cast<size_t>(iy) * m.width + ix;
      const bool by_wall = clean.Solid(ix - 1, iy) || clean.Solid(ix + 1, iy) || clean.Solid(ix, iy - 1) ||
                           clean.Solid(ix, iy + 1);
      if (!clean.solid[i] && by_wall && rng.Uniform() < 0.3) m.solid[i] = 1;
    }
  }
  return m;
}

double DistanceToLoops(const Vec2& p, const std::vector<geom::Polygon>& loops) {
  double best = 1e300;
  for (const auto& poly : loops) {
    for (size_t i = 0; i < poly.size(); ++i) best = std::min(best, geom::DistanceToSegment(p, poly[i], poly[(i + 1) % poly.size()]));
  }
  return best;
}

TEST(MapImport, NoisyOfficeBecomesTensOfWallsWithinTheBound) {
  const OccupancyMap clean = Office(false);
  OccupancyMap noisy = Office(true);
  const auto raw = TraceOutlines(noisy, 0.05);
  const MapImportParams p;
  const CleanReport report = CleanMap(noisy, p.speckle_size, p.hole_size);
  EXPECT_EQ(report.speckles_removed, 1500);
  const auto walls = TraceOutlines(noisy, p.tolerance);
  const auto truth = TraceOutlines(clean, 0.0);
  EXPECT_GT(raw.size(), 1500u) << "the noisy map as it is";
  EXPECT_LT(walls.size(), 40u) << "cleaned: tens of loops";
  size_t vertices = 0;
  for (const auto& w : walls) vertices += w.size();
  EXPECT_LT(vertices, 1500u);
  // Simplification error in metres: the cleaned walls are within tolerance + the one-pixel bumps of the true
  // walls, and every true wall corner lies that close to a cleaned wall.
  const double bound = p.tolerance + clean.resolution + 1e-9;
  double worst = 0;
  for (const auto& w : walls) {
    for (const Vec2& v : w) {
      const double e = DistanceToLoops(v, truth);
      EXPECT_LE(e, bound) << "cleaned wall corner (" << v.x() << ", " << v.y() << ")";
      worst = std::max(worst, e);
    }
  }
  for (const auto& t : truth) {
    for (const Vec2& v : t) worst = std::max(worst, DistanceToLoops(v, walls));
  }
  EXPECT_LE(worst, bound);
  RecordProperty("worst_error_m", std::to_string(worst));
}

TEST(MapImport, CleaningKeepsWallsAndRoomsAndFillsPockets) {
  OccupancyMap m = Office(false);
  // A 2 x 2 pixel free pocket inside a thick block, and a 0.5 m crate (bigger than a speckle).
  for (int iy = 20; iy < 30; ++iy) {
    for (int ix = 200; ix < 210; ++ix) m.solid[static_cast<size_t>(iy) * m.width + ix] = (iy >= 24 && iy < 26 && ix >= 204 && ix < 206) ? 0 : 1;
  }
  const OccupancyMap before = m;
  const CleanReport r = CleanMap(m, 0.3, 0.3);
  EXPECT_EQ(r.speckles_removed, 0) << "the block is 0.5 m, larger than a speckle";
  EXPECT_EQ(r.holes_filled, 1);
  EXPECT_EQ(r.cells_changed, 4);
  EXPECT_TRUE(m.Solid(204, 24));
  long differ = 0;
  for (size_t i = 0; i < m.solid.size(); ++i) differ += m.solid[i] != before.solid[i];
  EXPECT_EQ(differ, 4);
}

struct MapDir {
  fs::path dir;
  explicit MapDir(const OccupancyMap& m) {
    dir = fs::temp_directory_path() / ("socnav_map_import_" + std::to_string(getpid()));
    fs::create_directories(dir);
    std::string px(static_cast<size_t>(m.width) * m.height, '\0');
    for (int row = 0; row < m.height; ++row) {
      for (int ix = 0; ix < m.width; ++ix) {
        px[static_cast<size_t>(row) * m.width + ix] = m.Solid(ix, m.height - 1 - row) ? 0 : static_cast<char>(254);
      }
    }
    std::ofstream(dir / "office.pgm", std::ios::binary) << "P5\n" << m.width << " " << m.height << "\n255\n" << px;
    std::ofstream(dir / "office.yaml") << "image: office.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                          "occupied_thresh: 0.65\nfree_thresh: 0.196\n";
  }
  ~MapDir() { fs::remove_all(dir); }
};

TEST(MapImport, AMapWithoutAreasBecomesALayout) {
  MapDir d(Office(true));
  std::ofstream(d.dir / "OFFICE.json") << R"({"name": "OFFICE", "map": "office.yaml"})";
  auto l = LoadLayoutFile((d.dir / "OFFICE.json").string());
  ASSERT_TRUE(l.ok()) << l.status().message();
  const Layout& L = **l;
  EXPECT_LT(L.outlines.size(), 40u);
  ASSERT_GE(L.robot_routes.size(), 1u);
  EXPECT_EQ(L.max_pedestrians, 6);
  EXPECT_GE(L.pedestrian_starts.size(), 1u);
  for (const Route& r : L.robot_routes) {
    EXPECT_GE(L.grid.ClearanceAt(r.start.centre), 0.6 - 1e-6);
    EXPECT_GE((r.goal.centre - r.start.centre).norm(), 1.0);
  }
  // Same file, same layout (the sampler is seeded); another seed moves the areas.
  auto again = LoadLayoutFile((d.dir / "OFFICE.json").string());
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)->robot_routes[0].start.centre, L.robot_routes[0].start.centre);
  std::ofstream(d.dir / "OFFICE2.json") << R"({"name": "OFFICE2", "map": "office.yaml", "map_import": {"seed": 9}})";
  auto other = LoadLayoutFile((d.dir / "OFFICE2.json").string());
  ASSERT_TRUE(other.ok()) << other.status().message();
  EXPECT_NE((*other)->robot_routes[0].start.centre, L.robot_routes[0].start.centre);

  // Bad inputs name what is wrong.
  std::ofstream(d.dir / "BAD1.json") << R"({"name": "BAD1", "map": "office.yaml", "map_import": {"speckle": 1}})";
  auto bad1 = LoadLayoutFile((d.dir / "BAD1.json").string());
  ASSERT_FALSE(bad1.ok());
  EXPECT_NE(bad1.status().message().find("speckle"), std::string::npos) << bad1.status().message();
  std::ofstream(d.dir / "BAD2.json") << R"({"name": "BAD2", "map": "office.yaml", "map_import": {"place_clearance": 2.5}})";
  auto bad2 = LoadLayoutFile((d.dir / "BAD2.json").string());
  ASSERT_FALSE(bad2.ok());
  EXPECT_NE(bad2.status().message().find("place_clearance"), std::string::npos) << bad2.status().message();
  std::ofstream(d.dir / "BAD3.json") << R"({"name": "BAD3", "map": "missing.yaml"})";
  auto bad3 = LoadLayoutFile((d.dir / "BAD3.json").string());
  ASSERT_FALSE(bad3.ok());
  EXPECT_NE(bad3.status().message().find("missing.yaml"), std::string::npos) << bad3.status().message();
  std::ofstream(d.dir / "BAD4.json") << R"({"name": "BAD4", "map": "office.yaml", "map_import": {"route_length_min": 400}})";
  auto bad4 = LoadLayoutFile((d.dir / "BAD4.json").string());
  ASSERT_FALSE(bad4.ok());
  EXPECT_NE(bad4.status().message().find("route_length"), std::string::npos) << bad4.status().message();
}

// The shipped real maps, without their hand-placed areas.
TEST(MapImport, ShippedMapsWithoutAreas) {
  for (const char* name : {"REAL-HOME", "REAL-MARKET"}) {
    const Json doc = {{"name", name}, {"map", std::string("maps/") + name + ".yaml"}};
    auto l = ParseLayout(doc, name, LayoutDir());
    ASSERT_TRUE(l.ok()) << name << ": " << l.status().message();
    EXPECT_GE((*l)->robot_routes.size(), 1u) << name;
    EXPECT_GE((*l)->pedestrian_starts.size(), 1u) << name;
  }
}

}  // namespace
}  // namespace socnav::layout
