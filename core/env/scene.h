// Scene: what every environment of one layout shares, compiled once (see BuildScene in nav_env.h).
#pragma once

#include <memory>

#include "core/layout/layout.h"
#include "core/ped/orca.h"
#include "core/ped/router.h"

namespace socnav::env {

class Scene {
 public:
  Scene(std::shared_ptr<const layout::Layout> layout, double pedestrian_clearance)
      : layout(layout), obstacles(layout->outlines, /*as_given=*/true), router(layout, pedestrian_clearance) {}

  std::shared_ptr<const layout::Layout> layout;
  ped::OrcaObstacles obstacles;  // the walls as ORCA obstacles
  ped::PedestrianRouter router;  // pedestrians' routes to the end areas
};

}  // namespace socnav::env
