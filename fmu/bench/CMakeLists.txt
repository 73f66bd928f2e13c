# Native step-cost benchmark of the HER plant: its own CMake project, so the FMU build is untouched.
# It compiles the physics from ../src/plant with the FMU's flags (../cmake/flags.cmake) and dlopen()s the
# FMU's binary.
#
#   cmake -S fmu/bench -B build/bench -DCMAKE_BUILD_TYPE=Release && cmake --build build/bench
#   build/bench/bench_plant --fmu-binary <unzipped FMU>/binaries/linux64/HER.so --resources fmu/resources
# (`make bench` does this and reads the JSON it prints.)
cmake_minimum_required(VERSION 3.16)
project(HER_BENCH LANGUAGES CXX)
include("${CMAKE_CURRENT_SOURCE_DIR}/../cmake/flags.cmake")
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

set(HER_SRC_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../src")
file(GLOB HER_PLANT_SOURCES CONFIGURE_DEPENDS "${HER_SRC_DIR}/plant/*.cpp")
add_executable(bench_plant bench_plant.cpp ${HER_PLANT_SOURCES})
target_include_directories(bench_plant PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/../include")
target_link_libraries(bench_plant PRIVATE Eigen3::Eigen ${CMAKE_DL_LIBS})
target_compile_options(bench_plant PRIVATE ${HER_WARNINGS})
