# optix_capture: frame sources (files, image sequences, V4L2, Aravis).
add_library(optix_capture STATIC
  source_factory.cpp
  file_sources.cpp
  v4l2_source.cpp
  aravis_source.cpp
)
add_library(optix::optix_capture ALIAS optix_capture)
target_link_libraries(optix_capture PUBLIC optix ${OpenCV_LIBS})
target_compile_features(optix_capture PUBLIC cxx_std_17)
if(OPTIX_WITH_ARAVIS)
  target_compile_definitions(optix_capture PRIVATE OPTIX_WITH_ARAVIS)
  target_link_libraries(optix_capture PRIVATE PkgConfig::ARAVIS)
endif()
optix_set_warnings(optix_capture)
