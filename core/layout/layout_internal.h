// Pieces of layout compilation shared between the layout file and map loaders.
#pragma once

#include "core/layout/layout.h"

namespace socnav::layout {

// Fills grid.clearance from grid.occupied (exact Euclidean distance transform).
void ComputeClearance(Grid& grid);

// Rasterises `layout.obstacles` into layout.grid at `resolution` and computes clearance.
void RasteriseObstacles(Layout& layout, double resolution);

// Fills `layout.outlines` from `boxes` (merged) and `polygons` (kept), then `layout.segments`.
void BuildOutlines(Layout& layout, const std::vector<geom::Polygon>& boxes, const std::vector<geom::Polygon>& polygons);

}  // namespace socnav::layout
