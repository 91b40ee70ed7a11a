# pipeline/: pure per-frame compute. Eigen only: no I/O, no threads, no hardware headers.
add_library(facebox_pipeline STATIC
  types.cpp
  layout.cpp
  chroma_key.cpp
  chroma_key_sse41.cpp
  chroma_key_avx2.cpp
  chroma_key_neon.cpp
  tracker.cpp
  smoothing.cpp
  nnls.cpp
  solver.cpp
  calibration.cpp
  pipeline.cpp
  slip.cpp
  eye_runs.cpp
  eyes.cpp
  eye_solver.cpp
  timecode.cpp
)
target_include_directories(facebox_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_pipeline PUBLIC Eigen3::Eigen)

# Vectorised chroma kernels: each file carries its own instruction-set flags (never the whole
# build: the binary must still start on a CPU without them; chroma_key.cpp picks one at run
# time). Each file compiles to nothing on the other architecture.
# -ffp-contract=off on them and on the scalar reference: in C++ mode GCC fuses a*u + b*v into
# an FMA wherever the target has one (aarch64 always, the AVX2 file through -mfma), even with
# -std=c++20, which would make the keyed weights depend on the compiler's choice. Without
# contraction every kernel computes (a*u + b*v) + c as written and their weights agree.
set_source_files_properties(chroma_key.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set_source_files_properties(chroma_key_sse41.cpp PROPERTIES
    COMPILE_OPTIONS "-msse4.1;-ffp-contract=off")
  set_source_files_properties(chroma_key_avx2.cpp PROPERTIES
    COMPILE_OPTIONS "-mavx2;-mfma;-ffp-contract=off")
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set_source_files_properties(chroma_key_neon.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
endif()
