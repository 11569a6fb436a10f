#include "core/layout/svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace socnav::layout {

namespace {

using geom::Vec2;

constexpr double kPixelsPerMetre = 32.0;
constexpr double kMargin = 24.0;       // px around the world
constexpr double kTitleHeight = 44.0;  // px above the world
constexpr double kFooterHeight = 64.0; // px below the world: scale bar and legend

// Colours (also named in docs/layouts.md).
constexpr const char* kWallFill = "#5b5f66";
constexpr const char* kRobotStart = "#2e9e44";
constexpr const char* kRobotGoal = "#d62f2f";
constexpr const char* kPedStart = "#2b6fd6";
constexpr const char* kPedEnd = "#8ec5ff";
constexpr const char* kTrajectory = "#1b7a31";
constexpr const char* kPlanned = "#f29d0c";
constexpr const char* kPedTrack = "#2b6fd6";

// Fixed-point number text, trailing zeros dropped: SVG files stay small and diffable.
std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.2f", v);
  std::string s = buf;
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  if (s == "-0") s = "0";
  return s;
}

std::string Escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

class Canvas {
 public:
  explicit Canvas(const Layout& layout) : min_(layout.world_min), max_(layout.world_max) {}

  double X(double x) const { return kMargin + (x - min_.x()) * kPixelsPerMetre; }
  double Y(double y) const { return kTitleHeight + (max_.y() - y) * kPixelsPerMetre; }
  std::string P(const Vec2& p) const { return Num(X(p.x())) + "," + Num(Y(p.y())); }
  double Len(double metres) const { return metres * kPixelsPerMetre; }
  double Width() const { return 2 * kMargin + (max_.x() - min_.x()) * kPixelsPerMetre; }
  double Height() const { return kTitleHeight + kFooterHeight + (max_.y() - min_.y()) * kPixelsPerMetre; }
  double WorldBottom() const { return Y(min_.y()); }

 private:
  Vec2 min_, max_;
};

void Circle(std::ostringstream& os, const Canvas& c, const Vec2& centre, double radius, const std::string& style) {
  os << "<circle cx=\"" << Num(c.X(centre.x())) << "\" cy=\"" << Num(c.Y(centre.y())) << "\" r=\""
     << Num(c.Len(radius)) << "\" " << style << "/>\n";
}

void Polyline(std::ostringstream& os, const Canvas& c, const std::vector<Vec2>& points, const std::string& style) {
  if (points.size() < 2) return;
  os << "<polyline points=\"";
  for (size_t i = 0; i < points.size(); ++i) os << (i ? " " : "") << c.P(points[i]);
  os << "\" fill=\"none\" " << style << "/>\n";
}

// The arrow from a route's start area to its goal area, shortened to the areas' rims.
void RouteArrow(std::ostringstream& os, const Canvas& c, const Route& r, bool reversible) {
  const Vec2 d = r.goal.centre - r.start.centre;
  const double len = d.norm();
  if (len < 1e-6) return;
  const Vec2 u = d / len;
  const double a = std::min(r.start.radius + 0.1, 0.4 * len), b = std::min(r.goal.radius + 0.1, 0.4 * len);
  const Vec2 p = r.start.centre + a * u, q = r.goal.centre - b * u;
  os << "<line x1=\"" << Num(c.X(p.x())) << "\" y1=\"" << Num(c.Y(p.y())) << "\" x2=\"" << Num(c.X(q.x()))
     << "\" y2=\"" << Num(c.Y(q.y())) << "\" stroke=\"#222\" stroke-width=\"1.6\" stroke-dasharray=\"6 4\""
     << " marker-end=\"url(#arrow)\"" << (reversible ? " marker-start=\"url(#arrow-back)\"" : "") << "/>\n";
}

void LegendItem(std::ostringstream& os, double x, double y, const char* fill, const char* stroke, const char* text) {
  os << "<circle cx=\"" << Num(x) << "\" cy=\"" << Num(y) << "\" r=\"6\" fill=\"" << fill
     << "\" fill-opacity=\"0.55\" stroke=\"" << stroke << "\" stroke-width=\"1.2\"/>\n";
  os << "<text x=\"" << Num(x + 10) << "\" y=\"" << Num(y + 4) << "\">" << text << "</text>\n";
}

}  // namespace

std::string RenderLayoutSvg(const Layout& layout, const SvgOverlay* overlay) {
  const Canvas c(layout);
  std::ostringstream os;
  os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << Num(c.Width()) << "\" height=\"" << Num(c.Height())
     << "\" viewBox=\"0 0 " << Num(c.Width()) << " " << Num(c.Height()) << "\" font-family=\"sans-serif\""
     << " font-size=\"12\">\n";
  os << "<title>" << Escape(layout.name) << "</title>\n";
  os << "<defs>\n"
     << "<clipPath id=\"world\"><rect x=\"" << Num(c.X(layout.world_min.x())) << "\" y=\""
     << Num(c.Y(layout.world_max.y())) << "\" width=\"" << Num(c.Len(layout.world_max.x() - layout.world_min.x()))
     << "\" height=\"" << Num(c.Len(layout.world_max.y() - layout.world_min.y())) << "\"/></clipPath>\n"
     << "<marker id=\"arrow\" viewBox=\"0 0 10 10\" refX=\"9\" refY=\"5\" markerWidth=\"7\" markerHeight=\"7\""
     << " orient=\"auto\"><path d=\"M0,0 L10,5 L0,10 z\" fill=\"#222\"/></marker>\n"
     << "<marker id=\"arrow-back\" viewBox=\"0 0 10 10\" refX=\"1\" refY=\"5\" markerWidth=\"7\" markerHeight=\"7\""
     << " orient=\"auto\"><path d=\"M10,0 L0,5 L10,10 z\" fill=\"#222\" fill-opacity=\"0.45\"/></marker>\n"
     << "</defs>\n";
  os << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";

  // Title.
  os << "<text x=\"" << Num(kMargin) << "\" y=\"20\" font-size=\"16\" font-weight=\"bold\">" << Escape(layout.name)
     << (layout.test ? " (test)" : "") << "</text>\n";
  os << "<text x=\"" << Num(kMargin) << "\" y=\"36\" font-size=\"11\" fill=\"#444\">pedestrians "
     << layout.default_pedestrians << " (max " << layout.max_pedestrians << "), " << layout.robot_routes.size()
     << (layout.robot_routes.size() == 1 ? " route" : " routes") << (layout.routes_reversible ? ", reversible" : "")
     << "</text>\n";

  // 1 m grid, under everything.
  os << "<g stroke=\"#e6e6e6\" stroke-width=\"1\">\n";
  for (double x = std::ceil(layout.world_min.x()); x <= layout.world_max.x() + 1e-9; x += 1.0) {
    os << "<line x1=\"" << Num(c.X(x)) << "\" y1=\"" << Num(c.Y(layout.world_min.y())) << "\" x2=\"" << Num(c.X(x))
       << "\" y2=\"" << Num(c.Y(layout.world_max.y())) << "\"/>\n";
  }
  for (double y = std::ceil(layout.world_min.y()); y <= layout.world_max.y() + 1e-9; y += 1.0) {
    os << "<line x1=\"" << Num(c.X(layout.world_min.x())) << "\" y1=\"" << Num(c.Y(y)) << "\" x2=\""
       << Num(c.X(layout.world_max.x())) << "\" y2=\"" << Num(c.Y(y)) << "\"/>\n";
  }
  os << "</g>\n";

  // Walls, clipped to the world so that the border boxes outside it vanish.
  os << "<g clip-path=\"url(#world)\" fill=\"" << kWallFill << "\" stroke=\"" << kWallFill
     << "\" stroke-width=\"0.5\" stroke-linejoin=\"round\">\n";
  for (const auto& poly : layout.obstacles) {
    os << "<polygon points=\"";
    for (size_t i = 0; i < poly.size(); ++i) os << (i ? " " : "") << c.P(poly[i]);
    os << "\"/>\n";
  }
  os << "</g>\n";
  os << "<rect x=\"" << Num(c.X(layout.world_min.x())) << "\" y=\"" << Num(c.Y(layout.world_max.y()))
     << "\" width=\"" << Num(c.Len(layout.world_max.x() - layout.world_min.x())) << "\" height=\""
     << Num(c.Len(layout.world_max.y() - layout.world_min.y())) << "\" fill=\"none\" stroke=\"#222\""
     << " stroke-width=\"1.5\"/>\n";

  // Pedestrian areas (dashed ends over starts: a layout often reuses its starts as ends), then robot areas and
  // route arrows on top.
  const std::string ped_end = std::string("fill=\"") + kPedEnd + "\" fill-opacity=\"0.3\" stroke=\"#5aa8f0\"" +
                              " stroke-width=\"1.5\" stroke-dasharray=\"4 3\"";
  const std::string ped_start = std::string("fill=\"") + kPedStart + "\" fill-opacity=\"0.3\" stroke=\"" +
                                kPedStart + "\" stroke-width=\"1.2\"";
  // Under an episode the areas fade and the route arrows go: the episode is what the picture is about.
  if (overlay != nullptr) os << "<g opacity=\"0.35\">\n";
  for (const Area& a : layout.pedestrian_starts) Circle(os, c, a.centre, a.radius, ped_start);
  for (const Area& a : layout.pedestrian_ends) Circle(os, c, a.centre, a.radius, ped_end);
  const std::string robot_start = std::string("fill=\"") + kRobotStart + "\" fill-opacity=\"0.35\" stroke=\"" +
                                  kRobotStart + "\" stroke-width=\"1.5\"";
  const std::string robot_goal = std::string("fill=\"") + kRobotGoal + "\" fill-opacity=\"0.3\" stroke=\"" +
                                 kRobotGoal + "\" stroke-width=\"1.5\"";
  for (size_t i = 0; i < layout.robot_routes.size(); ++i) {
    const Route& r = layout.robot_routes[i];
    // Tiny areas (CIRCLE's 0.1 m) still show: at least 4 px.
    Circle(os, c, r.start.centre, std::max(r.start.radius, 4.0 / kPixelsPerMetre), robot_start);
    Circle(os, c, r.goal.centre, std::max(r.goal.radius, 4.0 / kPixelsPerMetre), robot_goal);
  }
  if (overlay != nullptr) os << "</g>\n";
  if (overlay == nullptr) {
    for (const Route& r : layout.robot_routes) RouteArrow(os, c, r, layout.routes_reversible);
  }
  // Route numbers at their starts; routes sharing a start share one label ("0,2").
  if (overlay == nullptr && layout.robot_routes.size() > 1) {
    std::vector<bool> done(layout.robot_routes.size(), false);
    for (size_t i = 0; i < layout.robot_routes.size(); ++i) {
      if (done[i]) continue;
      const Vec2 at = layout.robot_routes[i].start.centre;
      std::string label;
      for (size_t k = i; k < layout.robot_routes.size(); ++k) {
        if (done[k] || (layout.robot_routes[k].start.centre - at).norm() > 1e-6) continue;
        done[k] = true;
        label += (label.empty() ? "" : ",") + std::to_string(k);
      }
      os << "<text x=\"" << Num(c.X(at.x()) + 4) << "\" y=\"" << Num(c.Y(at.y()) - 4)
         << "\" font-size=\"11\" font-weight=\"bold\" fill=\"#145a24\">" << label << "</text>\n";
    }
  }

  // The episode.
  if (overlay != nullptr) {
    const SvgOverlay& o = *overlay;
    for (const auto& track : o.pedestrian_trajectories) {
      Polyline(os, c, track, std::string("stroke=\"") + kPedTrack + "\" stroke-width=\"1\" stroke-opacity=\"0.6\"");
    }
    Polyline(os, c, o.planned_path,
             std::string("stroke=\"") + kPlanned + "\" stroke-width=\"1.5\" stroke-dasharray=\"5 3\"");
    Polyline(os, c, o.robot_trajectory, std::string("stroke=\"") + kTrajectory + "\" stroke-width=\"2\"");
    for (const Vec2& p : o.planned_path) {
      Circle(os, c, p, 3.5 / kPixelsPerMetre, std::string("fill=\"") + kPlanned + "\" stroke=\"#7a4d00\" stroke-width=\"0.8\"");
    }
    if (o.episode_goal) {
      Circle(os, c, *o.episode_goal, o.goal_tolerance,
             std::string("fill=\"none\" stroke=\"") + kRobotGoal + "\" stroke-width=\"1.5\"");
      Circle(os, c, *o.episode_goal, 3.0 / kPixelsPerMetre, std::string("fill=\"") + kRobotGoal + "\"");
    }
    if (o.episode_start) Circle(os, c, *o.episode_start, 3.0 / kPixelsPerMetre, std::string("fill=\"") + kRobotStart + "\"");
    for (const Vec2& p : o.pedestrians_final) {
      Circle(os, c, p, o.pedestrian_radius,
             std::string("fill=\"") + kPedStart + "\" fill-opacity=\"0.6\" stroke=\"#123\" stroke-width=\"1\"");
    }
    if (o.robot_final) {
      Circle(os, c, *o.robot_final, o.robot_radius,
             std::string("fill=\"") + kTrajectory + "\" stroke=\"#000\" stroke-width=\"1\"");
    }
    if (!o.caption.empty()) {
      os << "<text x=\"" << Num(c.Width() - kMargin) << "\" y=\"36\" text-anchor=\"end\" font-size=\"11\">"
         << Escape(o.caption) << "</text>\n";
    }
  }

  // Footer: scale bar (1 m ticks, 5 m long) and legend.
  const double bar_y = c.WorldBottom() + 22;
  const double x0 = kMargin;
  os << "<g stroke=\"#222\" stroke-width=\"1.5\">\n";
  os << "<line x1=\"" << Num(x0) << "\" y1=\"" << Num(bar_y) << "\" x2=\"" << Num(x0 + c.Len(5)) << "\" y2=\""
     << Num(bar_y) << "\"/>\n";
  for (int m = 0; m <= 5; ++m) {
    const double h = (m == 0 || m == 5) ? 6 : 3;
    os << "<line x1=\"" << Num(x0 + c.Len(m)) << "\" y1=\"" << Num(bar_y - h) << "\" x2=\"" << Num(x0 + c.Len(m))
       << "\" y2=\"" << Num(bar_y) << "\"/>\n";
  }
  os << "</g>\n";
  os << "<text x=\"" << Num(x0 + c.Len(5) + 6) << "\" y=\"" << Num(bar_y + 4) << "\">5 m (grid 1 m)</text>\n";
  const double legend_y = bar_y + 24;
  LegendItem(os, x0 + 6, legend_y, kRobotStart, kRobotStart, "robot start");
  LegendItem(os, x0 + 106, legend_y, kRobotGoal, kRobotGoal, "robot goal");
  LegendItem(os, x0 + 200, legend_y, kPedStart, kPedStart, "pedestrian start");
  LegendItem(os, x0 + 324, legend_y, kPedEnd, "#5aa8f0", "pedestrian end (dashed)");
  os << "</svg>\n";
  return os.str();
}

}  // namespace socnav::layout
