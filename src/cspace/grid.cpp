#include "fdml/cspace/grid.hpp"

#include <gmpxx.h>
#include <mpfr.h>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace fdml {
namespace {

// Bounds of x0 + i·(x1 − x0)/n rounded down and up. With x0 = A·2^e and x1 = B·2^e for integers
// A, B (e the lesser exponent), boundary i is N_i·2^e/n for the integer N_i = n·A + i·(B − A): one
// integer addition and two correctly rounded divisions each, no rational normalisation.
void boundaries(double x0, double x1, int n, std::vector<double>& lo, std::vector<double>& hi) {
  lo.resize(n + 1);
  hi.resize(n + 1);
  int e0 = 0, e1 = 0;
  const double f0 = std::frexp(x0, &e0), f1 = std::frexp(x1, &e1);  // x = f·2^k, f·2^53 an integer
  if (x0 == 0) e0 = e1;
  if (x1 == 0) e1 = e0;
  const int e = std::min(e0, e1) - 53;
  mpz_class a(std::ldexp(f0, 53)), b(std::ldexp(f1, 53));
  mpz_mul_2exp(a.get_mpz_t(), a.get_mpz_t(), static_cast<mp_bitcnt_t>(e0 - 53 - e));
  mpz_mul_2exp(b.get_mpz_t(), b.get_mpz_t(), static_cast<mp_bitcnt_t>(e1 - 53 - e));
  const mpz_class step = b - a;
  mpz_class num = a * n;
  // |N_i| ≤ n·max(|A|, |B|): this many bits hold every N_i exactly.
  const mpz_class bound = (abs(a) > abs(b) ? abs(a) : abs(b)) * n;
  mpfr_t exact, r;
  mpfr_init2(exact, static_cast<mpfr_prec_t>(mpz_sizeinbase(bound.get_mpz_t(), 2) + 1));
  mpfr_init2(r, 53);
  for (int i = 0; i <= n; ++i, num += step) {
    mpfr_set_z(exact, num.get_mpz_t(), MPFR_RNDN);
    for (const mpfr_rnd_t dir : {MPFR_RNDD, MPFR_RNDU}) {
      mpfr_div_ui(r, exact, static_cast<unsigned long>(n), dir);
      mpfr_mul_2si(r, r, e, dir);
      (dir == MPFR_RNDD ? lo : hi)[i] = mpfr_get_d(r, dir);
    }
  }
  mpfr_clear(exact);
  mpfr_clear(r);
}

}  // namespace

namespace {

// The margins by which CellMask widens what it rasterises, in x and y: a thousandth of a cell
// (which dwarfs the rounding of these doubles while the cells are no finer than Grid::max_cells
// allows) and a term in the coordinates' ulp beyond that.
std::pair<double, double> mask_margins(const Grid& grid) {
  const BBox2& b = grid.box();
  const double ulps = 1e-13 * b.magnitude();
  return {1e-3 * (b.width() / grid.n()) + ulps, 1e-3 * (b.height() / grid.n()) + ulps};
}

}  // namespace

Grid::Grid(const BBox2& box, int n) : box_(box), n_(n) {
  boundaries(box.xmin, box.xmax, n, xlo_, xhi_);
  boundaries(box.ymin, box.ymax, n, ylo_, yhi_);
}

int Grid::max_cells(const BBox2& b) {
  const double magnitude = b.magnitude();
  const double cells = std::min(b.width(), b.height()) / (1e-9 * magnitude);
  return cells >= (1 << 30) || magnitude == 0 ? (1 << 30) : static_cast<int>(cells);
}

double Grid::theta_at(double k) const { return -std::numbers::pi + k * 2 * std::numbers::pi / n_; }

int Grid::cell_x(double x) const {
  return cell_index((x - box_.xmin) / box_.width() * n_, n_);
}
int Grid::cell_y(double y) const {
  return cell_index((y - box_.ymin) / box_.height() * n_, n_);
}
int Grid::cell_theta(double theta) const {
  return cell_index((theta + std::numbers::pi) / (2 * std::numbers::pi) * n_, n_);
}

CellWindow CellMask::clamped(CellWindow win, int n) {
  win.i0 = std::clamp(win.i0, 0, n);
  win.i1 = std::clamp(win.i1, win.i0, n);
  win.j0 = std::clamp(win.j0, 0, n);
  win.j1 = std::clamp(win.j1, win.j0, n);
  return win;
}

std::vector<std::uint8_t> CellMask::states(const Workspace& w, const Grid& grid, const CellWindow& win) {
  const int wx = win.i1 - win.i0;
  std::vector<std::uint8_t> m(static_cast<std::size_t>(wx) * (win.j1 - win.j0), 0);
  auto at = [&](int i, int j) -> std::uint8_t& { return m[static_cast<std::size_t>(j - win.j0) * wx + (i - win.i0)]; };
  const BBox2& b = grid.box();
  const int n = grid.n();
  const double cw = b.width() / n, ch = b.height() / n;
  // 1. Cells a boundary edge may touch: rasterise each edge column by column, with a margin of a
  //    thousandth of a cell that dwarfs the rounding of these doubles while the cells are no
  //    finer than Grid::max_cells allows, and a term in the coordinates' ulp beyond that.
  const auto [mx, my] = mask_margins(grid);
  for (const Edge& e : w.edges()) {
    const double xa = std::min(e.a.x, e.b.x), xb = std::max(e.a.x, e.b.x);
    const int i0 = std::max(grid.cell_x(xa - mx), win.i0), i1 = std::min(grid.cell_x(xb + mx), win.i1 - 1);
    for (int i = i0; i <= i1; ++i) {
      const double cx0 = std::max(xa, b.xmin + i * cw - mx), cx1 = std::min(xb, b.xmin + (i + 1) * cw + mx);
      double ya, yb;
      if (e.b.x == e.a.x) {
        ya = std::min(e.a.y, e.b.y);
        yb = std::max(e.a.y, e.b.y);
      } else {
        const double slope = (e.b.y - e.a.y) / (e.b.x - e.a.x);
        const double y0 = e.a.y + slope * (cx0 - e.a.x), y1 = e.a.y + slope * (cx1 - e.a.x);
        ya = std::max(std::min(y0, y1), std::min(e.a.y, e.b.y));
        yb = std::min(std::max(y0, y1), std::max(e.a.y, e.b.y));
      }
      const int j0 = std::max(grid.cell_y(ya - my), win.j0), j1 = std::min(grid.cell_y(yb + my), win.j1 - 1);
      for (int j = j0; j <= j1; ++j) at(i, j) = 2;
    }
  }
  // 2. Untouched cells lie wholly inside or wholly outside: decide by the parity of boundary
  //    crossings left of the cell centre on its row. Each row asks only the edges whose rows
  //    (widened by one) hold it: a sweep over the edges by their first row.
  struct Rows {
    int j0, j1;
    const Edge* e;
  };
  std::vector<Rows> by_row;
  auto row_of = [&](double y) { return std::clamp((y - b.ymin) / ch - 0.5, win.j0 - 2.0, win.j1 + 1.0); };
  for (const Edge& e : w.edges()) {
    const double lo = std::min(e.a.y, e.b.y), hi = std::max(e.a.y, e.b.y);
    const int j0 = std::max(static_cast<int>(std::floor(row_of(lo))) - 1, win.j0);
    const int j1 = std::min(static_cast<int>(std::ceil(row_of(hi))) + 1, win.j1 - 1);
    if (lo < hi && j0 <= j1) by_row.push_back({j0, j1, &e});
  }
  std::sort(by_row.begin(), by_row.end(), [](const Rows& u, const Rows& v) { return u.j0 < v.j0; });
  std::vector<const Rows*> active;
  std::size_t next = 0;
  std::vector<double> xs;
  for (int j = win.j0; j < win.j1; ++j) {
    const double yc = b.ymin + (j + 0.5) * ch;
    std::erase_if(active, [j](const Rows* r) { return r->j1 < j; });
    for (; next < by_row.size() && by_row[next].j0 <= j; ++next) active.push_back(&by_row[next]);
    xs.clear();
    for (const Rows* r : active) {
      const Edge& e = *r->e;
      if ((e.a.y > yc) != (e.b.y > yc))
        xs.push_back(e.a.x + (yc - e.a.y) * (e.b.x - e.a.x) / (e.b.y - e.a.y));
    }
    std::sort(xs.begin(), xs.end());
    // A centre xc is inside when an odd number of crossings lie left of it: xs[2k] < xc ≤ xs[2k+1].
    auto centre = [&](int i) { return b.xmin + (i + 0.5) * cw; };
    auto first_right_of = [&](double x) {  // the first column whose centre is right of x
      int i = static_cast<int>(std::clamp(std::floor((x - b.xmin) / cw - 0.5) + 1, double(win.i0), double(win.i1)));
      while (i > win.i0 && centre(i - 1) > x) --i;
      while (i < win.i1 && centre(i) <= x) ++i;
      return i;
    };
    for (std::size_t k = 0; k < xs.size(); k += 2) {
      const int from = first_right_of(xs[k]), to = k + 1 < xs.size() ? first_right_of(xs[k + 1]) : win.i1;
      for (int i = from; i < to; ++i) {
        auto& cell = at(i, j);
        cell |= cell == 0;
      }
    }
  }
  return m;
}

CellMask::CellMask(const PixelRaster& r, const Grid& grid, CellWindow window) {
  window = clamped(window, grid.n());
  const int wx = window.i1 - window.i0;
  std::vector<std::uint8_t> m(static_cast<std::size_t>(wx) * (window.j1 - window.j0), 0);
  const BBox2& b = grid.box();
  const int n = grid.n();
  // The margin of states(): pixel corners and cell indices are rounded doubles.
  const auto [mx, my] = mask_margins(grid);
  const double c = std::cos(r.yaw), s = std::sin(r.yaw);
  // A pixel's extent along x and y from its lower-left corner (rotated pixels: their boxes).
  const double ex0 = std::min({0.0, c, -s, c - s}) * r.resolution, ex1 = std::max({0.0, c, -s, c - s}) * r.resolution;
  const double ey0 = std::min({0.0, s, c, s + c}) * r.resolution, ey1 = std::max({0.0, s, c, s + c}) * r.resolution;
  const double slack = 1e-12 * r.resolution;  // the rounding of c and s times a pixel
  auto mark = [&](int i0, int i1, int j0, int j1) {
    for (int jj = j0; jj <= j1; ++jj)
      std::fill(m.begin() + static_cast<std::ptrdiff_t>(jj - window.j0) * wx + (i0 - window.i0),
                m.begin() + static_cast<std::ptrdiff_t>(jj - window.j0) * wx + (i1 - window.i0) + 1, std::uint8_t{1});
  };
  if (r.yaw == 0) {
    // Unrotated pixels: a column's cells and a row's are each computed once, with the slack of
    // the farthest pixel (no smaller than each pixel's below).
    const double sx = mx + slack * (1.0 + r.width + r.height), sy = my + slack * (1.0 + r.width + r.height);
    std::vector<int> ci0(static_cast<std::size_t>(r.width), 1), ci1(static_cast<std::size_t>(r.width), 0);
    for (int i = 0; i < r.width; ++i) {
      const double x = r.origin_x + i * r.resolution;
      if (x + r.resolution + sx < b.xmin || x - sx > b.xmax) continue;
      ci0[static_cast<std::size_t>(i)] = std::max(grid.cell_x(x - sx), window.i0);
      ci1[static_cast<std::size_t>(i)] = std::min(grid.cell_x(x + r.resolution + sx), window.i1 - 1);
    }
    for (int j = 0; j < r.height; ++j) {
      const double y = r.origin_y + j * r.resolution;
      if (y + r.resolution + sy < b.ymin || y - sy > b.ymax) continue;
      const int j0 = std::max(grid.cell_y(y - sy), window.j0), j1 = std::min(grid.cell_y(y + r.resolution + sy), window.j1 - 1);
      if (j0 > j1) continue;
      // A run of pixels covers the cells from its first pixel's to its last's.
      const std::uint8_t* row = r.on.data() + static_cast<std::size_t>(j) * r.width;
      for (int i = 0; i < r.width;) {
        if (!row[i] || ci0[static_cast<std::size_t>(i)] > ci1[static_cast<std::size_t>(i)]) {
          ++i;
          continue;
        }
        const int first = i;
        while (i + 1 < r.width && row[i + 1] && ci0[static_cast<std::size_t>(i + 1)] <= ci1[static_cast<std::size_t>(i + 1)]) ++i;
        mark(ci0[static_cast<std::size_t>(first)], ci1[static_cast<std::size_t>(i)], j0, j1);
        ++i;
      }
    }
    *this = CellMask(n, window, m);
    return;
  }
  for (int j = 0; j < r.height; ++j)
    for (int i = 0; i < r.width; ++i) {
      if (!r.on[static_cast<std::size_t>(j) * r.width + i]) continue;
      const double u = i * r.resolution, v = j * r.resolution;
      const double x = r.origin_x + (r.yaw == 0 ? u : c * u - s * v), y = r.origin_y + (r.yaw == 0 ? v : s * u + c * v);
      const double sx = mx + slack * (1.0 + i + j), sy = my + slack * (1.0 + i + j);
      const int i0 = std::max(grid.cell_x(x + ex0 - sx), window.i0), i1 = std::min(grid.cell_x(x + ex1 + sx), window.i1 - 1);
      const int j0 = std::max(grid.cell_y(y + ey0 - sy), window.j0), j1 = std::min(grid.cell_y(y + ey1 + sy), window.j1 - 1);
      if (x + ex1 + sx < b.xmin || x + ex0 - sx > b.xmax || y + ey1 + sy < b.ymin || y + ey0 - sy > b.ymax) continue;
      if (i0 <= i1) mark(i0, i1, j0, j1);
    }
  *this = CellMask(n, window, m);
}

CellMask::CellMask(const Workspace& w, const Grid& grid) : CellMask(w, grid, all(grid)) {}

CellMask::CellMask(const Workspace& w, const Grid& grid, CellWindow window)
    : CellMask(grid.n(), clamped(window, grid.n()), states(w, grid, clamped(window, grid.n()))) {}

std::pair<CellMask, CellMask> CellMask::outer_and_band(const Workspace& inner, const Workspace& outer,
                                                       const Grid& grid, CellWindow window) {
  window = clamped(window, grid.n());
  const std::vector<std::uint8_t> si = states(inner, grid, window), so = states(outer, grid, window);
  std::vector<std::uint8_t> band(si.size());
  for (std::size_t c = 0; c < band.size(); ++c) band[c] = si[c] == 2 || so[c] == 2 || (so[c] == 1 && si[c] == 0);
  return {CellMask(grid.n(), window, so), CellMask(grid.n(), window, band)};
}

CellMask::CellMask(int n, CellWindow window, const std::vector<std::uint8_t>& m) : n_(n), window_(window) {
  const int wx = window.i1 - window.i0, wy = window.j1 - window.j0;
  const std::size_t s = wx + 1;
  sum_.assign(s * (wy + 1), 0);
  for (int j = 0; j < wy; ++j) {
    const std::uint8_t* row = m.data() + static_cast<std::size_t>(j) * wx;
    const std::uint32_t* above = sum_.data() + j * s;
    std::uint32_t* here = sum_.data() + (j + 1) * s;
    std::uint32_t run = 0;  // this row's marked cells so far
    for (int i = 0; i < wx; ++i) {
      run += row[i] != 0;
      here[i + 1] = above[i + 1] + run;
    }
  }
}

bool CellMask::any(int i0, int i1, int j0, int j1) const {
  i0 = std::max(i0, 0);
  j0 = std::max(j0, 0);
  i1 = std::min(i1, n_ - 1);
  j1 = std::min(j1, n_ - 1);
  if (i0 > i1 || j0 > j1) return false;
  const CellWindow& w = window_;
  if (i0 < w.i0 || i1 >= w.i1 || j0 < w.j0 || j1 >= w.j1) return true;  // partly unknown
  const std::size_t s = w.i1 - w.i0 + 1;
  i0 -= w.i0;
  i1 -= w.i0;
  j0 -= w.j0;
  j1 -= w.j0;
  const std::uint32_t v = sum_[(j1 + 1) * s + i1 + 1] - sum_[j0 * s + i1 + 1] - sum_[(j1 + 1) * s + i0] + sum_[j0 * s + i0];
  return v != 0;
}

}  // namespace fdml
