# libzip: .npz archives (stored and deflated members).
find_path(LIBZIP_INCLUDE_DIR zip.h REQUIRED)
find_library(LIBZIP_LIBRARY NAMES zip REQUIRED)
add_library(ethead::zip UNKNOWN IMPORTED)
set_target_properties(ethead::zip PROPERTIES IMPORTED_LOCATION "${LIBZIP_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${LIBZIP_INCLUDE_DIR}")
