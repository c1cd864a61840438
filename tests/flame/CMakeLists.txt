ethead_add_test(flame_rotations_test SOURCES rotations_test.cc DEPS ethead::flame)
ethead_add_test(flame_model_test SOURCES flame_model_test.cc DEPS ethead::flame)
ethead_add_test(flame_export_test SOURCES export_test.cc DEPS ethead::flame)
add_dependencies(flame_export_test ethead)
target_compile_definitions(flame_export_test PRIVATE ETHEAD_CLI="$<TARGET_FILE:ethead>")
add_test(NAME flame_convert_test
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/convert_flame_test.py
                 ${PROJECT_SOURCE_DIR}/scripts/convert_flame.py $<TARGET_FILE:ethead>)
ethead_add_test(flame_gltf_test SOURCES gltf_test.cc DEPS ethead::flame)
add_dependencies(flame_gltf_test ethead)
target_compile_definitions(flame_gltf_test PRIVATE ETHEAD_CLI="$<TARGET_FILE:ethead>")
# The exported animation in Blender (Debian's blender, headless): .glb, .gltf and OBJ + PC2
# evaluated at every frame against `ethead export --format npy`.
add_test(NAME flame.blender
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/blender_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR})
set_tests_properties(flame.blender PROPERTIES PASS_REGULAR_EXPRESSION "blender_test: ok"
                     SKIP_REGULAR_EXPRESSION "blender_test: skipped"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
