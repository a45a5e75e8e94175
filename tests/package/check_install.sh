#!/usr/bin/env bash
# What is installed stands alone: install into a fresh prefix, move the prefix elsewhere, and use
# it from a folder outside both trees: the tool finds its bundled maps under the prefix (and says
# so), `fdml demo` keeps the truth, pkg-config compiles and links a program, and Python imports
# the module from the prefix.
# Usage: check_install.sh BUILD_DIR [with-python]
set -euo pipefail
build="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/first" >/dev/null
mv "$work/first" "$work/prefix"
prefix="$work/prefix"
mkdir "$work/elsewhere" && cd "$work/elsewhere"
unset FDML_DATA_DIR

"$prefix/bin/fdml" --version | tee version.txt
grep -qx "bundled maps: $prefix/share/fdml/maps" version.txt || { echo "FAIL: maps not found under the prefix"; exit 1; }
test -f "$prefix/share/fdml/maps/ros/LICENSE.Apache-2.0" || { echo "FAIL: the maps' licences are not installed"; exit 1; }
test -f "$prefix/share/doc/fdml/LICENSE" || { echo "FAIL: LICENSE is not installed"; exit 1; }

if command -v help2man >/dev/null; then
  grep -q "localize" "$prefix/share/man/man1/fdml.1" || { echo "FAIL: no man page"; exit 1; }
  man -l "$prefix/share/man/man1/fdml.1" 2>/dev/null | grep -q "fdml" || { echo "FAIL: man cannot read the page"; exit 1; }
fi
"$prefix/bin/fdml" demo > demo.txt
grep -q "truth's voxel in the certified cloud: yes" demo.txt || { cat demo.txt; echo "FAIL: demo"; exit 1; }
"$prefix/bin/fdml" localize --map depot --measurements <("$prefix/bin/fdml" simulate --map depot --seed 2) --json > depot.json
grep -q '"status"' depot.json || { echo "FAIL: a bundled ROS map by name"; exit 1; }

cat > probe.cpp <<'CPP'
#include <cstdio>
#include "fdml/fdml.hpp"
int main() {
  const fdml::Workspace w = fdml::Workspace::from_rings({{{0, 0}, {4, 0}, {4, 4}, {0, 4}}});
  fdml::Localizer L(w);
  std::vector<fdml::Measurement> rs;
  for (int i = 0; i < 4; ++i) {
    fdml::Measurement m;
    m.motion = {0, 0, i * 1.5707963267948966};
    m.distance = L.predicted_reading({1, 1, 0}, m.motion);
    m.tolerance = 1e-3;
    rs.push_back(m);
  }
  fdml::LocalizeOptions o;
  o.resolution = 64;
  const fdml::Result r = L.localize(rs, o);
  std::printf("%zu voxels\n", r.cloud.size());
  return r.cloud.size() > 0 ? 0 : 1;
}
CPP
export PKG_CONFIG_PATH="$prefix/lib/pkgconfig"
# shellcheck disable=SC2046
g++ probe.cpp -o probe $(pkg-config --cflags --libs fdml)
./probe

if [ "${2:-}" = with-python ]; then
  PYTHONPATH="$(ls -d "$prefix"/lib/python3*/dist-packages)" /usr/bin/python3 -c \
    "import fdml, os; assert fdml.__file__.startswith(os.environ['PYTHONPATH']), fdml.__file__; print('python:', fdml.__file__)"
fi
echo "installed prefix: OK"
