#pragma once
/// \file
/// Seeded generators of random workspaces (the paper's `random` scene and scenes with holes).
#include <cstdint>

#include "fdml/geometry/workspace.hpp"

namespace fdml {

/// Parameters of generate_scene.
struct SceneOptions {
  int vertices = 70;        ///< vertices of the outer ring
  double mean_radius = 1.0; ///< mean distance of the outer vertices from the centre
  double roughness = 0.5;   ///< radii are uniform in mean_radius·[1 − roughness, 1 + roughness]
  int holes = 0;            ///< number of holes (small star-shaped polygons)
  int hole_vertices = 8;
  double hole_radius = 0.12;  ///< mean radius of a hole, in the units of mean_radius
};

inline constexpr int kMaxSceneVertices = 10000;  ///< per ring
inline constexpr int kMaxSceneHoles = 100;  ///< about 50 of the default size fit

/// A random simple polygon, star-shaped about the origin (sorted random angles, random radii),
/// with `holes` random holes placed by rejection so that the result is valid. Deterministic for
/// a given seed. \throws InvalidWorkspace for options out of range, or if no valid placement is
/// found after many attempts.
Workspace generate_scene(std::uint64_t seed, const SceneOptions& options = {});

/// Parameters of generate_campus.
struct CampusOptions {
  int columns = 10, rows = 10;  ///< buildings per row and per column (1 … 40 each)
  double building = 24;         ///< side of a building's square floor plan (m)
  double gap = 12;              ///< between buildings, crossed by corridors (m)
  double corridor = 3;          ///< corridor width (m)
};

/// A seeded campus: columns × rows square floor plans, each split into 3–6 × 3–6 rooms by walls
/// with a door per wall, furnished with 2–5 obstacles per room, joined by corridors to their
/// neighbours. Drawn on a 0.25 m raster and traced exactly (axis-parallel edges); the default is
/// 100 floor plans, about 34,000 edges in all. \throws InvalidWorkspace for options out of range.
Workspace generate_campus(std::uint64_t seed, const CampusOptions& options = {});

/// Small deterministic PRNG (splitmix64) so that seeded scenes and poses do not depend on the
/// standard library's distributions.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  /// Next 64 random bits. O(1).
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::uint64_t state_;
};

}  // namespace fdml
