# hal/: devices and frame sources. Each backend behind a small interface.

# MJPEG frames from UVC cameras are decoded with libjpeg-turbo (TurboJPEG API). GLOBAL: the
# camera tests compress their test JPEGs with it too.
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET GLOBAL libturbojpeg)

# The byte-format readers, alone (no device, no OpenCV): the MJPEG decoder and the raw YUYV
# file source. Part of facebox_hal; the fuzz targets (tests/fuzz) link only this.
add_library(facebox_hal_formats STATIC
  mjpeg_decoder.cpp
  yuyv_file.cpp
)
target_include_directories(facebox_hal_formats PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_hal_formats PUBLIC facebox_pipeline PRIVATE PkgConfig::TURBOJPEG)

# What needs no device and no library: the button and LED logic (debounce, state names), the
# backend-independent camera interface (state names, frame slots) and the camera source's
# parser with the V4L2 and libcamera decisions it uses. Part of facebox_hal; the config reader
# (firmware-app's facebox_config) parses camera.source with it, the HTTP API's JSON
# (facebox_router) needs the names.
add_library(facebox_hal_core STATIC
  button_logic.cpp
  camera.cpp
  camera_source.cpp
  v4l2_logic.cpp
  libcamera_logic.cpp
)
target_include_directories(facebox_hal_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_hal_core PUBLIC facebox_pipeline)

# The lens: [camera.lens]'s correction (pipeline/lens.hpp's interface, OpenCV calib3d's
# undistortPoints) and the checkerboard calibration of `facebox lens`. Alone, so that the
# allocation test links it without the rest of hal/.
add_library(facebox_hal_lens STATIC
  lens.cpp
  lens_calibration.cpp
)
target_include_directories(facebox_hal_lens PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_hal_lens PUBLIC facebox_pipeline facebox::opencv_core
  PRIVATE facebox::opencv_imgproc facebox::opencv_calib3d)

# LTC timecode in from an ALSA capture input (ltc_input.cpp): libltc decodes, libasound
# captures. Alone, so the timecode tests link it without the cameras.
pkg_check_modules(LTC REQUIRED IMPORTED_TARGET GLOBAL ltc)
pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)
add_library(facebox_hal_ltc STATIC ltc_input.cpp)
target_include_directories(facebox_hal_ltc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_hal_ltc PUBLIC facebox_pipeline Threads::Threads
  PRIVATE PkgConfig::LTC PkgConfig::ALSA)

add_library(facebox_hal STATIC
  frame_source.cpp
  opencv_source.cpp
  color_convert.cpp
  frame_jpeg.cpp
  demo_source.cpp
  buttons.cpp
  gpio_panel.cpp
  synth/session.cpp
  synth/face_model.cpp
  synth/render.cpp
  synth/eyes.cpp
  synth/rig.cpp
  synth/rig_render.cpp
  synth/rig_session.cpp
  synth/checkerboard.cpp
  camera_factory.cpp
  camera_manager.cpp
  source_camera.cpp

  v4l2_setup.cpp
  v4l2_controls.cpp
  v4l2_camera.cpp
  libcamera_stream.cpp
  libcamera_camera.cpp
  libcamera_devices.cpp
  usb_camera.cpp
  device_list.cpp
)
target_include_directories(facebox_hal PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_hal PUBLIC facebox_hal_formats facebox_hal_core facebox_hal_lens facebox_hal_ltc facebox_pipeline PRIVATE nlohmann_json::nlohmann_json facebox::opencv_core facebox::opencv_imgproc facebox::opencv_imgcodecs facebox::opencv_videoio)
# Buttons and LED: libgpiod 1.6 (Debian 12), used by gpio_panel.cpp only.
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
target_link_libraries(facebox_hal PRIVATE PkgConfig::GPIOD)
# USB cameras: hotplug, reset and listing through libusb-1.0 (usb_camera.cpp only).
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
target_link_libraries(facebox_hal PRIVATE PkgConfig::LIBUSB)
# libcamera 0.0.x (Debian 12) for the libcamera: backend, used by libcamera_*.cpp only.
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)
target_link_libraries(facebox_hal PRIVATE PkgConfig::LIBCAMERA)
# Frames scaled and encoded as JPEG (frame_jpeg.cpp: the preview, the reference video).
target_link_libraries(facebox_hal PRIVATE PkgConfig::TURBOJPEG)
