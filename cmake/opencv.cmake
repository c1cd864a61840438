# OpenCV (video encoding of previews) is optional.
if(ETHEAD_WITH_OPENCV)
  find_package(OpenCV QUIET COMPONENTS core imgproc videoio)
  if(NOT OpenCV_FOUND)
    message(STATUS "ethead: OpenCV not found, preview videos disabled")
    set(ETHEAD_WITH_OPENCV OFF)
  endif()
endif()
message(STATUS "ethead: OpenCV ${ETHEAD_WITH_OPENCV}")
