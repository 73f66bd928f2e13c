# her-hil, the native bench loop (her_hil.cpp): dlopen + the FMI 2.0 C API only, POSIX real-time calls.
# Included by fmu/CMakeLists.txt; the executable goes to HER_HIL_DIR (default: build/hil beside build/fmu).
set(HER_HIL_DIR "${HER_FMU_DIR}/../hil" CACHE PATH "Folder that receives the her-hil executable")
add_executable(her-hil her_hil.cpp)
target_include_directories(her-hil PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/../include")
target_link_libraries(her-hil PRIVATE ${CMAKE_DL_LIBS})
target_compile_options(her-hil PRIVATE ${HER_WARNINGS})
set_target_properties(her-hil PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${HER_HIL_DIR}")
