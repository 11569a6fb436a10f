// Procedural walls-world layouts: a layout generated from a seed and a parameter set (docs/layouts.md,
// "Procedural layouts").
//
// A generated layout is a walls world like the shipped ones: free space is a union of axis-aligned
// rectangles (corridors, rooms, a hall, doors), everything else is solid (emitted as few merged boxes), halls
// hold pillars and clutter. One of the skeletons in ProcParams::kinds is drawn: an L corner, a T junction, an X
// crossing, a U-turn (two parallel corridors joined at one end round a solid block), or a hall with corridors
// leaving it, with rooms attached to corridors behind doors; or a flat (an apartment: rooms side by side
// along a hall, behind narrow doors). The whole plan is turned by one of the square's 8 symmetries.
// Robot routes and pedestrian areas are placed automatically at dead ends, rooms, the hall and along
// corridors, then checked: every route joins its start and goal through free space at the robot's clearance
// with a path length in [route_length_min, route_length_max], every pedestrian area is reachable from every
// other and from the robot's areas at a pedestrian's clearance, and the start areas hold max_pedestrians.
// The document then goes through the layout loader (ParseLayout), so every loader check applies too.
//
// Contract: the layout is a pure function of (seed, params): the same pair gives the same document, bit for
// bit, on every platform with IEEE doubles. A seed whose first draw fails a check is retried with derived
// generators DeriveSeed(seed, attempt), attempt = 1..kProcAttempts-1, still deterministic.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"
#include "core/layout/layout.h"

namespace socnav::layout {

// Seed ranges of the procedural family (names "PROC-<seed>"). Choices are made on the training and
// validation ranges only; the test range is evaluated once (docs/layouts.md).
constexpr uint64_t kProcTrainFirst = 1;             // training set "PROC": seeds 1..kProcTrainCount
constexpr uint64_t kProcTrainCount = 100;
constexpr uint64_t kProcValidationFirst = 500000;   // validation: 500000..500999 (never in a training set)
constexpr uint64_t kProcTestFirst = 1000000;        // test: 1000000 and above (layout.test = true)
constexpr uint64_t kProcMaxSeed = 2147483647;       // names take seeds in [0, 2^31 - 1]
constexpr int kProcAttempts = 16;
// Every generated layout of the default parameters supports this many pedestrians (pedestrians.max), so that
// a spec can be checked without generating the layout.
constexpr int kProcMaxPedestrians = 6;

struct ProcParams {
  double world = 20.0;                 // m, [10, 40]: side of the square world
  double corridor_width_min = 1.2;     // m, [1.0, 4.0]
  double corridor_width_max = 3.0;     // m, [corridor_width_min, 4.0]
  double door_width_min = 0.7;         // m, [0.65, 2.0]: below 0.65 m no pedestrian (0.6 m) passes
  double door_width_max = 1.4;         // m, [door_width_min, 2.0]
  double wall_thickness_min = 0.2;     // m, [0.1, 2.0]: wall between a room and its corridor (the door's depth)
  double wall_thickness_max = 1.0;     // m, [wall_thickness_min, 2.0]
  double room_probability = 0.5;       // [0, 1]: chance that each side of a corridor arm gets a room
  int max_rooms = 4;                   // [0, 8]
  double hall_size_min = 8.0;          // m, [5, world - 2]: side of the hall
  double hall_size_max = 14.0;         // m, [hall_size_min, world - 2]
  int pillars_min = 2, pillars_max = 8;   // [0, 20] each, min <= max: 0.3-0.8 m square pillars in a hall
  // [0, 10] each, min <= max: 0.6-2 m crates and tables in a hall; in a flat, at most this many pieces of
  // furniture (one per room)
  int clutter_min = 1, clutter_max = 4;
  double obstacle_gap = 1.0;           // m, [0.6, 3]: least free gap between hall obstacles and walls
  double route_length_min = 8.0;       // m, [2, 100]: robot route path length (at 0.25 m clearance)
  double route_length_max = 24.0;      // m, [route_length_min, 100]
  int routes = 3;                      // [1, 8]: robot routes wanted (fewer when fewer pairs qualify, >= 1)
  int pedestrians = 3;                 // [0, 16]: pedestrians.count
  int max_pedestrians = kProcMaxPedestrians;  // [pedestrians, 16]: pedestrians.max (start areas must hold it)
  std::vector<std::string> kinds = {"L", "T", "X", "U", "hall"};  // skeletons drawn from, non-empty

  // Unknown keys are errors; absent keys keep the defaults above; then Validate().
  static Result<ProcParams> FromJson(const nlohmann::json& j);
  nlohmann::json ToJson() const;
  Status Validate() const;
};

// What a generated layout is made of, for reporting results by feature.
struct ProcFeatures {
  std::string kind;                  // the skeleton: L, T, X, U, hall, flat or rooms
  std::vector<double> corridor_widths;  // m, of each corridor arm
  std::vector<double> door_widths;   // m, of each door (rooms, hall exits)
  int rooms = 0, pillars = 0, clutter = 0;
  int attempt = 0;                   // which derived generator gave the layout (0: the seed's own)
  nlohmann::json ToJson() const;
};

struct ProcLayout {
  nlohmann::json doc;                        // the layout document (docs/layouts.md format)
  ProcFeatures features;
  std::shared_ptr<const Layout> layout;      // doc compiled by ParseLayout
};

// Generates the layout of `seed` under `params` (validated first) and names it `name`; `test` sets the
// layout's test flag. Fails only for invalid params or when no attempt passes the checks.
Result<ProcLayout> GenerateLayout(uint64_t seed, const ProcParams& params, const std::string& name, bool test);

// The parameters of the apartment family "FLAT-<seed>": ProcParams with kinds = {"flat"} in a 16 m world,
// halls of 1-1.6 m, doors of 0.7-1 m, interior walls of 0.1-0.25 m, up to 8 rooms and 3 pieces of furniture,
// robot routes of 5-18 m (docs/layouts.md, "Apartments").
ProcParams FlatParams();

// The parameters of the family "ROOMS-<seed>": FlatParams() with kinds = {"rooms"}, apartments without a
// hall whose 3-8 rooms open into each other (docs/layouts.md, "Apartments of rooms").
ProcParams RoomsParams();

// A generated layout's name: "PROC-<seed>" (the default ProcParams), "FLAT-<seed>" (FlatParams()) or
// "ROOMS-<seed>" (RoomsParams()), the seed decimal, no sign or leading zeros, <= kProcMaxSeed. The families
// share the seed ranges above. ParseGeneratedName gives the prefix ("PROC", "FLAT" or "ROOMS") and the seed;
// ParseProcName the seed of any.
bool ParseGeneratedName(const std::string& name, std::string* prefix, uint64_t* seed);
bool ParseProcName(const std::string& name, uint64_t* seed);
std::string ProcName(uint64_t seed);
std::string FlatName(uint64_t seed);
std::string RoomsName(uint64_t seed);
// The layout of a generated name (what LoadNamed returns for it, with its features).
Result<ProcLayout> GenerateNamed(const std::string& name);

// Evaluation families: "PROC-TEST-<N>" names the first N test layouts (seeds kProcTestFirst ..
// kProcTestFirst + N - 1), N in [1, 1000]; "PROC-VAL-<N>" the first N validation layouts; "FLAT-TEST-<N>",
// "FLAT-VAL-<N>", "ROOMS-TEST-<N>" and "ROOMS-VAL-<N>" the same seeds of the apartment families. Returns the layout names, or an empty list
// when `name` is no family.
std::vector<std::string> ProcFamily(const std::string& name);

}  // namespace socnav::layout
