#include "core/layout/map_server.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

namespace socnav::layout {
namespace {

namespace fs = std::filesystem;

// A 40 x 30 pixel map at 0.1 m/pixel, origin (1, 2): a room with 2-pixel walls, a 4 x 4 pixel pillar in the
// middle, and the top 5 image rows unknown (205). Pixel values: 0 wall, 254 free.
struct TestMap {
  fs::path dir;
  TestMap(int negate = 0) {
    dir = fs::temp_directory_path() / ("socnav_map_test_" + std::to_string(getpid()) + "_" + std::to_string(negate));
    fs::create_directories(dir);
    const int w = 40, h = 30;
    std::string px(static_cast<size_t>(w) * h, static_cast<char>(254));
    for (int row = 0; row < h; ++row) {
      for (int col = 0; col < w; ++col) {
        unsigned char v = 254;
        if (row < 5) v = 205;
        else if (row < 7 || row >= h - 2 || col < 2 || col >= w - 2) v = 0;
        else if (row >= 16 && row < 20 && col >= 18 && col < 22) v = 0;
        if (negate && v != 205) v = static_cast<unsigned char>(255 - v);
        px[static_cast<size_t>(row) * w + col] = static_cast<char>(v);
      }
    }
    std::ofstream(dir / "m.pgm", std::ios::binary) << "P5\n# test\n" << w << " " << h << "\n255\n" << px;
    std::ofstream(dir / "m.yaml") << "image: m.pgm\nresolution: 0.1\norigin: [1.0, 2.0, 0.0]\nnegate: " << negate
                                  << "\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
  }
  ~TestMap() { fs::remove_all(dir); }
};

TEST(MapServer, ReadsResolutionOriginAndRowOrder) {
  TestMap t;
  auto m = LoadMapServerMap((t.dir / "m.yaml").string());
  ASSERT_TRUE(m.ok()) << m.status().message();
  EXPECT_EQ(m->width, 40);
  EXPECT_EQ(m->height, 30);
  EXPECT_DOUBLE_EQ(m->resolution, 0.1);
  EXPECT_DOUBLE_EQ(m->origin.x(), 1.0);
  EXPECT_DOUBLE_EQ(m->origin.y(), 2.0);
  // Image row 0 (unknown) is the top of the map: cell row 29. Unknown and outside are solid.
  EXPECT_TRUE(m->Solid(10, 29));
  EXPECT_TRUE(m->Solid(10, 25));
  EXPECT_FALSE(m->Solid(10, 10));   // image row 19, free
  EXPECT_TRUE(m->Solid(19, 11));    // the pillar: image rows 16..19 = cell rows 10..13
  EXPECT_TRUE(m->Solid(-1, 10));
  EXPECT_TRUE(m->Solid(40, 10));
}

TEST(MapServer, NegateInvertsTheImage) {
  TestMap plain(0), negated(1);
  auto a = LoadMapServerMap((plain.dir / "m.yaml").string());
  auto b = LoadMapServerMap((negated.dir / "m.yaml").string());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->solid, b->solid);
}

TEST(MapServer, BadYamlNamesTheField) {
  TestMap t;
  std::ofstream(t.dir / "bad.yaml") << "image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n";
  auto m = LoadMapServerMap((t.dir / "bad.yaml").string());
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("resolution"), std::string::npos) << m.status().message();
  std::ofstream(t.dir / "noimg.yaml") << "image: nope.pgm\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n";
  auto n = LoadMapServerMap((t.dir / "noimg.yaml").string());
  ASSERT_FALSE(n.ok());
  EXPECT_NE(n.status().message().find("nope.pgm"), std::string::npos) << n.status().message();
}

// Every outline edge has solid on its left and free space on its right (checked at the edge's midpoint).
void ExpectSolidOnLeft(const OccupancyMap& m, const std::vector<geom::Polygon>& loops, double probe) {
  auto solid_at = [&](const Vec2& p) {
    const Vec2 q = (p - m.origin) / m.resolution;
    return m.Solid(static_cast<int>(std::floor(q.x())), static_cast<int>(std::floor(q.y())));
  };
  int checked = 0, wrong = 0;
  for (const auto& loop : loops) {
    for (size_t i = 0; i < loop.size(); ++i) {
      const Vec2 a = loop[i], b = loop[(i + 1) % loop.size()];
      const Vec2 d = (b - a).normalized();
      // Only axis-aligned edges are exactly on pixel boundaries; simplified diagonals are within tolerance.
      if (std::abs(d.x()) > 1e-9 && std::abs(d.y()) > 1e-9) continue;
      const Vec2 mid = 0.5 * (a + b), left(-d.y(), d.x());
      ++checked;
      if (!solid_at(mid + probe * left) || solid_at(mid - probe * left)) ++wrong;
    }
  }
  EXPECT_GT(checked, 0);
  // Simplification may drop a one-pixel jog and so shift an edge by up to its tolerance (one pixel here).
  EXPECT_LE(wrong, 2 + checked / 20) << wrong << " of " << checked << " edges have the solid on the wrong side";
}

TEST(MapServer, TracesRoomAndPillarWithSolidOnTheLeft) {
  TestMap t;
  auto m = LoadMapServerMap((t.dir / "m.yaml").string());
  ASSERT_TRUE(m.ok());
  const auto loops = TraceOutlines(*m, 0.05);
  ASSERT_EQ(loops.size(), 2u);
  int cw = 0, ccw = 0;
  for (const auto& loop : loops) {
    EXPECT_EQ(loop.size(), 4u);  // rectangles keep only their corners
    (geom::SignedArea(loop) < 0 ? cw : ccw)++;
  }
  EXPECT_EQ(cw, 1);   // the room, seen from inside
  EXPECT_EQ(ccw, 1);  // the pillar
  ExpectSolidOnLeft(*m, loops, 0.25 * m->resolution);
}

TEST(MapServer, LayoutFromMapKeepsTheMapFrame) {
  TestMap t;
  std::ofstream(t.dir / "room.json") << R"({
    "name": "ROOM", "map": "m.yaml",
    "robot": {"routes": [{"start": {"centre": [1.6, 2.6], "radius": 0.1}, "goal": {"centre": [4.4, 3.6], "radius": 0.1}}]},
    "pedestrians": {"count": 1, "starts": [{"centre": [1.6, 3.8], "radius": 0.1}], "ends": [{"centre": [4.4, 2.6], "radius": 0.1}]}
  })";
  auto l = LoadLayoutFile((t.dir / "room.json").string());
  ASSERT_TRUE(l.ok()) << l.status().message();
  EXPECT_DOUBLE_EQ((*l)->world_min.x(), 1.0);
  EXPECT_DOUBLE_EQ((*l)->world_max.y(), 5.0);
  // The room's free inside spans x in [1.2, 4.8], y in [2.2, 4.3]; the pillar [2.8, 3.2] x [3.0, 3.4].
  EXPECT_NEAR((*l)->Clearance({2.0, 3.0}), 0.8, 1e-9);
  EXPECT_LT((*l)->Clearance({3.0, 3.2}), 0.0);   // in the pillar
  EXPECT_LT((*l)->Clearance({3.0, 4.6}), 0.0);   // in the unknown part
  EXPECT_GT((*l)->grid.ClearanceAt({2.0, 3.0}), 0.7);
  EXPECT_EQ((*l)->grid.occupied[(*l)->grid.Index((*l)->grid.CellX(3.0), (*l)->grid.CellY(3.2))], 1);
  EXPECT_EQ((*l)->segments.size(), 8u);
}

TEST(MapServer, MapAndWallsAreExclusive) {
  TestMap t;
  std::ofstream(t.dir / "both.json") << R"({"name": "X", "map": "m.yaml", "world": [4, 3],
    "robot": {"routes": [{"start": {"centre": [1.6, 2.6], "radius": 0.1}, "goal": {"centre": [4.4, 3.6], "radius": 0.1}}]}})";
  auto l = LoadLayoutFile((t.dir / "both.json").string());
  ASSERT_FALSE(l.ok());
  EXPECT_NE(l.status().message().find("map"), std::string::npos);
}

TEST(MapServer, ShippedBuildingsTraceConsistently) {
  for (const std::string name : {"REAL-HOME", "REAL-MARKET"}) {
    auto m = LoadMapServerMap(LayoutDir() + "/maps/" + name + ".yaml");
    ASSERT_TRUE(m.ok()) << m.status().message();
    const auto loops = TraceOutlines(*m, 0.05);
    EXPECT_GE(loops.size(), 1u) << name;
    EXPECT_GT((*m).width, 0) << name;
    ExpectSolidOnLeft(*m, loops, 0.25 * m->resolution);
    auto l = LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    // The grid rasterised from the layout agrees with the map's pixels (same 0.05 m cells).
    const Grid& g = (*l)->grid;
    ASSERT_EQ(g.width, m->width);
    ASSERT_EQ(g.height, m->height);
    long differ = 0;
    for (int iy = 1; iy + 1 < g.height; ++iy) {
      for (int ix = 1; ix + 1 < g.width; ++ix) differ += g.occupied[g.Index(ix, iy)] != m->Solid(ix, iy);
    }
    EXPECT_EQ(differ, 0) << name;
  }
}

}  // namespace
}  // namespace socnav::layout
