# CMake toolchain file: the fmu/ project for 64-bit Arm Linux (aarch64) with Debian's cross compiler.
#
#   apt-get install g++-aarch64-linux-gnu qemu-user       # `make cross` does this when they are missing
#   cmake -S fmu -B build/cross/aarch64 -DCMAKE_TOOLCHAIN_FILE=fmu/cmake/aarch64-linux-gnu.cmake
#   cmake --build build/cross/aarch64 -j1
#   ctest --test-dir build/cross/aarch64                  # the tests run under qemu-aarch64
#
# Eigen is header-only, so the host's Eigen 3 package serves the target too. Executables that the build
# or ctest runs (the model-description generator, the C++ tests) go through CMAKE_CROSSCOMPILING_EMULATOR:
# qemu-user with the cross toolchain's sysroot as its library prefix.
#
# HER_FP_CONTRACT (default off) sets -ffp-contract. GCC contracts a*b + c into one fused multiply-add
# by default in C++ (-ffp-contract=fast), and every aarch64 CPU has FMA while the x86-64 baseline has not:
# with contraction the aarch64 binaries round differently from the x86-64 ones in every step. "off"
# keeps the arithmetic the same as x86-64's, so the two builds can be compared closely; "fast" is what
# a target build that wants the FMA instructions would choose.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(HER_CROSS_TRIPLE aarch64-linux-gnu)
set(HER_CROSS_SYSROOT "/usr/${HER_CROSS_TRIPLE}" CACHE PATH "Target libraries of the cross toolchain")
set(HER_FP_CONTRACT off CACHE STRING "-ffp-contract for the target build (off | fast)")
set_property(CACHE HER_FP_CONTRACT PROPERTY STRINGS off fast)

find_program(HER_CROSS_CXX ${HER_CROSS_TRIPLE}-g++)
if(NOT HER_CROSS_CXX OR NOT EXISTS "${HER_CROSS_CXX}")
  message(FATAL_ERROR "${HER_CROSS_TRIPLE}-g++ not found: apt-get install g++-${HER_CROSS_TRIPLE} (or run `make cross`)")
endif()
set(CMAKE_CXX_COMPILER "${HER_CROSS_CXX}")
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=${HER_FP_CONTRACT}")

set(CMAKE_FIND_ROOT_PATH "${HER_CROSS_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# Eigen3Config.cmake lives in the host's /usr/share/eigen3/cmake (header-only, the same for every target).
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

find_program(HER_QEMU qemu-${CMAKE_SYSTEM_PROCESSOR})
if(HER_QEMU)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${HER_QEMU};-L;${HER_CROSS_SYSROOT}")
else()
  message(WARNING "qemu-${CMAKE_SYSTEM_PROCESSOR} not found (apt-get install qemu-user): the build cannot run "
                  "the model-description generator and ctest cannot run the tests")
endif()
