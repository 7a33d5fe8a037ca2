# optix_set_warnings(target): our warning set; -Werror when OPTIX_WERROR is on (CI).
function(optix_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic
                         $<$<AND:$<COMPILE_LANGUAGE:CXX>,$<CXX_COMPILER_ID:GNU>>:-Wshadow=local>
                         $<$<COMPILE_LANGUAGE:CXX>:-Wnon-virtual-dtor>)
  if(OPTIX_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
