ethead_add_test(video_test SOURCES video_test.cc DEPS ethead::video ethead::audio)
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio)
target_link_libraries(video_test PRIVATE ${OpenCV_LIBS})
target_include_directories(video_test PRIVATE ${OpenCV_INCLUDE_DIRS})
