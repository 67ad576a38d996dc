# Sourced by scripts/fuzz.sh and scripts/sanitize.sh: clang, the sanitizer runtime and the
# options that make LibTorch (not instrumented) usable under ASan / UBSan.
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
for p in clang-14 libclang-rt-14-dev; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    $SUDO apt-get update -q || echo "sanitizer_env: apt-get update failed, trying the cached lists"
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "$p"
  fi
done
# Leaks: LibTorch's static registries are never freed. alloc_dealloc_mismatch: LibTorch
# frees some new[] buffers with free (seen in c10 only). UBSan: LibTorch headers are
# built without -fsanitize, suppressed by file in tests/fuzz/ubsan.supp.
export ASAN_OPTIONS="detect_leaks=0:alloc_dealloc_mismatch=0:abort_on_error=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$PWD/tests/fuzz/ubsan.supp:${UBSAN_OPTIONS:-}"

# srpose_sanitized_tree DIR: configures DIR with clang, ASan + UBSan, -O1 and libFuzzer
# coverage, so one tree serves both the fuzz binaries and the sanitized unit tests.
srpose_sanitized_tree() {
  local dir=$1
  mkdir -p "$dir"
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
    -DSRPOSE_SANITIZE=address,undefined -DSRPOSE_FUZZ=ON -DSRPOSE_WERROR=OFF > "$dir/cmake.log" 2>&1 ||
    { cat "$dir/cmake.log"; return 1; }
}
