# libsoxr: high-quality resampling.
find_path(SOXR_INCLUDE_DIR soxr.h REQUIRED)
find_library(SOXR_LIBRARY NAMES soxr REQUIRED)
add_library(ethead::soxr UNKNOWN IMPORTED)
set_target_properties(ethead::soxr PROPERTIES IMPORTED_LOCATION "${SOXR_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${SOXR_INCLUDE_DIR}")
