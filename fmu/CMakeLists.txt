# HER plant FMU (FMI 2.0, Model Exchange and Co-Simulation): builds HER.so, generates modelDescription.xml
# from the value-reference table (src/variables.hpp) and zips everything into ${HER_FMU_DIR}/HER.fmu.
#
#   cmake -S fmu -B build/cmake -DCMAKE_BUILD_TYPE=Release -DHER_FMU_DIR=$PWD/build/fmu
#   cmake --build build/cmake -j2         # the FMU and the C++ tests under fmu/tests
#   ctest --test-dir build/cmake
#
# -DHER_SANITIZE=ON builds everything with AddressSanitizer + UndefinedBehaviorSanitizer into its own
# build folder (`make check-native` uses build/asan); load that HER.so with libasan preloaded.
cmake_minimum_required(VERSION 3.16)
project(HER_FMU LANGUAGES CXX)
include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/flags.cmake")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# tools/pack_fmu.py packs the FMUs (reproducible zip archives).
find_package(Python3 3.8 REQUIRED COMPONENTS Interpreter)

set(HER_FMU_DIR "${CMAKE_BINARY_DIR}/fmu" CACHE PATH "Folder that receives HER.fmu")
option(HER_BUILD_TESTS "Build the C++ tests under fmu/tests and register them with ctest" ON)

# ---- sources ---------------------------------------------------------------------------------------
set(HER_SRC_DIR "${CMAKE_CURRENT_SOURCE_DIR}/src")
file(GLOB HER_PLANT_SOURCES CONFIGURE_DEPENDS "${HER_SRC_DIR}/plant/*.cpp")
file(GLOB HER_PLANT_HEADERS CONFIGURE_DEPENDS "${HER_SRC_DIR}/plant/*.hpp")
# The standard-neutral glue: model-independent base (fmu_base), the HER instance, Model Exchange, FMU states.
set(HER_BASE_SOURCES "${HER_SRC_DIR}/fmu_base.cpp")
set(HER_GLUE_SOURCES ${HER_BASE_SOURCES} "${HER_SRC_DIR}/instance.cpp" "${HER_SRC_DIR}/model_exchange.cpp"
                     "${HER_SRC_DIR}/fmu_state.cpp" "${HER_SRC_DIR}/start_values.cpp")
set(HER_GLUE_HEADERS "${HER_SRC_DIR}/fmu_base.hpp" "${HER_SRC_DIR}/instance.hpp" "${HER_SRC_DIR}/variables.hpp"
                     "${HER_SRC_DIR}/start_values.hpp")
file(GLOB_RECURSE HER_RESOURCE_FILES CONFIGURE_DEPENDS LIST_DIRECTORIES false
     "${CMAKE_CURRENT_SOURCE_DIR}/resources/*")
list(FILTER HER_RESOURCE_FILES EXCLUDE REGEX "/\\.gitkeep$")

set(HER_HIDDEN POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

# ---- physics (no FMI) and the standard-neutral glue ---------------------------------------------------
add_library(her_plant OBJECT ${HER_PLANT_SOURCES})
target_include_directories(her_plant PUBLIC "${HER_SRC_DIR}")
target_link_libraries(her_plant PUBLIC Eigen3::Eigen)
target_compile_options(her_plant PRIVATE ${HER_WARNINGS})
set_target_properties(her_plant PROPERTIES ${HER_HIDDEN})

# Model-independent instance layer (logging, state machine, argument checks): any model's FMU may link it.
add_library(her_fmu_base OBJECT ${HER_BASE_SOURCES})
target_include_directories(her_fmu_base PUBLIC "${HER_SRC_DIR}")
target_compile_options(her_fmu_base PRIVATE ${HER_WARNINGS})
set_target_properties(her_fmu_base PROPERTIES ${HER_HIDDEN})

add_library(her_glue OBJECT "${HER_SRC_DIR}/instance.cpp" "${HER_SRC_DIR}/model_exchange.cpp"
                            "${HER_SRC_DIR}/fmu_state.cpp" "${HER_SRC_DIR}/start_values.cpp")
target_include_directories(her_glue PUBLIC "${HER_SRC_DIR}")
target_link_libraries(her_glue PUBLIC Eigen3::Eigen)
target_compile_options(her_glue PRIVATE ${HER_WARNINGS})
set_target_properties(her_glue PROPERTIES ${HER_HIDDEN})

if(CMAKE_SYSTEM_NAME STREQUAL "Windows")
  set(HER_PLATFORM win)
elseif(CMAKE_SYSTEM_NAME STREQUAL "Darwin")
  set(HER_PLATFORM darwin)
else()
  set(HER_PLATFORM linux)
endif()
if(CMAKE_SIZEOF_VOID_P EQUAL 8)
  string(APPEND HER_PLATFORM 64)
else()
  string(APPEND HER_PLATFORM 32)
endif()
# FMI 3.0 platform tuple <arch>-<os>
string(TOLOWER "${CMAKE_SYSTEM_PROCESSOR}" HER_ARCH)
if(HER_ARCH MATCHES "^(amd64|x64)$")
  set(HER_ARCH x86_64)
elseif(HER_ARCH MATCHES "^arm64$")
  set(HER_ARCH aarch64)
endif()
if(CMAKE_SYSTEM_NAME STREQUAL "Windows")
  set(HER_PLATFORM3 "${HER_ARCH}-windows")
elseif(CMAKE_SYSTEM_NAME STREQUAL "Darwin")
  set(HER_PLATFORM3 "${HER_ARCH}-darwin")
else()
  set(HER_PLATFORM3 "${HER_ARCH}-linux")
endif()

# ---- modelDescription.xml generator (the same table as the glue) --------------------------------------
add_executable(gen_model_description tools/gen_model_description.cpp)
target_include_directories(gen_model_description PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(gen_model_description PRIVATE Eigen3::Eigen)
target_compile_options(gen_model_description PRIVATE ${HER_WARNINGS})

include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/pack_fmu.cmake")

# ---- FMI 2.0: build/fmu/HER.fmu -----------------------------------------------------------------------
set(HER_FMI2_DIR "${CMAKE_CURRENT_SOURCE_DIR}/include/fmi2")
set(HER_FMI2_FILES "${HER_FMI2_DIR}/fmi2Functions.h" "${HER_FMI2_DIR}/fmi2FunctionTypes.h"
                   "${HER_FMI2_DIR}/fmi2TypesPlatform.h" "${HER_FMI2_DIR}/LICENSE.txt")
her_add_fmu(HER 2
  GLUE "${HER_SRC_DIR}/fmi2_functions.cpp"
  HEADERS ${HER_FMI2_FILES}
  PLATFORM "${HER_PLATFORM}"
  FMU "${HER_FMU_DIR}/HER.fmu")
set(HER_FMU "${HER_FMU_DIR}/HER.fmu")

# ---- FMI 3.0: build/fmu/fmi3/HER.fmu (binary in build/cmake/fmi3/HER.so) -------------------------------
set(HER_FMI3_DIR "${CMAKE_CURRENT_SOURCE_DIR}/include/fmi3")
set(HER_FMI3_BINARIES "" CACHE STRING
    "More binaries for the FMI 3.0 archive, as <platform tuple>=<path to HER.so> (e.g. from the cross build)")
her_add_fmu(HER3 3
  GLUE "${HER_SRC_DIR}/fmi3_functions.cpp"
  HEADERS "${HER_FMI3_DIR}/fmi3Functions.h" "${HER_FMI3_DIR}/fmi3FunctionTypes.h"
          "${HER_FMI3_DIR}/fmi3PlatformTypes.h" "${HER_FMI3_DIR}/LICENSE.txt"
  PLATFORM "${HER_PLATFORM3}"
  OUTPUT_DIR "${CMAKE_CURRENT_BINARY_DIR}/fmi3"
  EXTRA_BINARIES ${HER_FMI3_BINARIES}
  FMU "${HER_FMU_DIR}/fmi3/HER.fmu")
set(HER_FMU3 "${HER_FMU_DIR}/fmi3/HER.fmu")

# ---- C++ tests (fmu/tests/*.cpp, one executable each, built with the FMU) ------------------------------
# her_tests: every C++ test executable (also of subdirectories), for builds that name their targets.
add_custom_target(her_tests)
if(HER_BUILD_TESTS)
  enable_testing()
  file(GLOB HER_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/*.cpp")
  set(HER_TEST_TMP "${CMAKE_CURRENT_BINARY_DIR}/test_tmp")
  file(MAKE_DIRECTORY "${HER_TEST_TMP}")
  foreach(t IN LISTS HER_TEST_SOURCES)
    get_filename_component(name "${t}" NAME_WE)
    add_executable(${name} "${t}")
    if(name MATCHES "^test_fmi([23])_")  # FMI glue tests drive the built shared library of their standard
      if(CMAKE_MATCH_1 STREQUAL "2")
        target_link_libraries(${name} PRIVATE HER Eigen3::Eigen)
      else()
        target_link_libraries(${name} PRIVATE HER3 Eigen3::Eigen)
      endif()
      target_include_directories(${name} PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
    else()
      target_link_libraries(${name} PRIVATE her_plant)
    endif()
    target_compile_options(${name} PRIVATE ${HER_WARNINGS})
    target_compile_definitions(${name} PRIVATE "TEST_TMP_DIR=\"${HER_TEST_TMP}\""
                                               "HER_FMU_FILE=\"${HER_FMU}\"" "HER_FMU3_FILE=\"${HER_FMU3}\"")
    add_test(NAME ${name} COMMAND ${name})
    add_dependencies(her_tests ${name})
  endforeach()
endif()

# ---- a plant trajectory under fixed torques through the FMI API (make cross-test compares builds) ----
add_executable(plant_trajectory cross/plant_trajectory.cpp)
target_include_directories(plant_trajectory PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(plant_trajectory PRIVATE HER Eigen3::Eigen)
target_compile_options(plant_trajectory PRIVATE ${HER_WARNINGS})

# ---- the native control laws and HERControl.fmu (fmu/control), the bench loop her-hil (fmu/hil) ---------
add_subdirectory(control)
add_subdirectory(hil)

# ---- the wheel (pyproject.toml, scikit-build-core): the FMUs and her-hil as her_cosim/data/ ---------------
# The same layout as build/ (fmu/HER.fmu, fmu/fmi3/HER.fmu, fmu/HERControl.fmu, hil/her-hil): her_cosim.fmu
# looks there when the package is not a checkout.
if(SKBUILD)
  install(FILES "${HER_FMU}" "${HER_FMU_DIR}/HERControl.fmu" DESTINATION her_cosim/data/fmu)
  install(FILES "${HER_FMU3}" DESTINATION her_cosim/data/fmu/fmi3)
  install(TARGETS her-hil RUNTIME DESTINATION her_cosim/data/hil)
endif()
