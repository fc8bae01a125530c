#!/usr/bin/env bash
# Set up skinwrinkles in ./.venv. `bash tools/setup.sh` for the library and the
# command line, `bash tools/setup.sh test` adds the test tools.
# Offscreen rendering needs Mesa's EGL and llvmpipe (Debian: libegl1,
# libgl1-mesa-dri); the tests also use Xvfb, xwd and ImageMagick (xvfb, x11-apps,
# imagemagick). They are installed here if missing (needs root and apt).
set -euo pipefail
cd "$(dirname "$0")/.."
pkgs=(libegl1 libgl1-mesa-dri)
# the tests open the viewer as a real window on a virtual X screen and take a screenshot
[ "${1:-}" = "test" ] && pkgs+=(xvfb x11-apps imagemagick)
need=()
for pkg in "${pkgs[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing Debian packages: ${need[*]}" >&2
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}"
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
extra=""
[ "${1:-}" = "test" ] && extra="[test]"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".${extra}"
# Blender as a module for tests/test_blender.py (Python 3.11 only; ~370 MB). bpy pins numpy<2
# but imports, reads glTF/OBJ and renders with numpy 2, so it goes in without its pins.
if [ "${1:-}" = "test" ]; then
  .venv/bin/python -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' &&
    .venv/bin/python -m pip install -q --disable-pip-version-check --no-deps "bpy>=4.2" "zstandard>=0.22" ||
    echo "bpy not installed (needs Python 3.11): tests/test_blender.py will be skipped" >&2
fi
# the Khronos glTF validator for tests/test_gltf_validator.py (npm; skipped without node)
if [ "${1:-}" = "test" ]; then
  if command -v npm >/dev/null 2>&1; then
    npm install -s --no-save --no-package-lock --prefix .venv/node gltf-validator
  else
    echo "npm not found: tests/test_gltf_validator.py will be skipped" >&2
  fi
fi
