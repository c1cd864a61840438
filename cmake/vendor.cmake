# Libraries unpacked from Debian packages (scripts/vendor_gpu_deps.sh) live under
# ${ETHEAD_VENDOR_DIR}/usr; put that prefix in front of every search.
if(ETHEAD_VENDOR_DIR)
  get_filename_component(_ethead_vendor "${ETHEAD_VENDOR_DIR}" ABSOLUTE)
  if(NOT EXISTS "${_ethead_vendor}/usr")
    message(FATAL_ERROR "ETHEAD_VENDOR_DIR=${ETHEAD_VENDOR_DIR} has no usr/ folder: "
                        "run scripts/vendor_gpu_deps.sh first")
  endif()
  list(PREPEND CMAKE_PREFIX_PATH "${_ethead_vendor}/usr")
  list(PREPEND CMAKE_LIBRARY_PATH "${_ethead_vendor}/usr/lib/x86_64-linux-gnu")
  list(PREPEND CMAKE_INCLUDE_PATH "${_ethead_vendor}/usr/include")
  # Vendored shared libraries (and their own dependencies) are found at run time
  # through the build tree's RPATH.
  list(APPEND CMAKE_BUILD_RPATH "${_ethead_vendor}/usr/lib/x86_64-linux-gnu")
  list(APPEND CMAKE_INSTALL_RPATH "${_ethead_vendor}/usr/lib/x86_64-linux-gnu")
  # PyTorch 2.x ships its own {fmt} (v10+) in torch/include, which comes first
  # among the -isystem folders; spdlog was built against Debian's fmt 9, so the
  # vendored headers must win: a plain -I is searched before every -isystem.
  include_directories(BEFORE "${_ethead_vendor}/usr/include")
  message(STATUS "ethead: vendored dependencies from ${_ethead_vendor}")
endif()
if(ETHEAD_VENDOR_DIR)
  # DT_RPATH (not RUNPATH) also applies to the vendored libraries' own
  # dependencies (libzip -> libgnutls, libsndfile -> libFLAC, ...).
  add_link_options(-Wl,--disable-new-dtags)
endif()
