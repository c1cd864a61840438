# Reading talking-head video (OpenCV: videoio to decode, imgproc to crop and
# resize, objdetect for the face detector), with the clip's audio through the
# audio component.
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio objdetect)
ethead_add_component(video
  SOURCES face_video.cc clip_audio.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::audio
  PRIVATE_DEPS ${OpenCV_LIBS})
target_include_directories(ethead_video PRIVATE ${OpenCV_INCLUDE_DIRS})
