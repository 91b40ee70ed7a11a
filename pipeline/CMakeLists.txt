# pipeline/: pure per-frame compute. Eigen only: no I/O, no threads, no hardware headers.
add_library(facebox_pipeline STATIC
  types.cpp
  layout.cpp
  chroma_key.cpp
  tracker.cpp
  smoothing.cpp
  nnls.cpp
  solver.cpp
  calibration.cpp
  pipeline.cpp
)
target_include_directories(facebox_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_pipeline PUBLIC Eigen3::Eigen)
