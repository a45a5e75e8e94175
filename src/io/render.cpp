#include "fdml/io/render.hpp"

#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstring>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <numbers>
#include <sstream>

#include "fdml/error.hpp"

extern char** environ;

namespace fdml {
namespace {

constexpr const char* kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"};

struct Frame {
  BBox2 box;
  double scale = 1, ox = 0, oy = 0;  // pixels per metre; pixel of (xmin, ymax)
  double px(double x) const { return ox + (x - box.xmin) * scale; }
  double py(double y) const { return oy + (box.ymax - y) * scale; }  // SVG y grows downwards
};

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

// The xy-projection of a cloud as horizontal runs of cells, one <rect> per run.
// `slice`: only voxels whose θ cell is within one cell of that heading.
void projection(std::ostringstream& s, const VoxelCloud& c, const Frame& f, const std::string& cls,
                const std::string& colour, double opacity, std::optional<double> slice = {},
                const std::string& stroke = "none") {
  if (c.empty()) return;
  const int n = c.n();
  const int ks = slice ? cell_index((*slice + std::numbers::pi) / (2 * std::numbers::pi) * n, n) : 0;
  std::map<int, std::vector<int>> rows;  // j → sorted i
  for (std::uint64_t key : c.keys()) {
    const VoxelIndex v = VoxelCloud::index_of(key);
    if (slice) {
      const int dk = std::abs(v.k - ks);
      if (std::min(dk, n - dk) > 1) continue;
    }
    rows[v.j].push_back(v.i);
  }
  const double cw = f.box.width() / n, ch = f.box.height() / n;
  s << "<g class=\"" << cls << "\" fill=\"" << colour << "\" fill-opacity=\"" << opacity << "\" stroke=\"" << stroke
    << "\" stroke-width=\"0.8\">\n";
  for (auto& [j, is] : rows) {
    std::sort(is.begin(), is.end());
    is.erase(std::unique(is.begin(), is.end()), is.end());
    for (std::size_t a = 0; a < is.size();) {
      std::size_t b = a;
      while (b + 1 < is.size() && is[b + 1] == is[b] + 1) ++b;
      const double x0 = f.box.xmin + is[a] * cw, x1 = f.box.xmin + (is[b] + 1) * cw;
      const double y1 = f.box.ymin + (j + 1) * ch;
      s << "<rect x=\"" << fmt(f.px(x0)) << "\" y=\"" << fmt(f.py(y1)) << "\" width=\"" << fmt((x1 - x0) * f.scale)
        << "\" height=\"" << fmt(ch * f.scale) << "\"/>\n";
      a = b + 1;
    }
  }
  s << "</g>\n";
}

void arrow(std::ostringstream& s, const Frame& f, const Pose<double>& q, double len, const std::string& colour,
           double stroke, const std::string& cls, const std::string& label) {
  const double x0 = f.px(q.x), y0 = f.py(q.y);
  const double x1 = x0 + len * std::cos(q.theta), y1 = y0 - len * std::sin(q.theta);
  const double hx = 0.35 * len, a1 = q.theta + 2.6, a2 = q.theta - 2.6;
  s << "<g class=\"" << cls << "\" stroke=\"" << colour << "\" stroke-width=\"" << stroke << "\" fill=\"" << colour << "\">";
  if (!label.empty()) s << "<title>" << label << "</title>";
  s << "<circle cx=\"" << fmt(x0) << "\" cy=\"" << fmt(y0) << "\" r=\"" << fmt(1.2 * stroke + 1) << "\"/>";
  s << "<line x1=\"" << fmt(x0) << "\" y1=\"" << fmt(y0) << "\" x2=\"" << fmt(x1) << "\" y2=\"" << fmt(y1) << "\"/>";
  s << "<polygon points=\"" << fmt(x1) << "," << fmt(y1) << " " << fmt(x1 + hx * std::cos(a1)) << ","
    << fmt(y1 - hx * std::sin(a1)) << " " << fmt(x1 + hx * std::cos(a2)) << "," << fmt(y1 - hx * std::sin(a2))
    << "\"/></g>\n";
}

double nice_length(double target) {
  const double p = std::pow(10.0, std::floor(std::log10(target)));
  for (double m : {5.0, 2.0, 1.0})
    if (m * p <= target) return m * p;
  return p;
}

}  // namespace

namespace {

void ring_path(std::ostringstream& s, const Ring& ring, const Frame& f) {
  for (std::size_t v = 0; v < ring.size(); ++v) s << (v ? "L" : "M") << fmt(f.px(ring[v].x)) << "," << fmt(f.py(ring[v].y));
  s << "Z";
}

// Free space white, holes grey, walls black; a map interval's W⁻ and W⁺ dashed.
void draw_map(std::ostringstream& s, const RenderInput& in, const Frame& f, double wall, const char* cls) {
  const Workspace& w = *in.workspace;
  for (std::size_t r = 0; r < w.rings().size(); ++r) {
    s << "<path class=\"" << cls << "\" d=\"";
    ring_path(s, w.rings()[r], f);
    s << "\" fill=\"" << (r == 0 ? "#ffffff" : "#8c8c8c") << "\" stroke=\"black\" stroke-width=\"" << wall << "\"/>\n";
  }
  for (const auto& [bound, colour] : {std::pair{in.inner, "#2ca02c"}, std::pair{in.outer, "#1f77b4"}}) {
    if (!bound) continue;
    for (const Ring& ring : bound->rings()) {
      s << "<path class=\"map-bound\" d=\"";
      ring_path(s, ring, f);
      s << "\" fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"0.8\" stroke-dasharray=\"4,3\"/>\n";
    }
  }
}

void label(std::ostringstream& s, double x, double y, const std::string& text, const char* colour, int size = 11) {
  s << "<text x=\"" << fmt(x) << "\" y=\"" << fmt(y) << "\" fill=\"" << colour << "\" font-size=\"" << size
    << "\" stroke=\"white\" stroke-width=\"3\" paint-order=\"stroke\">" << text << "</text>\n";
}

}  // namespace

std::string render_svg(const RenderInput& in, double width_px) {
  constexpr double margin = 20, side = 260;  // the side column: legend and the preimages' inset
  Frame f;
  f.box = (in.outer ? in.outer : in.workspace)->bbox();
  f.scale = (width_px - 3 * margin - side) / std::max(f.box.width(), 1e-300);
  f.ox = margin;
  f.oy = margin + 18;
  const double map_h = f.box.height() * f.scale;
  Frame inset;
  inset.box = f.box;
  inset.scale = (side - 10) / std::max(f.box.width(), 1e-300);
  const double inset_h = f.box.height() * inset.scale;
  const std::size_t rows = 5 + in.readings.size();
  const double legend_h = 18.0 * rows + 30;
  const double height = std::max(f.oy + map_h + 45, margin + legend_h + inset_h + 60);
  inset.ox = width_px - side - margin + 5;
  inset.oy = margin + legend_h + 30;

  std::ostringstream s;
  s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << fmt(width_px) << "\" height=\"" << fmt(height)
    << "\" viewBox=\"0 0 " << fmt(width_px) << " " << fmt(height) << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  s << "<rect width=\"100%\" height=\"100%\" fill=\"#eeeeee\"/>\n";
  if (!in.title.empty()) s << "<title>" << in.title << "</title>\n";

  // Where can I be? The map, the certified cloud, each component's box and estimate.
  draw_map(s, in, f, 1.5, "ring");
  projection(s, in.cloud, f, "cloud", "#d62728", 0.35, {}, "none");
  const double len = std::clamp(0.035 * std::hypot(f.box.width(), f.box.height()) * f.scale, 20.0, 45.0);
  // The best kMaxDrawn components: more would hide the map (the legend gives the count).
  constexpr std::size_t kMaxDrawn = 40;
  const std::size_t drawn = std::min(in.estimates.size(), kMaxDrawn);
  for (std::size_t e = drawn; e-- > 1;) {
    const auto& b = in.estimates[e].box;
    s << "<rect class=\"component-box\" x=\"" << fmt(f.px(b[0])) << "\" y=\"" << fmt(f.py(b[3])) << "\" width=\""
      << fmt((b[1] - b[0]) * f.scale) << "\" height=\"" << fmt((b[3] - b[2]) * f.scale)
      << "\" fill=\"none\" stroke=\"#666666\" stroke-width=\"0.8\" stroke-dasharray=\"3,2\"/>\n";
  }
  // Each reading's ray, drawn from the best estimate: where its wall should be.
  if (!in.estimates.empty()) {
    const Pose<double>& q = in.estimates[0].pose;
    s << "<g class=\"rays\">\n";
    for (std::size_t i = 0; i < in.readings.size(); ++i) {
      const Measurement& m = in.readings[i];
      const Pose<double> sp = compose(q, m.motion);
      const bool none = m.no_return();
      const double d = none ? m.max_range : m.distance;
      if (!std::isfinite(d)) continue;
      const double x1 = sp.x + d * std::cos(sp.theta), y1 = sp.y + d * std::sin(sp.theta);
      s << "<g class=\"ray\" stroke=\"" << kPalette[i % 8] << "\" fill=\"" << kPalette[i % 8] << "\"><line x1=\""
        << fmt(f.px(sp.x)) << "\" y1=\"" << fmt(f.py(sp.y)) << "\" x2=\"" << fmt(f.px(x1)) << "\" y2=\"" << fmt(f.py(y1))
        << "\" stroke-width=\"1.6\"" << (none ? " stroke-dasharray=\"5,3\"" : "") << "/><circle cx=\"" << fmt(f.px(x1))
        << "\" cy=\"" << fmt(f.py(y1)) << "\" r=\"3\"/></g>\n";
      label(s, f.px(x1) + 4, f.py(y1) - 4, std::to_string(i + 1), kPalette[i % 8], 10);
    }
    s << "</g>\n";
  }
  if (in.truth) {
    // A ring around the true position, its arrow, and its name on the far side from the best estimate.
    arrow(s, f, *in.truth, 0.8 * len, "#2ca02c", 1.8, "truth", "truth");
    const double tx = f.px(in.truth->x), ty = f.py(in.truth->y);
    s << "<circle class=\"truth-ring\" cx=\"" << fmt(tx) << "\" cy=\"" << fmt(ty) << "\" r=\"11\" fill=\"none\" stroke=\"#2ca02c\" stroke-width=\"2.5\"/>\n";
    // Behind the truth's heading, so that neither its arrow nor #1's covers the name.
    label(s, tx - 24 * std::cos(in.truth->theta) - 14, ty + 24 * std::sin(in.truth->theta) + 4, "truth", "#1a7f1a", 12);
  }
  for (std::size_t e = drawn; e-- > 0;) {
    const bool best = e == 0;
    char text[128];
    std::snprintf(text, sizeof text, "#%zu x=%.4f y=%.4f theta=%.4f loss=%.3g voxels=%zu", e + 1,
                  in.estimates[e].pose.x, in.estimates[e].pose.y, in.estimates[e].pose.theta, in.estimates[e].loss,
                  in.estimates[e].voxels);
    arrow(s, f, in.estimates[e].pose, best ? len : 0.7 * len, best ? "#000000" : "#555555", best ? 2.5 : 1.2,
          best ? "estimate best" : "estimate", text);
    const double th = in.estimates[e].pose.theta;  // the label beside the arrow, not on it
    if (e < 9)
      label(s, f.px(in.estimates[e].pose.x) + 14 * std::sin(th) - 6, f.py(in.estimates[e].pose.y) + 14 * std::cos(th) + 4,
            "#" + std::to_string(e + 1), best ? "#000000" : "#555555", best ? 12 : 10);
  }
  // Scale bar.
  const double bar = nice_length(0.25 * f.box.width());
  const double by = f.oy + map_h + 25;
  s << "<g class=\"scale\"><line x1=\"" << fmt(f.ox) << "\" y1=\"" << fmt(by) << "\" x2=\"" << fmt(f.ox + bar * f.scale)
    << "\" y2=\"" << fmt(by) << "\" stroke=\"black\" stroke-width=\"3\"/><text x=\"" << fmt(f.ox + bar * f.scale + 6)
    << "\" y=\"" << fmt(by + 4) << "\">" << bar << " m</text></g>\n";

  // The side column: what the picture says, then the legend.
  const double lx = width_px - side - margin + 5;
  double ly = margin + 6;
  s << "<g class=\"legend\">\n";
  if (!in.title.empty()) {
    s << "<text x=\"" << fmt(lx) << "\" y=\"" << fmt(ly) << "\" font-size=\"13\" font-weight=\"bold\">" << in.title << "</text>\n";
    ly += 22;
  }
  auto swatch = [&](const std::string& shape, const std::string& text) {
    s << shape << "<text x=\"" << fmt(lx + 24) << "\" y=\"" << fmt(ly) << "\">" << text << "</text>\n";
    ly += 18;
  };
  auto line_swatch = [&](const char* colour, double width, const char* dash) {
    return "<line x1=\"" + fmt(lx) + "\" y1=\"" + fmt(ly - 4) + "\" x2=\"" + fmt(lx + 16) + "\" y2=\"" + fmt(ly - 4) +
           "\" stroke=\"" + colour + "\" stroke-width=\"" + fmt(width) + "\"" + (dash[0] ? std::string(" stroke-dasharray=\"") + dash + "\"" : "") + "/>";
  };
  if (!in.estimates.empty()) swatch(line_swatch("#000000", 2.5, ""), "#1 best estimate (heading arrow)");
  if (in.estimates.size() > 1)
    swatch(line_swatch("#666666", 1, "3,2"),
           std::to_string(in.estimates.size() - 1) + " other component(s)" +
               (in.estimates.size() > drawn ? ", " + std::to_string(drawn - 1) + " drawn" : std::string()));
  if (in.truth) swatch(line_swatch("#2ca02c", 2, ""), "truth");
  swatch("<rect x=\"" + fmt(lx) + "\" y=\"" + fmt(ly - 9) + "\" width=\"16\" height=\"10\" fill=\"#d62728\" fill-opacity=\"0.35\"/>",
         "certified cloud (" + std::to_string(in.cloud.size()) + (in.cloud.size() == 1 ? " voxel)" : " voxels)"));
  for (std::size_t i = 0; i < in.readings.size(); ++i) {
    const Measurement& m = in.readings[i];
    char text[96];
    if (m.no_return()) std::snprintf(text, sizeof text, "reading %zu: no return (max %.2f m)", i + 1, m.max_range);
    else std::snprintf(text, sizeof text, "reading %zu: %.3f m, from #1", i + 1, m.distance);
    swatch(line_swatch(kPalette[i % 8], 1.6, m.no_return() ? "5,3" : ""), text);
  }
  s << "</g>\n";

  // Inset: each reading's preimage, faint over all headings, strong at the best estimate's.
  std::optional<double> slice = in.slice_theta;
  if (!slice && !in.estimates.empty()) slice = in.estimates[0].pose.theta;
  if (!in.preimages.empty()) {
    s << "<g class=\"inset\">\n";
    char caption[96];
    if (slice) std::snprintf(caption, sizeof caption, "each reading's preimage at heading %.2f rad", *slice);
    else std::snprintf(caption, sizeof caption, "each reading's preimage");
    s << "<text x=\"" << fmt(inset.ox) << "\" y=\"" << fmt(inset.oy - 8) << "\" font-size=\"11\">" << caption << "</text>\n";
    draw_map(s, in, inset, 0.8, "inset-ring");
    for (std::size_t i = 0; i < in.preimages.size(); ++i)
      projection(s, in.preimages[i], inset, "preimage", kPalette[i % 8], 0.5, slice);
    if (!in.estimates.empty())
      s << "<circle cx=\"" << fmt(inset.px(in.estimates[0].pose.x)) << "\" cy=\"" << fmt(inset.py(in.estimates[0].pose.y))
        << "\" r=\"3\" fill=\"black\"/>\n";
    s << "</g>\n";
  }
  s << "</svg>\n";
  return s.str();
}

namespace {

struct Rgb {
  int r, g, b;
};

Rgb hex(const char* h) {
  unsigned v = 0;
  std::sscanf(h + 1, "%x", &v);
  return {static_cast<int>(v >> 16), static_cast<int>((v >> 8) & 255), static_cast<int>(v & 255)};
}

template <class Emit>
void cubes(const RenderInput& in, Emit&& emit) {
  const BBox2 b = (in.outer ? in.outer : in.workspace)->bbox();
  const double zscale = std::max(b.width(), b.height()) / (2 * std::numbers::pi);
  auto one = [&](const VoxelCloud& c, Rgb colour) {
    for (std::uint64_t key : c.keys()) {
      const VoxelIndex v = VoxelCloud::index_of(key);
      const auto bb = voxel_bounds(b, c.n(), v.i, v.j, v.k);
      emit(bb[0], bb[1], bb[2], bb[3], bb[4] * zscale, bb[5] * zscale, colour);
    }
  };
  for (std::size_t i = 0; i < in.preimages.size(); ++i) one(in.preimages[i], hex(kPalette[i % 8]));
  one(in.cloud, Rgb{214, 39, 40});
}

const int kQuads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};

}  // namespace

std::string render_ply(const RenderInput& in) {
  std::ostringstream verts, faces;
  std::size_t nv = 0, nf = 0;
  cubes(in, [&](double x0, double x1, double y0, double y1, double z0, double z1, Rgb c) {
    for (int k = 0; k < 8; ++k)
      verts << ((k & 1) ? x1 : x0) << " " << ((k & 2) ? y1 : y0) << " " << ((k & 4) ? z1 : z0) << " " << c.r << " "
            << c.g << " " << c.b << "\n";
    for (const auto& q : kQuads) faces << "4 " << nv + q[0] << " " << nv + q[1] << " " << nv + q[2] << " " << nv + q[3] << "\n";
    nv += 8;
    nf += 6;
  });
  std::ostringstream s;
  s << "ply\nformat ascii 1.0\ncomment fdml voxel clouds: x, y in metres, z = theta * max(width, height) / (2 pi)\n"
    << "element vertex " << nv << "\nproperty float x\nproperty float y\nproperty float z\n"
    << "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face " << nf
    << "\nproperty list uchar int vertex_indices\nend_header\n"
    << verts.str() << faces.str();
  return s.str();
}

std::string render_obj(const RenderInput& in) {
  std::ostringstream s;
  s << "# fdml voxel clouds: x, y in metres, z = theta * max(width, height) / (2 pi); v x y z r g b\n";
  std::size_t nv = 0;
  cubes(in, [&](double x0, double x1, double y0, double y1, double z0, double z1, Rgb c) {
    for (int k = 0; k < 8; ++k)
      s << "v " << ((k & 1) ? x1 : x0) << " " << ((k & 2) ? y1 : y0) << " " << ((k & 4) ? z1 : z0) << " " << c.r / 255.0
        << " " << c.g / 255.0 << " " << c.b / 255.0 << "\n";
    for (const auto& q : kQuads)
      s << "f " << nv + q[0] + 1 << " " << nv + q[1] + 1 << " " << nv + q[2] + 1 << " " << nv + q[3] + 1 << "\n";
    nv += 8;
  });
  return s.str();
}

bool svg_to_png(const std::string& svg_path, const std::string& png_path) {
  // Spawned without a shell: file names go to rsvg-convert as they are, quotes and all.
  std::vector<std::string> args{"rsvg-convert", "-o", png_path, svg_path};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, "rsvg-convert", nullptr, nullptr, argv.data(), environ);
  if (spawned == ENOENT) return false;
  if (spawned != 0) throw IoError(png_path + ": cannot run rsvg-convert (" + std::strerror(spawned) + ")");
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw IoError(png_path + ": lost rsvg-convert (" + std::strerror(errno) + ")");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw IoError(png_path + ": rsvg-convert failed on " + svg_path +
                  (WIFEXITED(status) ? " (exit status " + std::to_string(WEXITSTATUS(status)) + ")" : " (killed)"));
  return true;
}

}  // namespace fdml
