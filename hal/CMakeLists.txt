# hal/: devices and frame sources. Each backend behind a small interface.
add_library(facebox_hal STATIC
  camera_source.cpp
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
  camera.cpp
  camera_factory.cpp
  camera_manager.cpp
  source_camera.cpp

  mjpeg_decoder.cpp
  v4l2_logic.cpp
  v4l2_setup.cpp
  v4l2_controls.cpp
  v4l2_camera.cpp
  libcamera_logic.cpp
  libcamera_stream.cpp
  libcamera_camera.cpp
  libcamera_devices.cpp
  usb_camera.cpp
  device_list.cpp
)
target_include_directories(facebox_hal PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_hal PUBLIC facebox_pipeline PRIVATE facebox::opencv_core facebox::opencv_imgproc facebox::opencv_imgcodecs facebox::opencv_videoio)
# Buttons and LED: libgpiod 1.6 (Debian 12), used by gpio_panel.cpp only.
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
target_link_libraries(facebox_hal PRIVATE PkgConfig::GPIOD)
# MJPEG frames from UVC cameras are decoded with libjpeg-turbo (TurboJPEG API). GLOBAL: the
# camera tests compress their test JPEGs with it too.
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET GLOBAL libturbojpeg)
target_link_libraries(facebox_hal PRIVATE PkgConfig::TURBOJPEG)
# USB cameras: hotplug, reset and listing through libusb-1.0 (usb_camera.cpp only).
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
target_link_libraries(facebox_hal PRIVATE PkgConfig::LIBUSB)
# libcamera 0.0.x (Debian 12) for the libcamera: backend, used by libcamera_*.cpp only.
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)
target_link_libraries(facebox_hal PRIVATE PkgConfig::LIBCAMERA)
