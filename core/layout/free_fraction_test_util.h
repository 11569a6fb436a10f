// A check the layout tests share: how much of an area an agent can stand in.
#pragma once

#include "core/layout/layout.h"

namespace socnav::layout {

// Fraction of an area's grid cells where an agent of `radius` fits (clearance >= radius); an area smaller
// than a cell counts by its centre.
inline double FreeFraction(const Layout& l, const Area& a, double radius) {
  int inside = 0, free = 0;
  const Grid& g = l.grid;
  for (int iy = g.CellY(a.centre.y() - a.radius); iy <= g.CellY(a.centre.y() + a.radius); ++iy) {
    for (int ix = g.CellX(a.centre.x() - a.radius); ix <= g.CellX(a.centre.x() + a.radius); ++ix) {
      if (!g.InBounds(ix, iy) || (g.CellCentre(ix, iy) - a.centre).norm() > a.radius) continue;
      ++inside;
      free += g.clearance[g.Index(ix, iy)] >= radius ? 1 : 0;
    }
  }
  return inside == 0 ? (g.ClearanceAt(a.centre) >= radius ? 1.0 : 0.0) : static_cast<double>(free) / inside;
}

}  // namespace socnav::layout
