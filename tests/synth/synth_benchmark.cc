// Rendering speed of the synthetic renderer at 640x480 (Google Benchmark).
// Run by scripts/bench_synth.sh.
#include <chrono>

#include <benchmark/benchmark.h>

#include "tests/synth/scene.h"

namespace scm::synth {
namespace {

// Whole layouts of 36 images, setup (textures, meshes) included; the
// per_image_ms counter is what one 640x480 image costs on average.
void BM_Turntable36(benchmark::State& state) {
  TurntableOptions options;
  options.num_views = 36;
  double total_ms = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    std::vector<cv::Mat> images;
    benchmark::DoNotOptimize(RenderTurntable(options, &images));
    total_ms += std::chrono::duration<double, std::milli>(
                    std::chrono::steady_clock::now() - start)
                    .count();
  }
  state.counters["ms_per_image"] = total_ms / (36.0 * state.iterations());
}
BENCHMARK(BM_Turntable36)->Unit(benchmark::kMillisecond);

void BM_TestFrames36(benchmark::State& state) {
  TestFramesOptions options;
  options.num_frames = 30;
  options.num_negatives = 6;
  options.occlusions = {0.0, 0.2, 0.4, 0.6};
  double total_ms = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    std::vector<cv::Mat> images;
    benchmark::DoNotOptimize(RenderTestFrames(options, &images));
    total_ms += std::chrono::duration<double, std::milli>(
                    std::chrono::steady_clock::now() - start)
                    .count();
  }
  state.counters["ms_per_image"] = total_ms / (36.0 * state.iterations());
}
BENCHMARK(BM_TestFrames36)->Unit(benchmark::kMillisecond);

void BM_ClutterTexture(benchmark::State& state) {
  uint32_t seed = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        MakeTexture(TextureStyle::kClutter, 640, 480, ++seed));
  }
}
BENCHMARK(BM_ClutterTexture)->Unit(benchmark::kMillisecond);

void BM_MakeBox(benchmark::State& state) {
  uint32_t seed = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(MakeBox({100, 100, 100}, ++seed));
  }
}
BENCHMARK(BM_MakeBox)->Unit(benchmark::kMillisecond);

void BM_RasterizeBox(benchmark::State& state) {
  const TexturedMesh box = MakeBox({120, 90, 160}, 1);
  const CameraIntrinsics camera = CameraIntrinsics::Pinhole(640, 480, 600);
  const Rigid3d pose = LookAt({300, -300, 300}, {0, 0, 80}, {0, 0, 1});
  FrameBuffer buffer(640, 480);
  for (auto _ : state) {
    buffer.Clear(cv::Vec3f(0, 0, 0));
    RenderMesh(box, pose, camera, Lighting(), 1, &buffer);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_RasterizeBox)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace scm::synth

BENCHMARK_MAIN();
