add_executable(ethead ethead.cc info.cc features.cc embed.cc flame_synth.cc export.cc eval.cc prep.cc
                      synth.cc train.cc pretrain.cc train_latent.cc export_encoder.cc
                      infer.cc stream.cc bench.cc masks.cc prep_av.cc import.cc split.cc view.cc ablate.cc)
target_link_libraries(ethead PRIVATE ethead::core ethead::io ethead::audio ethead::backbones ethead::model
                                     ethead::flame ethead::metrics ethead::data ethead::av ethead::tracking
                                     ethead::train ethead::pipeline ethead::mase)
if(TARGET ethead_synth)
  target_link_libraries(ethead PRIVATE ethead::synth)
endif()
if(TARGET ethead_render)
  target_sources(ethead PRIVATE render.cc)
  target_link_libraries(ethead PRIVATE ethead::render)
  target_compile_definitions(ethead PRIVATE ETHEAD_WITH_RENDER=1)
endif()
if(TARGET ethead_video)
  # Only the file that needs it, so the other commands' objects stay as they are.
  set_source_files_properties(prep_av.cc PROPERTIES COMPILE_DEFINITIONS ETHEAD_WITH_VIDEO=1)
endif()
# The JavaScript of `ethead view` pages (docs/viewer.md): three.js from the npm
# registry, pinned in tools/web/package-lock.json and installed there by
# scripts/setup.sh (`npm ci`), copied with the page template into
# <build>/share/ethead/web and installed to <prefix>/share/ethead/web.
set(ETHEAD_WEB_NODE_MODULES ${CMAKE_CURRENT_SOURCE_DIR}/web/node_modules)
set(ETHEAD_WEB_BUILD_DIR ${PROJECT_BINARY_DIR}/share/ethead/web)
set(ETHEAD_WEB_FILES
    three/build/three.core.js three/build/three.module.js three/examples/jsm/loaders/GLTFLoader.js
    three/examples/jsm/utils/BufferGeometryUtils.js three/examples/jsm/utils/SkeletonUtils.js)
configure_file(web/viewer.html ${ETHEAD_WEB_BUILD_DIR}/viewer.html COPYONLY)
if(EXISTS ${ETHEAD_WEB_NODE_MODULES}/three/package.json)
  foreach(f ${ETHEAD_WEB_FILES})
    get_filename_component(name ${f} NAME)
    configure_file(${ETHEAD_WEB_NODE_MODULES}/${f} ${ETHEAD_WEB_BUILD_DIR}/${name} COPYONLY)
  endforeach()
  install(DIRECTORY ${ETHEAD_WEB_BUILD_DIR}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/ethead/web)
else()
  message(STATUS "three.js not installed in tools/web (run scripts/setup.sh): `ethead view` "
                 "will say so")
endif()
set_source_files_properties(view.cc PROPERTIES COMPILE_DEFINITIONS
                            ETHEAD_WEB_BUILD_DIR="${ETHEAD_WEB_BUILD_DIR}")
target_compile_options(ethead PRIVATE -Wall -Wextra)
install(TARGETS ethead RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
