# Sourced by scripts/sanitize.sh and scripts/fuzz.sh: configures the
# sanitizer build (clang, AddressSanitizer + UndefinedBehaviorSanitizer,
# libFuzzer coverage) into $SAN_BUILD_DIR, shared by both scripts.
SAN_BUILD_DIR="${SCM_SANITIZE_BUILD_DIR:-build-sanitize}"
san_configure() {
  SCM_SKIP_BUILD=1 scripts/setup.sh
  local log="$SAN_BUILD_DIR.configure.log"
  mkdir -p "$SAN_BUILD_DIR"
  if ! CC=clang CXX=clang++ cmake -S . -B "$SAN_BUILD_DIR" \
      -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" \
      -DSCM_FUZZ=ON > "$log" 2>&1; then
    cat "$log" >&2
    echo "sanitizer build: cmake configure failed (log above)" >&2
    return 1
  fi
  rm -f "$log"
}
# Sanitizer reports end the process with a non-zero status; leak checking
# is on (LeakSanitizer comes with AddressSanitizer).
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=0:detect_leaks=1:strict_string_checks=1:check_initialization_order=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/scripts/lsan.supp}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
