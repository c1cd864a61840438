# `cmake --install` puts the libraries, the public headers and a CMake package
# config under the prefix, so that find_package(ethead) works.
include(CMakePackageConfigHelpers)
get_property(_ethead_targets GLOBAL PROPERTY ETHEAD_COMPONENTS)
install(TARGETS ${_ethead_targets} ethead_torch EXPORT etheadTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/ethead DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.h")
install(FILES ${PROJECT_BINARY_DIR}/include/ethead/core/version.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/ethead/core)
install(EXPORT etheadTargets NAMESPACE ethead:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ethead)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/etheadConfig.cmake.in
  ${PROJECT_BINARY_DIR}/etheadConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ethead)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/etheadConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_SOURCE_DIR}/LICENSE ${PROJECT_SOURCE_DIR}/README.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs)
install(FILES ${PROJECT_BINARY_DIR}/etheadConfig.cmake ${PROJECT_BINARY_DIR}/etheadConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ethead)
