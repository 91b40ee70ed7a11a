# bench/: Google Benchmark micro-benchmarks of the pipeline's stages (docs/PERFORMANCE.md).
# `facebox bench` (firmware-app/cli/cmd_bench.cpp) times the real pipeline on recorded frames;
# facebox_microbench times each kernel and stage on its own, on synthetic scenes.
add_executable(facebox_microbench
  scene.cpp
  bench_chroma.cpp
  bench_tracker.cpp
  bench_solver.cpp
  bench_smoothing.cpp
  bench_pipeline.cpp
  bench_eyes.cpp
)
target_link_libraries(facebox_microbench PRIVATE facebox_app benchmark::benchmark
  benchmark::benchmark_main)
# Nothing here calls OpenCV, and with --as-needed the binary does not load it: OpenCV's
# dependencies (libhwy's start-up code) use instructions valgrind cannot run, and
# callgrind's instruction counts are one of the figures docs/PERFORMANCE.md reports.
target_link_options(facebox_microbench PRIVATE "LINKER:--as-needed")

# The reference video's per-frame costs (copy, scale, JPEG, the .mov): a binary of its own,
# since it loads OpenCV (through hal/frame_jpeg) and the one above must not.
add_executable(facebox_videobench bench_video.cpp)
target_link_libraries(facebox_videobench PRIVATE facebox_app facebox::opencv_core
  facebox::opencv_imgproc benchmark::benchmark benchmark::benchmark_main)

# Smoke test: every family of benchmarks runs (one case each, minimal time); asserts no speed.
add_test(NAME microbench_smoke
  COMMAND facebox_microbench --benchmark_min_time=0.001
          "--benchmark_filter=^(Moments/.*/16x16|KeyWindow/scalar/96x96|Track/40markers/1280x720/.*|TrackOneLost/.*|Nnls/14/warm|Solve/18bs_2regions|Smooth/.*|Pipeline/.*|Eyes/.*/cached/manual_time)$")
set_tests_properties(microbench_smoke PROPERTIES LABELS "bench" TIMEOUT 120)
add_test(NAME videobench_smoke COMMAND facebox_videobench --benchmark_min_time=0.001)
set_tests_properties(videobench_smoke PROPERTIES LABELS "bench" TIMEOUT 120)
