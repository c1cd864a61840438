# libsndfile: decoding of WAV, FLAC, OGG/Vorbis and the rest.
find_path(SNDFILE_INCLUDE_DIR sndfile.h REQUIRED)
find_library(SNDFILE_LIBRARY NAMES sndfile REQUIRED)
add_library(ethead::sndfile UNKNOWN IMPORTED)
set_target_properties(ethead::sndfile PROPERTIES IMPORTED_LOCATION "${SNDFILE_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${SNDFILE_INCLUDE_DIR}")
