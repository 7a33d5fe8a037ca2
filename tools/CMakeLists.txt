# Thin command-line tools: each parses flags into the library's Options and calls one function.
add_subdirectory(optix-track)
add_subdirectory(optix-eval)
add_subdirectory(optix-sim)
add_subdirectory(optix-calibrate)
