#!/usr/bin/env bash
# scripts/rviz_screenshot under Xvfb: the PNG is not blank and shows the estimated path (cyan), the ground-truth
# path (white), the BS markers (blue) and range rays (green to red). Skipped (77) when RViz/Xvfb are not installed
# (scripts/install_deps --with-rviz, as .ci/run does).
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system
here=$(cd "$(dirname "$0")/../.." && pwd)
if ! command -v rviz >/dev/null || ! command -v xvfb-run >/dev/null || [ ! -x /usr/bin/import ]; then
  echo "SKIPPED: rviz, xvfb-run or ImageMagick missing (scripts/install_deps --with-rviz)"; exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# A 90 s flight: RViz under software GL on a loaded machine can take a minute to draw, and the demo must still be
# playing then (the first good capture ends it: 14 s when idle).
"$here/scripts/rviz_screenshot" "$tmp/shot.png" --duration 90 --wait 14
/usr/bin/python3 - "$tmp/shot.png" <<'PY'
import sys
import matplotlib.image as mpimg
import numpy as np
img = mpimg.imread(sys.argv[1])[..., :3]
if img.dtype != np.uint8:
    img = (img * 255).astype(np.int32)
else:
    img = img.astype(np.int32)
if img.shape[0] < 400 or img.shape[1] < 800:
    sys.exit("test_ros_rviz_screenshot: FAIL: the capture is %dx%d, not the 1280x800 screen with RViz" % img.shape[1::-1])
view = img[70:, 360:]  # the 3D view, right of the (collapsed) display panel
std = view.std()
def count(rgb, tol=40):
    return int((np.abs(view - np.array(rgb)).max(axis=2) < tol).sum())
cyan, white = count((0, 255, 255)), count((255, 255, 255), 20)
blue = int(((view[..., 2] - view[..., 0] > 60) & (view[..., 2] - view[..., 1] > 30)).sum())
rays = int(((view[..., 1] > 150) & (view[..., 2] < 80)).sum())  # green / yellow / red rays have little blue
print("std %.1f, cyan %d, white %d, blue %d, ray pixels %d" % (std, cyan, white, blue, rays))
ok = std > 10 and cyan > 50 and white > 50 and blue > 50 and rays > 50
sys.exit(0 if ok else 1)
PY
