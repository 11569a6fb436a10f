// Any floor plan in: a ROS map_server map with no hand-placed areas becomes a layout (docs/layouts.md,
// "Maps without areas").
//
// Two steps, both optional in a layout file and both on when it gives a map and no "robot":
//  - Cleaning (CleanMap): real SLAM maps are noisy. Solid blobs that touch no other solid and fit in a
//    speckle_size square are cleared (sensor speckle, chair legs), and free pockets enclosed by solid that fit
//    in a hole_size square are filled. The walls are then traced and simplified within `tolerance`.
//    Error bound: a cell changes class only inside a cleared or filled component, which fits in a
//    max(speckle_size, hole_size) square; a wall departs at most `tolerance` from the cleaned pixels.
//  - Areas (SampleMapAreas): robot routes and pedestrian areas are sampled in free space: candidate places
//    are cells with at least place_clearance of clearance, `place_spacing` apart, in the largest region
//    connected at a pedestrian's clearance (0.3 m); routes are pairs of places whose path length (at 0.25 m
//    clearance) is in [route_length_min, route_length_max]; pedestrian starts keep 0.48 m (rim to rim) from
//    every robot area, ends are every place; the start areas must hold max_pedestrians.
// Both are pure functions of their inputs and `seed`.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "core/base/status.h"
#include "core/layout/layout.h"
#include "core/layout/map_server.h"

namespace socnav::layout {

struct MapImportParams {
  double speckle_size = 0.3;      // m, [0, 2]: solid blobs fitting in this square (and touching no wall) go
  double hole_size = 0.3;         // m, [0, 2]: enclosed free pockets fitting in this square are filled
  double tolerance = 0.1;         // m, [0, 0.5]: most a simplified wall departs from the cleaned pixels
  double place_clearance = 0.6;   // m, [0.4, 3]: least clearance at a candidate place
  double place_spacing = 2.0;     // m, [0.5, 20]: least distance between candidate places
  int max_places = 30;            // [3, 200]
  int routes = 3;                 // [1, 16]: robot routes wanted (>= 1 found, or the import fails)
  double route_length_min = 6.0;  // m, [1, 500]
  double route_length_max = 30.0; // m, [route_length_min, 500]
  int pedestrians = 3;            // [0, 64]
  int max_pedestrians = 6;        // [pedestrians, 64]
  uint64_t seed = 1;              // [0, 2^31 - 1]: the sampler's generator

  // Unknown keys are errors; absent keys keep the defaults; then Validate().
  static Result<MapImportParams> FromJson(const nlohmann::json& j);
  Status Validate() const;
};

struct CleanReport {
  int speckles_removed = 0;  // solid components cleared
  int holes_filled = 0;      // free components filled
  long cells_changed = 0;
};

// Clears small isolated solid blobs and fills small enclosed free pockets of `map` in place.
CleanReport CleanMap(OccupancyMap& map, double speckle_size, double hole_size);

// Samples robot routes and pedestrian areas on a compiled layout's grid (its walls and grid set, no areas
// needed); returns the {"robot": ..., "pedestrians": ...} members of a layout document. Errors say which
// constraint could not be met.
Result<nlohmann::json> SampleMapAreas(const Layout& walls, const MapImportParams& params);

}  // namespace socnav::layout
