// PedestrianRouter: where a pedestrian walks next, so that it follows its own shortest path through corridors
// and around corners to its end area while ORCA does the local avoidance.
//
// Built once per layout (one geodesic distance field per end area, at the pedestrians' clearance) and shared
// read-only. A pedestrian aims at a carrot: the point reached by walking `lookahead` metres down the field from
// where it stands, so that it is never bound to a stale path after ORCA pushed it aside.
#pragma once

#include <memory>
#include <vector>

#include "core/geom/geom.h"
#include "core/layout/layout.h"

namespace socnav::ped {

class PedestrianRouter {
 public:
  // `clearance`: m kept from walls by the fields (the pedestrian radius plus a margin).
  PedestrianRouter(std::shared_ptr<const layout::Layout> layout, double clearance, double lookahead = 1.5);

  int num_ends() const { return static_cast<int>(fields_.size()); }
  // Geodesic distance (m) from p to end area `end`; +infinity when unreachable.
  double Distance(const geom::Vec2& p, int end) const;
  // The carrot for a pedestrian at p heading for `goal` inside end area `end`: the goal itself once it is
  // within the lookahead, else a point down the field. Falls back to the goal when p is off the field.
  geom::Vec2 Carrot(const geom::Vec2& p, int end, const geom::Vec2& goal) const;

 private:
  int FieldCell(const geom::Vec2& p, int end) const;  // p's cell, or the nearest finite one in a small window
  std::shared_ptr<const layout::Layout> layout_;
  double lookahead_;
  std::vector<std::vector<float>> fields_;
};

}  // namespace socnav::ped
