#!/bin/sh
# Lay out PREFIX as an ament prefix for this source tree, the way
# `colcon build --symlink-install` would: ament index marker, share/dob_control files as links
# to the tree, and the node executables in lib/dob_control/ (where `ros2 run` looks) as well
# as in bin/ (on PATH once the venv is active). Also writes PREFIX/setup.sh, the one line a
# user sources.
# Usage: install_ament_prefix.sh PREFIX EXE...
set -eu
prefix=$(cd "$1" && pwd); shift
src=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$prefix/share/ament_index/resource_index/packages" "$prefix/share/dob_control" "$prefix/lib/dob_control"
ln -sf "$src/resource/dob_control" "$prefix/share/ament_index/resource_index/packages/dob_control"
ln -sf "$src/package.xml" "$prefix/share/dob_control/package.xml"
ln -sfn "$src/config" "$prefix/share/dob_control/config"
for exe in "$@"; do
  bin="$prefix/bin/$exe"; lib="$prefix/lib/dob_control/$exe"
  # pip puts console scripts in bin/; a legacy `setup.py develop` honours setup.cfg and puts
  # them in lib/dob_control/. Link whichever is missing to the real file.
  if [ -f "$bin" ] && [ ! -L "$bin" ]; then
    ln -sf "$bin" "$lib"
  elif [ -f "$lib" ] && [ ! -L "$lib" ]; then
    ln -sf "$lib" "$bin"
  else
    echo "install_ament_prefix: no executable $exe in $prefix/bin or $prefix/lib/dob_control" >&2
    exit 1
  fi
done
cat > "$prefix/setup.sh" <<SH
# Source this file: activates the venv and puts it on the ament prefix path.
. "$prefix/bin/activate"
export AMENT_PREFIX_PATH="$prefix\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}"
SH
