# Sourced by the tests on the UTIL UWB flights (not a test itself): sets util_dir to the folder of the UTIL data, or
# to "" when it is absent. The data is not part of the repository (no licence): TIL_UTIL_UWB_DIR names it, else it
# is looked for as ../shared/data/util_uwb beside the source tree, then beside the main checkout of a git worktree.
util_dir=""
for c in "${TIL_UTIL_UWB_DIR:-}" "$root/../shared/data/util_uwb" \
         "$(cd "$root" && git rev-parse --path-format=absolute --git-common-dir 2>/dev/null)/../../shared/data/util_uwb"; do
  if [ -n "$c" ] && [ -f "$c/flight_twr_obs1/twr.csv" ]; then util_dir=$(cd "$c" && pwd); break; fi
done
