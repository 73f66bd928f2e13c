# HER plant FMU (FMI 2.0 Co-Simulation): builds HER.so, generates modelDescription.xml from the
# value-reference table (src/variables.hpp) and zips everything into ${HER_FMU_DIR}/HER.fmu.
#
#   cmake -S fmu -B build/cmake -DCMAKE_BUILD_TYPE=Release -DHER_FMU_DIR=$PWD/build/fmu
#   cmake --build build/cmake -j2
#   ctest --test-dir build/cmake          # C++ tests under fmu/tests (built on demand)
#
# -DHER_SANITIZE=ON builds everything with AddressSanitizer + UndefinedBehaviorSanitizer into its own
# build folder (`make check-native` uses build/asan); load that HER.so with libasan preloaded.
cmake_minimum_required(VERSION 3.16)
project(HER_FMU LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)

set(HER_FMU_DIR "${CMAKE_BINARY_DIR}/fmu" CACHE PATH "Folder that receives HER.fmu")
option(HER_BUILD_TESTS "Register the C++ tests under fmu/tests with ctest" ON)
option(HER_SANITIZE "Build with -fsanitize=address,undefined (gcc/clang; a separate build folder)" OFF)
if(HER_SANITIZE)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    message(FATAL_ERROR "HER_SANITIZE needs gcc or clang")
  endif()
  # Any UB report aborts (no recovery), so a sanitizer finding fails the test that triggered it.
  add_compile_options(-fsanitize=address,undefined -fsanitize=float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- sources ---------------------------------------------------------------------------------------
set(HER_SRC_DIR "${CMAKE_CURRENT_SOURCE_DIR}/src")
file(GLOB HER_PLANT_SOURCES CONFIGURE_DEPENDS "${HER_SRC_DIR}/plant/*.cpp")
file(GLOB HER_PLANT_HEADERS CONFIGURE_DEPENDS "${HER_SRC_DIR}/plant/*.hpp")
set(HER_GLUE_SOURCES "${HER_SRC_DIR}/fmi2_functions.cpp" "${HER_SRC_DIR}/fmi2_instance.cpp")
set(HER_GLUE_HEADERS "${HER_SRC_DIR}/fmi2_instance.hpp" "${HER_SRC_DIR}/variables.hpp")
set(HER_FMI2_DIR "${CMAKE_CURRENT_SOURCE_DIR}/include/fmi2")
set(HER_FMI2_FILES "${HER_FMI2_DIR}/fmi2Functions.h" "${HER_FMI2_DIR}/fmi2FunctionTypes.h"
                   "${HER_FMI2_DIR}/fmi2TypesPlatform.h" "${HER_FMI2_DIR}/LICENSE.txt")
set(HER_ALL_SOURCES ${HER_GLUE_SOURCES} ${HER_PLANT_SOURCES})
list(SORT HER_ALL_SOURCES)
set(HER_ALL_HEADERS ${HER_GLUE_HEADERS} ${HER_PLANT_HEADERS})
file(GLOB_RECURSE HER_RESOURCE_FILES CONFIGURE_DEPENDS LIST_DIRECTORIES false
     "${CMAKE_CURRENT_SOURCE_DIR}/resources/*")
list(FILTER HER_RESOURCE_FILES EXCLUDE REGEX "/\\.gitkeep$")

if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set(HER_WARNINGS -Wall -Wextra -Werror)
elseif(MSVC)
  set(HER_WARNINGS /W4 /WX)
endif()

# ---- physics (no FMI) -------------------------------------------------------------------------------
add_library(her_plant OBJECT ${HER_PLANT_SOURCES})
target_include_directories(her_plant PUBLIC "${HER_SRC_DIR}")
target_link_libraries(her_plant PUBLIC Eigen3::Eigen)
target_compile_options(her_plant PRIVATE ${HER_WARNINGS})
set_target_properties(her_plant PROPERTIES POSITION_INDEPENDENT_CODE ON
                                           CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

# ---- the FMU binary: only the fmi2* functions are exported -----------------------------------------
add_library(HER SHARED ${HER_GLUE_SOURCES} $<TARGET_OBJECTS:her_plant>)
target_include_directories(HER PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(HER PRIVATE Eigen3::Eigen)
target_compile_options(HER PRIVATE ${HER_WARNINGS})
set_target_properties(HER PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
                                     POSITION_INDEPENDENT_CODE ON)
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  # Also hide template instantiations of the standard library: the export list is exactly fmi2*.
  set(HER_VERSION_SCRIPT "${CMAKE_CURRENT_BINARY_DIR}/HER.map")
  file(WRITE "${HER_VERSION_SCRIPT}" "{\n  global: fmi2*;\n  local: *;\n};\n")
  target_link_options(HER PRIVATE "-Wl,--version-script=${HER_VERSION_SCRIPT}" "-Wl,--no-undefined")
  set_property(TARGET HER APPEND PROPERTY LINK_DEPENDS "${HER_VERSION_SCRIPT}")
endif()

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

# ---- modelDescription.xml, generated from the same table as the glue --------------------------------
add_executable(gen_model_description tools/gen_model_description.cpp)
target_include_directories(gen_model_description PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(gen_model_description PRIVATE Eigen3::Eigen)
target_compile_options(gen_model_description PRIVATE ${HER_WARNINGS})

set(HER_SOURCE_NAMES "")  # paths inside the FMU's sources/ folder
foreach(f IN LISTS HER_ALL_SOURCES)
  file(RELATIVE_PATH rel "${HER_SRC_DIR}" "${f}")
  list(APPEND HER_SOURCE_NAMES "${rel}")
endforeach()

set(HER_MODEL_DESCRIPTION "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml")
add_custom_command(
  OUTPUT "${HER_MODEL_DESCRIPTION}"
  COMMAND gen_model_description "${HER_MODEL_DESCRIPTION}" ${HER_SOURCE_NAMES}
  DEPENDS gen_model_description
  COMMENT "Generating modelDescription.xml from src/variables.hpp"
  VERBATIM)

# ---- sources/ of the FMU: a CMakeLists.txt so that another platform can build the binary -----------
string(REPLACE ";" "\n    " HER_SOURCE_LIST "${HER_SOURCE_NAMES}")
configure_file(tools/sources_CMakeLists.txt.in "${CMAKE_CURRENT_BINARY_DIR}/sources_CMakeLists.txt" @ONLY)

# ---- staging folder and zip -------------------------------------------------------------------------
set(HER_STAGE "${CMAKE_CURRENT_BINARY_DIR}/fmu_stage")
file(MAKE_DIRECTORY "${HER_STAGE}")
set(HER_STAGE_SCRIPT_CONTENT "# Generated by fmu/CMakeLists.txt: fills the FMU staging folder.\n")
string(APPEND HER_STAGE_SCRIPT_CONTENT
  "file(GLOB old \"${HER_STAGE}/*\")\n"
  "if(old)\n  file(REMOVE_RECURSE \${old})\nendif()\n"
  "file(MAKE_DIRECTORY \"${HER_STAGE}/binaries/${HER_PLATFORM}\" \"${HER_STAGE}/sources/fmi2\" \"${HER_STAGE}/resources\")\n"
  "file(COPY \"${HER_MODEL_DESCRIPTION}\" DESTINATION \"${HER_STAGE}\")\n"
  "file(COPY \"$<TARGET_FILE:HER>\" DESTINATION \"${HER_STAGE}/binaries/${HER_PLATFORM}\")\n"
  "configure_file(\"${CMAKE_CURRENT_BINARY_DIR}/sources_CMakeLists.txt\" \"${HER_STAGE}/sources/CMakeLists.txt\" COPYONLY)\n"
  "configure_file(\"${CMAKE_CURRENT_SOURCE_DIR}/tools/sources_README.md\" \"${HER_STAGE}/sources/README.md\" COPYONLY)\n")
foreach(f IN LISTS HER_ALL_SOURCES HER_ALL_HEADERS)
  file(RELATIVE_PATH rel "${HER_SRC_DIR}" "${f}")
  get_filename_component(dir "${HER_STAGE}/sources/${rel}" DIRECTORY)
  string(APPEND HER_STAGE_SCRIPT_CONTENT "file(COPY \"${f}\" DESTINATION \"${dir}\")\n")
endforeach()
foreach(f IN LISTS HER_FMI2_FILES)
  string(APPEND HER_STAGE_SCRIPT_CONTENT "file(COPY \"${f}\" DESTINATION \"${HER_STAGE}/sources/fmi2\")\n")
endforeach()
foreach(f IN LISTS HER_RESOURCE_FILES)
  file(RELATIVE_PATH rel "${CMAKE_CURRENT_SOURCE_DIR}/resources" "${f}")
  get_filename_component(dir "${HER_STAGE}/resources/${rel}" DIRECTORY)
  string(APPEND HER_STAGE_SCRIPT_CONTENT "file(COPY \"${f}\" DESTINATION \"${dir}\")\n")
endforeach()
set(HER_STAGE_SCRIPT "${CMAKE_CURRENT_BINARY_DIR}/stage_fmu.cmake")
file(GENERATE OUTPUT "${HER_STAGE_SCRIPT}" CONTENT "${HER_STAGE_SCRIPT_CONTENT}")

set(HER_FMU "${HER_FMU_DIR}/HER.fmu")
add_custom_command(
  OUTPUT "${HER_FMU}"
  COMMAND "${CMAKE_COMMAND}" -P "${HER_STAGE_SCRIPT}"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${HER_FMU_DIR}"
  COMMAND "${CMAKE_COMMAND}" -E tar cf "${HER_FMU}.tmp" --format=zip modelDescription.xml binaries sources resources
  COMMAND "${CMAKE_COMMAND}" -E rename "${HER_FMU}.tmp" "${HER_FMU}"
  WORKING_DIRECTORY "${HER_STAGE}"
  DEPENDS HER "${HER_MODEL_DESCRIPTION}" "${HER_STAGE_SCRIPT}" "${CMAKE_CURRENT_BINARY_DIR}/sources_CMakeLists.txt"
          "${CMAKE_CURRENT_SOURCE_DIR}/tools/sources_README.md"
          ${HER_ALL_SOURCES} ${HER_ALL_HEADERS} ${HER_FMI2_FILES} ${HER_RESOURCE_FILES}
  COMMENT "Packing ${HER_FMU}"
  VERBATIM)
add_custom_target(fmu ALL DEPENDS "${HER_FMU}")

# ---- C++ tests (fmu/tests/*.cpp, one executable each; built by the first ctest fixture) -------------
if(HER_BUILD_TESTS)
  enable_testing()
  file(GLOB HER_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/*.cpp")
  set(HER_TEST_TMP "${CMAKE_CURRENT_BINARY_DIR}/test_tmp")
  file(MAKE_DIRECTORY "${HER_TEST_TMP}")
  add_custom_target(her_tests)
  foreach(t IN LISTS HER_TEST_SOURCES)
    get_filename_component(name "${t}" NAME_WE)
    add_executable(${name} EXCLUDE_FROM_ALL "${t}")
    if(name MATCHES "^test_fmi2_")  # FMI glue tests drive the built shared library
      target_link_libraries(${name} PRIVATE HER Eigen3::Eigen)
      target_include_directories(${name} PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
    else()
      target_link_libraries(${name} PRIVATE her_plant)
    endif()
    target_compile_options(${name} PRIVATE ${HER_WARNINGS})
    target_compile_definitions(${name} PRIVATE "TEST_TMP_DIR=\"${HER_TEST_TMP}\""
                                               "HER_FMU_FILE=\"${HER_FMU}\"")
    add_dependencies(her_tests ${name})
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED her_build_tests)
  endforeach()
  add_test(NAME her_build_tests
           COMMAND "${CMAKE_COMMAND}" --build "${CMAKE_BINARY_DIR}" --target her_tests fmu --config $<CONFIG>)
  set_tests_properties(her_build_tests PROPERTIES FIXTURES_SETUP her_build_tests)
endif()

# ---- a plant trajectory under fixed torques through the FMI API (make cross-test compares builds) ----
add_executable(plant_trajectory cross/plant_trajectory.cpp)
target_include_directories(plant_trajectory PRIVATE "${HER_SRC_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(plant_trajectory PRIVATE HER Eigen3::Eigen)
target_compile_options(plant_trajectory PRIVATE ${HER_WARNINGS})

# ---- the native control laws and HERControl.fmu (fmu/control), the bench loop her-hil (fmu/hil) ---------
add_subdirectory(control)
add_subdirectory(hil)
