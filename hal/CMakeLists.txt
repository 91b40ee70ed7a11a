# hal/: devices and frame sources. Each backend behind a small interface.
add_library(facebox_hal STATIC
  frame_source.cpp
  yuyv_file.cpp
  opencv_source.cpp
  color_convert.cpp
  demo_source.cpp
  button_logic.cpp
  buttons.cpp
  gpio_panel.cpp
  synth/session.cpp
  synth/face_model.cpp
  synth/render.cpp
)
target_include_directories(facebox_hal PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_hal PUBLIC facebox_pipeline PRIVATE facebox::opencv_core facebox::opencv_imgproc facebox::opencv_imgcodecs facebox::opencv_videoio)
# Buttons and LED: libgpiod 1.6 (Debian 12), used by gpio_panel.cpp only.
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
target_link_libraries(facebox_hal PRIVATE PkgConfig::GPIOD)
