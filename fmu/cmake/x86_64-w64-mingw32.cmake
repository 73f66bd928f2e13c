# CMake toolchain file: the fmu/ project's DLLs for 64-bit Windows with Debian's MinGW-w64 cross compiler.
#
#   apt-get install g++-mingw-w64-x86-64-posix wine64      # `make win64` does this when they are missing
#   cmake -S fmu -B build/win64 -DCMAKE_TOOLCHAIN_FILE=fmu/cmake/x86_64-w64-mingw32.cmake -DHER_BUILD_TESTS=OFF
#   cmake --build build/win64 --target HER HER3 HERControl   # HER.dll (FMI 2.0), fmi3/HER.dll, HERControl.dll
#
# The -posix variant of the compiler: the glue's std::mutex needs its posix threads model (the win32 one
# has no std::mutex in GCC 12). Everything is linked statically (libstdc++, libgcc, winpthread), so the
# DLLs import only Windows' own libraries (KERNEL32, msvcrt) and run on a machine without MinGW. Programs
# the build runs (the model-description generators) go through Wine; the Linux build packs the FMUs.
set(CMAKE_SYSTEM_NAME Windows)
set(CMAKE_SYSTEM_PROCESSOR x86_64)

set(HER_CROSS_TRIPLE x86_64-w64-mingw32)
find_program(HER_CROSS_CXX ${HER_CROSS_TRIPLE}-g++-posix)
if(NOT HER_CROSS_CXX OR NOT EXISTS "${HER_CROSS_CXX}")
  message(FATAL_ERROR "${HER_CROSS_TRIPLE}-g++-posix not found: apt-get install g++-mingw-w64-x86-64-posix (or run `make win64`)")
endif()
set(CMAKE_CXX_COMPILER "${HER_CROSS_CXX}")
find_program(HER_CROSS_CC ${HER_CROSS_TRIPLE}-gcc-posix)
if(HER_CROSS_CC)
  set(CMAKE_C_COMPILER "${HER_CROSS_CC}")
endif()
# The same arithmetic as the Linux x86-64 build: no fused multiply-add (the x86-64 baseline has none).
# MinGW's C99 printf family (the log messages' %zu), not msvcrt's.
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=off -D__USE_MINGW_ANSI_STDIO=1")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "-static")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-static")

set(CMAKE_FIND_ROOT_PATH "/usr/${HER_CROSS_TRIPLE}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# Eigen3Config.cmake lives in the host's /usr/share/eigen3/cmake (header-only, the same for every target).
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

find_program(HER_WINE NAMES wine64 wine)
if(HER_WINE)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${HER_WINE}")
endif()
