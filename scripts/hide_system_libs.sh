#!/usr/bin/env bash
# Runs a command as on a machine without Debian's OpenCV, yaml-cpp, spdlog and fmt (the lent
# GPU machines): in a private mount namespace (unshare -m, root) where each of their shared
# libraries is /dev/null, bind-mounted over it. The rest of the system is untouched, and the
# mounts end with the command. Used by the GPU bundle's rehearsal (scripts/gpu_check.sh
# --hide-system-libs, tests/scripts/gpu_bundle_rehearsal.sh).
# Usage: scripts/hide_system_libs.sh COMMAND [ARGS...]
set -euo pipefail
[[ $# -gt 0 ]] || { echo "hide_system_libs: error: no command" >&2; exit 2; }
exec unshare -m bash -c '
  set -e
  for f in /usr/lib/x86_64-linux-gnu/lib{opencv_,yaml-cpp,spdlog,fmt}*.so*; do
    [[ -f $f && ! -L $f ]] && mount --bind /dev/null "$f"
  done
  exec "$@"' hide_system_libs "$@"
