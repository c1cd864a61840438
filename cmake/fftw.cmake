# FFTW, single precision (libfftw3f).
find_path(FFTW_INCLUDE_DIR fftw3.h REQUIRED)
find_library(FFTWF_LIBRARY NAMES fftw3f REQUIRED)
add_library(ethead::fftw3f UNKNOWN IMPORTED)
set_target_properties(ethead::fftw3f PROPERTIES IMPORTED_LOCATION "${FFTWF_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${FFTW_INCLUDE_DIR}")
