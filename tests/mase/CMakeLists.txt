add_test(NAME mase.masks_cli
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/masks_cli_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR}/configs/mase.json)
ethead_add_test(mase_modules_test SOURCES modules_test.cc DEPS ethead::mase)
ethead_add_test(mase_self_distillation_test SOURCES self_distillation_test.cc DEPS ethead::mase)
ethead_add_test(mase_speech_encoder_test SOURCES speech_encoder_test.cc DEPS ethead::mase)
# The speech encoder links alone: libethead_mase needs none of the trainer, the
# generators, the talking-head model, the data sets (data, synth, av, tracking) or the inference pipeline.
# At configure time over the declared dependencies (any build), and on the
# built library's ldd (shared builds).
function(_ethead_mase_deps target seen_var)
  set(seen ${${seen_var}})
  foreach(prop LINK_LIBRARIES INTERFACE_LINK_LIBRARIES)
    get_target_property(libs ${target} ${prop})
    if(NOT libs)
      continue()
    endif()
    foreach(lib IN LISTS libs)
      if(TARGET ${lib})
        get_target_property(real ${lib} ALIASED_TARGET)
        if(real)
          set(lib ${real})
        endif()
        if(NOT lib IN_LIST seen)
          list(APPEND seen ${lib})
          _ethead_mase_deps(${lib} seen)
        endif()
      endif()
    endforeach()
  endforeach()
  set(${seen_var} ${seen} PARENT_SCOPE)
endfunction()
set(_mase_seen "")
_ethead_mase_deps(ethead_mase _mase_seen)
foreach(forbidden ethead_train ethead_diffusion ethead_model ethead_pipeline ethead_data
                  ethead_synth ethead_av ethead_tracking)
  if(forbidden IN_LIST _mase_seen)
    message(FATAL_ERROR "ethead_mase depends on ${forbidden}; the speech encoder must link alone")
  endif()
endforeach()
if(BUILD_SHARED_LIBS)
  add_test(NAME mase.links_alone
           COMMAND sh -c "ldd $<TARGET_FILE:ethead_mase> | grep -q libethead_nn && ! ldd $<TARGET_FILE:ethead_mase> | grep -E 'libethead_(train|diffusion|model|pipeline|data|synth|av|tracking|backbones|flame)'")
endif()
