# LibTorch: Debian's 1.13 (CPU) or the 2.x inside a PyTorch install, found with
#   -DCMAKE_PREFIX_PATH=$(python3 -c 'import torch; print(torch.utils.cmake_prefix_path)')
find_package(Torch REQUIRED)
# TorchConfig exports TORCH_CXX_FLAGS (the C++ ABI flag); pass it on as a definition.
separate_arguments(_ethead_torch_flags UNIX_COMMAND "${TORCH_CXX_FLAGS}")
add_library(ethead_torch INTERFACE)
# PyTorch's pip wheels export their own, partial copy of std::filesystem from
# libtorch.so; a program whose DT_NEEDED lists libtorch before libstdc++ binds
# to it and crashes in std::filesystem::remove_all. Naming libstdc++ first
# makes the dynamic linker resolve those symbols to the real library.
target_link_libraries(ethead_torch INTERFACE stdc++ ${TORCH_LIBRARIES})
target_compile_options(ethead_torch INTERFACE ${_ethead_torch_flags})
set(ETHEAD_WITH_CUDA OFF)
if(TORCH_CUDA_LIBRARIES OR TARGET torch_cuda)
  set(ETHEAD_WITH_CUDA ON)
  target_compile_definitions(ethead_torch INTERFACE ETHEAD_WITH_CUDA=1)
endif()
message(STATUS "ethead: LibTorch ${Torch_VERSION}, CUDA ${ETHEAD_WITH_CUDA}")
