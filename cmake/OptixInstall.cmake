# Install rules, the exported CMake package (find_package(optix) -> optix::optix, optix::optix_core, ...) and the
# pkg-config file optix.pc. Included at the end of the top-level CMakeLists.txt, after every target exists.
include(CMakePackageConfigHelpers)

set(OPTIX_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/optix" CACHE STRING
    "Where optixConfig.cmake is installed, relative to the prefix")

# Libraries in the package: the core two always, the simulator and frame sources when they are built.
set(optix_export_targets optix_core optix)
foreach(optional_target optix_sim optix_capture)
  if(TARGET ${optional_target})
    list(APPEND optix_export_targets ${optional_target})
  endif()
endforeach()

install(TARGETS ${optix_export_targets}
        EXPORT optixTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(TARGET optix_sim)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/liboptix/include/optix DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          FILES_MATCHING PATTERN "*.hpp" PATTERN "*.h")
else()
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/liboptix/include/optix DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          FILES_MATCHING PATTERN "*.hpp" PATTERN "*.h" PATTERN "sim" EXCLUDE)
endif()
# The generated version header (liboptix/CMakeLists.txt, from cmake/version.hpp.in).
install(FILES ${PROJECT_BINARY_DIR}/generated/include/optix/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/optix)
install(EXPORT optixTargets NAMESPACE optix:: DESTINATION ${OPTIX_INSTALL_CMAKEDIR})

# (Each tool's own CMakeLists.txt installs it into ${CMAKE_INSTALL_BINDIR}.)
install(FILES ${PROJECT_SOURCE_DIR}/LICENSE ${PROJECT_SOURCE_DIR}/README.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR} OPTIONAL)

# The package config finds the same dependencies again: the libraries are static, so a consumer links them.
set(OPTIX_OPENCV_COMPONENTS "")
foreach(lib ${OpenCV_LIBS})
  string(REGEX REPLACE "^opencv_" "" component "${lib}")
  list(APPEND OPTIX_OPENCV_COMPONENTS ${component})
endforeach()
list(JOIN OPTIX_OPENCV_COMPONENTS " " OPTIX_OPENCV_COMPONENTS)
if(TARGET optix_capture AND OPTIX_WITH_ARAVIS)
  set(OPTIX_PACKAGE_NEEDS_ARAVIS ON)
else()
  set(OPTIX_PACKAGE_NEEDS_ARAVIS OFF)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/optixConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/optixConfig.cmake
                              INSTALL_DESTINATION ${OPTIX_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/optixConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/optixConfig.cmake ${PROJECT_BINARY_DIR}/optixConfigVersion.cmake
        DESTINATION ${OPTIX_INSTALL_CMAKEDIR})

# pkg-config: relocatable (the prefix is found from the .pc file's own location), static link line.
set(pc_relative "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
string(REGEX REPLACE "[^/]+" ".." OPTIX_PC_UP "${pc_relative}")
set(OPTIX_PC_LIBS "-loptix -loptix_core")
if(TARGET optix_sim)
  set(OPTIX_PC_LIBS "-loptix_sim ${OPTIX_PC_LIBS}")
endif()
if(TARGET optix_capture)
  set(OPTIX_PC_LIBS "-loptix_capture ${OPTIX_PC_LIBS}")
endif()
set(OPTIX_PC_REQUIRES "opencv4 eigen3 libglog")
if(OPTIX_PACKAGE_NEEDS_ARAVIS)
  set(OPTIX_PC_REQUIRES "${OPTIX_PC_REQUIRES} aravis-0.8")
endif()
configure_file(${PROJECT_SOURCE_DIR}/cmake/optix.pc.in ${PROJECT_BINARY_DIR}/optix.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/optix.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
