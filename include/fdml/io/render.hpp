#pragma once
/// \file
/// Pictures of a localization: the workspace, the preimage of each reading projected onto the
/// plane, the intersection cloud and the ranked estimates (SVG), and the clouds in (x, y, θ) as
/// cube meshes (PLY, OBJ), like the paper's Fig. 1.
#include <optional>
#include <string>
#include <vector>

#include "fdml/localize/localizer.hpp"

namespace fdml {

struct RenderInput {
  const Workspace* workspace = nullptr;
  /// For a map interval: W⁻ and W⁺, drawn as dashed outlines; the grid spans bbox(W⁺).
  const Workspace* inner = nullptr;
  const Workspace* outer = nullptr;
  std::vector<VoxelCloud> preimages;  ///< one cloud per reading (may be empty or coarser)
  VoxelCloud cloud;                   ///< the intersection cloud
  std::vector<Estimate> estimates;    ///< ranked, best first
  std::optional<Pose<double>> truth;
  std::string title;
  /// Draw each preimage's slice at this heading (±1 cell) strongly, over its faint projection;
  /// default: the best estimate's heading. A full projection covers most of a room.
  std::optional<double> slice_theta;
};

/// SVG picture (y up, metres): walls black, holes filled, one translucent colour per reading
/// (faint: projection over all headings; strong: the slice at `slice_theta`),
/// the cloud, estimates as arrows (best highlighted), the truth, a scale bar and a legend.
/// Elements carry classes for tools and tests: `ring`, `preimage`, `cloud`, `estimate`, `truth`.
std::string render_svg(const RenderInput& in, double width_px = 900);

/// The clouds as coloured cubes: x and y in metres, θ scaled by max(width, height)/(2π) so the
/// picture is not flat. `.ply` (ASCII, per-vertex colour) or `.obj` (`v x y z r g b`).
std::string render_ply(const RenderInput& in);
std::string render_obj(const RenderInput& in);

/// Converts an SVG file to PNG with `rsvg-convert` (spawned without a shell) when it is on PATH;
/// false if it is not. \throws IoError naming the PNG if rsvg-convert runs and fails.
bool svg_to_png(const std::string& svg_path, const std::string& png_path);

}  // namespace fdml
