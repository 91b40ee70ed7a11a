# OpenCV without the libopencv-dev metapackage (which drags in every module, ~1 GB on a Pi):
# Debian's per-module -dev packages ship headers and libraries but no OpenCVConfig.cmake, so
# we import the five modules facebox uses as targets ourselves. Uses OpenCVConfig.cmake when
# it is there.
find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs videoio calib3d)
if(OpenCV_FOUND)
  foreach(m core imgproc imgcodecs videoio calib3d)
    if(NOT TARGET facebox::opencv_${m})
      add_library(facebox::opencv_${m} INTERFACE IMPORTED)
      set_target_properties(facebox::opencv_${m} PROPERTIES INTERFACE_LINK_LIBRARIES opencv_${m})
    endif()
  endforeach()
  return()
endif()
find_path(FACEBOX_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
foreach(m core imgproc imgcodecs videoio calib3d)
  find_library(FACEBOX_OPENCV_${m} opencv_${m} REQUIRED)
  add_library(facebox::opencv_${m} UNKNOWN IMPORTED)
  set_target_properties(facebox::opencv_${m} PROPERTIES
    IMPORTED_LOCATION ${FACEBOX_OPENCV_${m}}
    INTERFACE_INCLUDE_DIRECTORIES ${FACEBOX_OPENCV_INCLUDE})
endforeach()
message(STATUS "OpenCV modules: ${FACEBOX_OPENCV_core} (+imgproc, imgcodecs, videoio, calib3d)")
