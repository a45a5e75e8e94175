#!/usr/bin/env bash
# What is installed stands alone: install into a fresh prefix, move the prefix elsewhere, and use
# it from a folder outside both trees: the tool finds its bundled maps under the prefix (and says
# so), `fdml demo` keeps the truth, pkg-config compiles and links the README's C++ block, and
# Python imports the module from the prefix and runs the README's Python block.
# Both blocks run as written, from the source tree's root.
# Usage: check_install.sh SOURCE_DIR BUILD_DIR [with-python]
set -euo pipefail
source_dir="$1" build="$2"
# The first ```LANG block of the README after "## Using the library".
readme_block() {
  awk -v lang="$1" '/^## Using the library/ { on = 1 } on && $0 == "```" lang { grab = 1; next }
                    grab && /^```/ { exit } grab { print }' "$source_dir/README.md"
}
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
if test -x "$build/bin/fdml_node"; then  # built with ROS 1: where roslaunch looks for it
  test -x "$prefix/lib/fdml/fdml_node" || { echo "FAIL: fdml_node is not installed in lib/fdml"; exit 1; }
  grep -q "<name>fdml</name>" "$prefix/share/fdml/package.xml" || { echo "FAIL: no package.xml for rospack"; exit 1; }
  test -f "$prefix/share/fdml/launch/fdml.launch" || { echo "FAIL: the launch file is not installed"; exit 1; }
fi

if command -v help2man >/dev/null; then
  grep -q "localize" "$prefix/share/man/man1/fdml.1" || { echo "FAIL: no man page"; exit 1; }
  man -l "$prefix/share/man/man1/fdml.1" 2>/dev/null | grep -q "fdml" || { echo "FAIL: man cannot read the page"; exit 1; }
fi
"$prefix/bin/fdml" demo > demo.txt
grep -q "truth's voxel in the certified cloud: yes" demo.txt || { cat demo.txt; echo "FAIL: demo"; exit 1; }
"$prefix/bin/fdml" localize --map depot --measurements <("$prefix/bin/fdml" simulate --map depot --seed 2) --json > depot.json
grep -q '"status"' depot.json || { echo "FAIL: a bundled ROS map by name"; exit 1; }

export PKG_CONFIG_PATH="$prefix/lib/pkgconfig"
readme_block cpp > readme.cpp
test -s readme.cpp || { echo "FAIL: no C++ block in the README"; exit 1; }
# shellcheck disable=SC2046
g++ readme.cpp -o readme_cpp $(pkg-config --cflags --libs fdml)
(cd "$source_dir" && "$work/elsewhere/readme_cpp")

if [ "${3:-}" = with-python ]; then
  readme_block python > readme.py
  test -s readme.py || { echo "FAIL: no Python block in the README"; exit 1; }
  (cd "$source_dir" && PYTHONPATH="$(ls -d "$prefix"/lib/python3*/dist-packages)" /usr/bin/python3 "$work/elsewhere/readme.py")
  PYTHONPATH="$(ls -d "$prefix"/lib/python3*/dist-packages)" /usr/bin/python3 -c \
    "import fdml, os; assert fdml.__file__.startswith(os.environ['PYTHONPATH']), fdml.__file__; print('python:', fdml.__file__)"
fi
echo "installed prefix: OK"
