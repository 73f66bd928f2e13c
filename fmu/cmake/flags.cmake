# Compiler flags shared by the FMU build (fmu/CMakeLists.txt) and the benchmark (fmu/bench): C++17 without
# extensions, warnings as errors, and the sanitizer switch. Include it after project().
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set(HER_WARNINGS -Wall -Wextra -Wpedantic -Werror)
elseif(MSVC)
  set(HER_WARNINGS /W4 /WX)
endif()

option(HER_SANITIZE "Build with -fsanitize=address,undefined (gcc/clang; a separate build folder)" OFF)
if(HER_SANITIZE)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    message(FATAL_ERROR "HER_SANITIZE needs gcc or clang")
  endif()
  # Any UB report aborts (no recovery), so a sanitizer finding fails the test that triggered it.
  add_compile_options(-fsanitize=address,undefined -fsanitize=float-cast-overflow -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
