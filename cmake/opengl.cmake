# Offscreen OpenGL for preview rendering: EGL on Mesa's surfaceless platform
# and libOpenGL (glvnd), Debian packages libegl-dev, libegl-mesa0 and
# libopengl-dev (llvmpipe renders without a GPU or display). Optional: without
# them (or without OpenCV, which encodes the video) the render component and
# `ethead render` are not built.
option(ETHEAD_WITH_RENDER "Build the offscreen preview renderer (needs EGL, OpenGL and OpenCV)" ON)
if(ETHEAD_WITH_RENDER)
  set(OpenGL_GL_PREFERENCE GLVND)
  find_package(OpenGL QUIET COMPONENTS OpenGL EGL)
  if(NOT (OpenGL_OpenGL_FOUND AND OpenGL_EGL_FOUND))
    message(STATUS "ethead: EGL/OpenGL not found, preview rendering disabled")
    set(ETHEAD_WITH_RENDER OFF)
  elseif(NOT ETHEAD_WITH_OPENCV)
    message(STATUS "ethead: OpenCV disabled, preview rendering disabled")
    set(ETHEAD_WITH_RENDER OFF)
  endif()
endif()
message(STATUS "ethead: preview renderer ${ETHEAD_WITH_RENDER}")
