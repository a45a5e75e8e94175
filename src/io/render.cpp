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
  double scale, margin, width, height;
  double px(double x) const { return margin + (x - box.xmin) * scale; }
  double py(double y) const { return margin + (box.ymax - y) * scale; }  // SVG y grows downwards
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

std::string render_svg(const RenderInput& in, double width_px) {
  const Workspace& w = *in.workspace;
  Frame f;
  f.box = (in.outer ? in.outer : in.workspace)->bbox();
  f.margin = 20;
  const double legend_w = 190;
  f.scale = (width_px - 2 * f.margin - legend_w) / std::max(f.box.width(), 1e-300);
  f.width = width_px;
  f.height = std::max(2 * f.margin + f.box.height() * f.scale + 40, 260.0);
  std::ostringstream s;
  s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << fmt(f.width) << "\" height=\"" << fmt(f.height)
    << "\" viewBox=\"0 0 " << fmt(f.width) << " " << fmt(f.height) << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  s << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  if (!in.title.empty()) s << "<title>" << in.title << "</title>\n";
  // Free space light, holes filled grey, walls black.
  for (std::size_t r = 0; r < w.rings().size(); ++r) {
    s << "<path class=\"ring\" d=\"";
    const Ring& ring = w.rings()[r];
    for (std::size_t v = 0; v < ring.size(); ++v) s << (v ? "L" : "M") << fmt(f.px(ring[v].x)) << "," << fmt(f.py(ring[v].y));
    s << "Z\" fill=\"" << (r == 0 ? "#f7f7f7" : "#666666") << "\" stroke=\"black\" stroke-width=\"1.5\"/>\n";
  }
  for (const auto& [bound, colour] : {std::pair{in.inner, "#2ca02c"}, std::pair{in.outer, "#1f77b4"}}) {
    if (!bound) continue;
    for (const Ring& ring : bound->rings()) {
      s << "<path class=\"map-bound\" d=\"";
      for (std::size_t v = 0; v < ring.size(); ++v) s << (v ? "L" : "M") << fmt(f.px(ring[v].x)) << "," << fmt(f.py(ring[v].y));
      s << "Z\" fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"1\" stroke-dasharray=\"4,3\"/>\n";
    }
  }
  std::optional<double> slice = in.slice_theta;
  if (!slice && !in.estimates.empty()) slice = in.estimates[0].pose.theta;
  for (std::size_t i = 0; i < in.preimages.size(); ++i)
    projection(s, in.preimages[i], f, "preimage", kPalette[i % 8], 0.05);
  if (slice)
    for (std::size_t i = 0; i < in.preimages.size(); ++i)
      projection(s, in.preimages[i], f, "preimage-slice", kPalette[i % 8], 0.6, slice);
  projection(s, in.cloud, f, "cloud", "#d62728", 0.9, {}, "#7f0000");
  const double len = 0.04 * std::hypot(f.box.width(), f.box.height()) * f.scale;
  for (std::size_t e = in.estimates.size(); e-- > 0;) {
    const bool best = e == 0;
    char label[128];
    std::snprintf(label, sizeof label, "#%zu x=%.4f y=%.4f theta=%.4f loss=%.3g voxels=%zu", e + 1,
                  in.estimates[e].pose.x, in.estimates[e].pose.y, in.estimates[e].pose.theta, in.estimates[e].loss,
                  in.estimates[e].voxels);
    arrow(s, f, in.estimates[e].pose, best ? 1.4 * len : len, best ? "#000000" : "#555555", best ? 2.5 : 1.2,
          best ? "estimate best" : "estimate", label);
  }
  if (in.truth) arrow(s, f, *in.truth, 1.2 * len, "#2ca02c", 2, "truth", "truth");
  // Scale bar.
  const double bar = nice_length(0.25 * f.box.width());
  const double by = f.margin + f.box.height() * f.scale + 25;
  s << "<g class=\"scale\"><line x1=\"" << fmt(f.margin) << "\" y1=\"" << fmt(by) << "\" x2=\"" << fmt(f.margin + bar * f.scale)
    << "\" y2=\"" << fmt(by) << "\" stroke=\"black\" stroke-width=\"3\"/><text x=\"" << fmt(f.margin + bar * f.scale + 6)
    << "\" y=\"" << fmt(by + 4) << "\">" << bar << " m</text></g>\n";
  // Legend.
  const double lx = f.width - legend_w + 10;
  double ly = f.margin + 10;
  s << "<g class=\"legend\">\n";
  auto entry = [&](const std::string& colour, double opacity, const std::string& text) {
    s << "<rect x=\"" << fmt(lx) << "\" y=\"" << fmt(ly - 9) << "\" width=\"14\" height=\"10\" fill=\"" << colour
      << "\" fill-opacity=\"" << opacity << "\"/><text x=\"" << fmt(lx + 20) << "\" y=\"" << fmt(ly) << "\">" << text
      << "</text>\n";
    ly += 18;
  };
  for (std::size_t i = 0; i < in.preimages.size(); ++i) entry(kPalette[i % 8], 0.6, "reading " + std::to_string(i + 1));
  if (slice && !in.preimages.empty()) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "(strong: at heading %.2f rad)", *slice);
    s << "<text x=\"" << fmt(lx) << "\" y=\"" << fmt(ly) << "\" font-size=\"10\">" << buf << "</text>\n";
    ly += 18;
  }
  entry("#d62728", 0.85, "cloud (" + std::to_string(in.cloud.size()) + " voxels)");
  entry("#000000", 1, "best estimate");
  if (in.estimates.size() > 1) entry("#555555", 1, "other estimates (" + std::to_string(in.estimates.size() - 1) + ")");
  if (in.truth) entry("#2ca02c", 1, "truth");
  s << "</g>\n</svg>\n";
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
