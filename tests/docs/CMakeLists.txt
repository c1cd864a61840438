# docs/design.md's dependency table against CMake's graph of the components:
# scripts/dependency_table.py --check configures the project twice into
# temporary folders (a few seconds) with this build's cmake, generator and
# package locations. On a configure with other features than the table records
# (no OpenCV, the CUDA build) the test is skipped.
add_test(NAME docs.dependency_table
         COMMAND ${ETHEAD_PYTHON} ${PROJECT_SOURCE_DIR}/scripts/dependency_table.py
                 --check ${PROJECT_SOURCE_DIR}/docs/design.md
                 --cmake ${CMAKE_COMMAND} --generator ${CMAKE_GENERATOR}
                 "-DCMAKE_PREFIX_PATH=${CMAKE_PREFIX_PATH}" "-DTorch_DIR=${Torch_DIR}"
                 "-DETHEAD_VENDOR_DIR=${ETHEAD_VENDOR_DIR}" "-DETHEAD_PYTHON=${ETHEAD_PYTHON}")
set_tests_properties(docs.dependency_table PROPERTIES TIMEOUT 120
                     PASS_REGULAR_EXPRESSION "dependency_table: ok"
                     SKIP_REGULAR_EXPRESSION "dependency_table: skipped")
