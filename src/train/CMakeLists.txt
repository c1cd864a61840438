ethead_add_component(train
  SOURCES ablate.cc autocast.cc distributed.cc export_encoder.cc loop.cc optimizer.cc pretrain.cc
          provenance.cc run_folder.cc
          trainer.cc latent_train.cc
  PUBLIC_DEPS ethead::model ethead::data ethead::av ethead::diffusion ethead::metrics ethead::flame
              ethead::mase ethead::latent)
if(ETHEAD_NCCL_FOUND)  # cmake/nccl.cmake
  target_include_directories(ethead_train PRIVATE ${ETHEAD_NCCL_INCLUDE_DIR})
  target_compile_definitions(ethead_train PRIVATE ETHEAD_WITH_NCCL=1 USE_C10D_NCCL)
  target_link_libraries(ethead_train PRIVATE ${ETHEAD_NCCL_LIBRARY})
endif()
