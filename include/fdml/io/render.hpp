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
  std::vector<Measurement> readings;  ///< drawn as rays from the best estimate
  std::optional<Pose<double>> truth;
  std::string title;
  /// Draw each preimage's slice at this heading (±1 cell) strongly, over its faint projection;
  /// default: the best estimate's heading. A full projection covers most of a room.
  std::optional<double> slice_theta;
};

/// SVG picture of "where can I be?" (y up, metres): the map (walls black, holes grey), the
/// certified cloud faint, each component as a heading arrow at its estimate (the best one black
/// and labelled #1, the others boxed), the truth ringed in green and named, each reading's ray
/// drawn from the best estimate, a scale bar, a legend, and an inset of the readings' preimages
/// (faint over all headings, strong at `slice_theta`). Elements carry classes for tools and
/// tests: `ring`, `cloud`, `estimate`, `truth`, `ray`, `inset`, `preimage`, `preimage-slice`.
std::string render_svg(const RenderInput& in, double width_px = 900);

/// The clouds as coloured cubes: x and y in metres, θ scaled by max(width, height)/(2π) so the
/// picture is not flat. `.ply` (ASCII, per-vertex colour) or `.obj` (`v x y z r g b`).
std::string render_ply(const RenderInput& in);
std::string render_obj(const RenderInput& in);

/// Converts an SVG file to PNG with `rsvg-convert` (spawned without a shell) when it is on PATH;
/// false if it is not. \throws IoError naming the PNG if rsvg-convert runs and fails.
bool svg_to_png(const std::string& svg_path, const std::string& png_path);

}  // namespace fdml
