# NCCL for the c10d process group of distributed training on GPUs
# (src/train/distributed.cc). Only in CUDA builds: nccl.h comes from the NCCL
# package of the PyTorch install (pip's nvidia-nccl-*) or the system, and the
# check compiles c10d's ProcessGroupNCCL.hpp once, so a LibTorch whose headers
# do not fit leaves NCCL off with a message instead of breaking the build.
#   -DETHEAD_WITH_NCCL=OFF   never look
option(ETHEAD_WITH_NCCL "NCCL process group for distributed training (CUDA builds)" ON)
set(ETHEAD_NCCL_FOUND OFF)
if(ETHEAD_WITH_CUDA AND ETHEAD_WITH_NCCL)
  # pip's wheels: <site-packages>/nvidia/**/include/nccl.h
  execute_process(
    COMMAND "${ETHEAD_PYTHON}" -c
      "import glob,os,site\nfor d in site.getsitepackages():\n  for h in sorted(glob.glob(os.path.join(d,'nvidia','**','nccl.h'),recursive=True)): print(os.path.dirname(h))"
    OUTPUT_VARIABLE _ethead_nccl_hints OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  string(REPLACE "\n" ";" _ethead_nccl_hints "${_ethead_nccl_hints}")
  find_path(ETHEAD_NCCL_INCLUDE_DIR nccl.h HINTS ${_ethead_nccl_hints} PATHS /usr/include
            /usr/local/cuda/include)
  set(_ethead_nccl_libdirs "")
  foreach(d IN LISTS _ethead_nccl_hints)
    list(APPEND _ethead_nccl_libdirs "${d}/../lib")
  endforeach()
  find_library(ETHEAD_NCCL_LIBRARY NAMES nccl libnccl.so.2 HINTS ${_ethead_nccl_libdirs})
  if(ETHEAD_NCCL_INCLUDE_DIR AND ETHEAD_NCCL_LIBRARY)
    include(CheckCXXSourceCompiles)
    # c10d's CUDA headers include cuda.h: the toolkit's folder (TorchConfig
    # found CUDAToolkit) comes too.
    set(CMAKE_REQUIRED_INCLUDES ${TORCH_INCLUDE_DIRS} ${CUDAToolkit_INCLUDE_DIRS}
        ${ETHEAD_NCCL_INCLUDE_DIR})
    set(CMAKE_REQUIRED_DEFINITIONS -DUSE_C10D_NCCL ${_ethead_torch_flags})
    set(CMAKE_REQUIRED_FLAGS "-std=c++17")
    set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)  # compile only
    check_cxx_source_compiles(
      "#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
       int main() { return sizeof(c10d::ProcessGroupNCCL) > 0 ? 0 : 1; }"
      ETHEAD_NCCL_HEADERS_COMPILE)
    unset(CMAKE_TRY_COMPILE_TARGET_TYPE)
    unset(CMAKE_REQUIRED_INCLUDES)
    unset(CMAKE_REQUIRED_DEFINITIONS)
    unset(CMAKE_REQUIRED_FLAGS)
    if(ETHEAD_NCCL_HEADERS_COMPILE)
      set(ETHEAD_NCCL_FOUND ON)
    endif()
  endif()
  message(STATUS "ethead: NCCL ${ETHEAD_NCCL_FOUND} (nccl.h: ${ETHEAD_NCCL_INCLUDE_DIR}, "
                 "library: ${ETHEAD_NCCL_LIBRARY})")
endif()
