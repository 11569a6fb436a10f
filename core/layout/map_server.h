// ROS map_server maps (YAML + PGM/PNG) turned into the walls of a layout.
//
// A map is an occupancy image with a YAML header (map_server's format, trinary mode):
//   image: FILE.pgm          relative to the YAML file's folder; 8-bit PGM (P5/P2) or PNG (grey, RGB, alpha)
//   resolution: 0.05         m per pixel, > 0
//   origin: [x, y, yaw]      pose of the lower-left pixel; yaw must be 0
//   negate: 0                0: p = (255 - v) / 255, 1: p = v / 255 (colour pixels: v = mean of channels)
//   occupied_thresh: 0.65    p > this: occupied
//   free_thresh: 0.196       p < this: free; in between: unknown
//   mode: trinary            optional; only trinary is supported
// Unknown cells and everything outside the image are obstacles. Row 0 of the image is the top of the map.
//
// The walls are the boundary between free and solid pixels, traced as closed loops on the pixel corners and
// simplified (Douglas-Peucker, `tolerance`), each with the solid on the left of every edge (the convention
// of Layout::outlines: loops around free space run clockwise, solid islands counter-clockwise).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/geom/geom.h"
#include "core/layout/layout.h"

namespace socnav::layout {

struct OccupancyMap {
  double resolution = 0.05;               // m per cell
  Vec2 origin = Vec2::Zero();             // m, lower-left corner of cell (0, 0)
  int width = 0, height = 0;              // cells
  std::vector<uint8_t> solid;             // width * height, row 0 = bottom; 1 = occupied or unknown
  bool Solid(int ix, int iy) const {      // outside the map counts as solid
    return ix < 0 || iy < 0 || ix >= width || iy >= height || solid[static_cast<size_t>(iy) * width + ix];
  }
};

// Reads a map_server YAML file and its image. Errors name the file and the field.
Result<OccupancyMap> LoadMapServerMap(const std::string& yaml_path);

// Traces the free/solid boundary of `map` into simplified loops, solid on the left. `tolerance` (m, >= 0):
// the most a simplified edge departs from the traced pixel boundary.
std::vector<geom::Polygon> TraceOutlines(const OccupancyMap& map, double tolerance);

// Fills a layout's world (the map's extent), outlines, segments and obstacles from `map`. The obstacles are
// the solid regions as counter-clockwise polygons whose holes (the free regions inside them, clockwise) are
// joined to the outer loop by doubled bridge edges, so that even-odd and non-zero point tests, the
// rasteriser and drawing all see the solid exactly.
void BuildLayoutFromMap(const OccupancyMap& map, double tolerance, Layout& layout);

}  // namespace socnav::layout
