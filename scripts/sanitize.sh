#!/usr/bin/env bash
# Builds siftcloud with AddressSanitizer, LeakSanitizer and
# UndefinedBehaviorSanitizer (clang; the SCM_SANITIZE / SCM_FUZZ CMake
# options) into build-sanitize/ and runs the unit tests there. Any sanitizer
# report fails the test it happens in.
#   scripts/sanitize.sh            every unit test (the slow end-to-end tests
#                                  are not part of a sanitizer build)
#   scripts/sanitize.sh --quick    the subset CI runs: common/, the
#                                  builder's file readers and small units,
#                                  the detector's units, the fuzz regressions
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
if [ "${1:-}" = "--quick" ]; then quick=1; shift; fi
source scripts/sanitize_config.sh
san_configure
QUICK_TESTS=(
  scm_common_camera_test scm_common_rigid3_test scm_common_text_tree_test
  scm_common_image_io_test scm_common_file_util_test scm_common_model_test
  scm_common_ground_truth_test
  scm_builder_colmap_model_test scm_builder_colmap_runner_test
  scm_builder_tracks_test scm_builder_object_frame_test
  scm_builder_image_set_test scm_builder_exif_test
  scm_detector_frame_source_test scm_detector_gating_test
  scm_detector_descriptor_index_test scm_detector_pose_test
  scm_detector_pose_refine_test scm_detector_guided_matching_test
  scm_detector_smoothing_test scm_detector_sinks_test
  scm_fuzz_regression_test
)
start=$(date +%s)
if [ "$quick" = 1 ]; then
  cmake --build "$SAN_BUILD_DIR" -j "$(nproc)" --target "${QUICK_TESTS[@]}"
else
  cmake --build "$SAN_BUILD_DIR" -j "$(nproc)"
fi
echo "sanitize: built in $(( $(date +%s) - start )) s" >&2
cd "$SAN_BUILD_DIR"
if [ "$quick" = 1 ]; then
  regex="^($(IFS='|'; echo "${QUICK_TESTS[*]}"))\$"
  ctest --output-on-failure -j "$(nproc)" -R "$regex" "$@"
else
  ctest --output-on-failure -j "$(nproc)" "$@"
fi
