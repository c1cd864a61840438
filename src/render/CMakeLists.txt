find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
ethead_add_component(render
  SOURCES mesh_renderer.cc preview.cc
  PUBLIC_DEPS ethead::core ethead::io
  PRIVATE_DEPS OpenGL::EGL OpenGL::OpenGL ${OpenCV_LIBS})
target_include_directories(ethead_render PRIVATE ${OpenCV_INCLUDE_DIRS})
