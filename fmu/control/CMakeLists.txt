# The native control laws (her_control: DRTC and TVC, no FMI) and HERControl.fmu, the FMI 2.0 Co-Simulation
# controller that holds both (parameter `law`). Included by fmu/CMakeLists.txt (add_subdirectory), which
# defines HER_FMU_DIR, HER_PLATFORM, HER_WARNINGS, HER_FMI2_FILES and the her_tests target.
#
#   build/fmu/HERControl.fmu             (target control_fmu, part of ALL)
#   ctest -R control                     (unit tests of the laws and of the FMI glue)
#   build/cmake/control/bench_control    (micro-benchmark of one DRTC/TVC call; `make bench` runs it)

# Same results as the Python classes to the last bit: no fused multiply-add, no exceptions, no RTTI.
set(HER_CONTROL_FLAGS ${HER_WARNINGS})
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  list(APPEND HER_CONTROL_FLAGS -ffp-contract=off -fno-exceptions -fno-rtti)
endif()

add_library(her_control STATIC her_control.cpp)
target_include_directories(her_control PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_compile_options(her_control PRIVATE ${HER_CONTROL_FLAGS})
set_target_properties(her_control PROPERTIES POSITION_INDEPENDENT_CODE ON
                                             CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

# The glue runs on the project's model-independent instance layer (fmu/src/fmu_base.*, fmi2_common.hpp).
add_library(HERControl SHARED fmi2/fmi2_control.cpp $<TARGET_OBJECTS:her_fmu_base>)
target_include_directories(HERControl PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/../include"
                                              "${HER_SRC_DIR}")
target_link_libraries(HERControl PRIVATE her_control)
target_compile_options(HERControl PRIVATE ${HER_CONTROL_FLAGS})
set_target_properties(HERControl PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  set(HER_CONTROL_MAP "${CMAKE_CURRENT_BINARY_DIR}/HERControl.map")
  file(WRITE "${HER_CONTROL_MAP}" "{\n  global: fmi2*;\n  local: *;\n};\n")
  target_link_options(HERControl PRIVATE "-Wl,--version-script=${HER_CONTROL_MAP}" "-Wl,--no-undefined")
  set_property(TARGET HERControl APPEND PROPERTY LINK_DEPENDS "${HER_CONTROL_MAP}")
endif()

add_executable(gen_control_description fmi2/gen_control_description.cpp)
target_include_directories(gen_control_description PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(gen_control_description PRIVATE her_control)
target_compile_options(gen_control_description PRIVATE ${HER_WARNINGS})

# ---- HERControl.fmu: modelDescription.xml, the binary, the sources -------------------------------------------
set(HER_CONTROL_SOURCES her_control.cpp fmi2/fmi2_control.cpp)
set(HER_CONTROL_HEADERS her_control.hpp fmi2/variables.hpp)
# From fmu/src, at the top of sources/ (compile with -I sources).
set(HER_CONTROL_BASE_FILES "${HER_SRC_DIR}/fmu_base.cpp" "${HER_SRC_DIR}/fmu_base.hpp" "${HER_SRC_DIR}/fmi2_common.hpp")
set(HER_CONTROL_MD "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml")
add_custom_command(
  OUTPUT "${HER_CONTROL_MD}"
  COMMAND gen_control_description "${HER_CONTROL_MD}" ${HER_CONTROL_SOURCES} fmu_base.cpp
  DEPENDS gen_control_description
  COMMENT "Generating HERControl modelDescription.xml from fmu/control/fmi2/variables.hpp"
  VERBATIM)

set(HER_CONTROL_STAGE "${CMAKE_CURRENT_BINARY_DIR}/fmu_stage")
file(MAKE_DIRECTORY "${HER_CONTROL_STAGE}")
string(CONCAT HER_CONTROL_SCRIPT_CONTENT
  "file(GLOB old \"${HER_CONTROL_STAGE}/*\")\n"
  "if(old)\n  file(REMOVE_RECURSE \${old})\nendif()\n"
  "file(MAKE_DIRECTORY \"${HER_CONTROL_STAGE}/binaries/${HER_PLATFORM}\" \"${HER_CONTROL_STAGE}/sources/fmi2\")\n"
  "file(COPY \"${HER_CONTROL_MD}\" DESTINATION \"${HER_CONTROL_STAGE}\")\n"
  "file(COPY \"$<TARGET_FILE:HERControl>\" DESTINATION \"${HER_CONTROL_STAGE}/binaries/${HER_PLATFORM}\")\n")
foreach(f IN LISTS HER_CONTROL_SOURCES HER_CONTROL_HEADERS)
  get_filename_component(dir "${HER_CONTROL_STAGE}/sources/${f}" DIRECTORY)
  string(APPEND HER_CONTROL_SCRIPT_CONTENT "file(COPY \"${CMAKE_CURRENT_SOURCE_DIR}/${f}\" DESTINATION \"${dir}\")\n")
endforeach()
foreach(f IN LISTS HER_FMI2_FILES)
  string(APPEND HER_CONTROL_SCRIPT_CONTENT "file(COPY \"${f}\" DESTINATION \"${HER_CONTROL_STAGE}/sources/fmi2\")\n")
endforeach()
foreach(f IN LISTS HER_CONTROL_BASE_FILES)
  string(APPEND HER_CONTROL_SCRIPT_CONTENT "file(COPY \"${f}\" DESTINATION \"${HER_CONTROL_STAGE}/sources\")\n")
endforeach()
set(HER_CONTROL_SCRIPT "${CMAKE_CURRENT_BINARY_DIR}/stage_control_fmu.cmake")
file(GENERATE OUTPUT "${HER_CONTROL_SCRIPT}" CONTENT "${HER_CONTROL_SCRIPT_CONTENT}")

set(HER_CONTROL_FMU "${HER_FMU_DIR}/HERControl.fmu")
list(TRANSFORM HER_CONTROL_SOURCES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE HER_CONTROL_SOURCE_PATHS)
list(TRANSFORM HER_CONTROL_HEADERS PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE HER_CONTROL_HEADER_PATHS)
add_custom_command(
  OUTPUT "${HER_CONTROL_FMU}"
  COMMAND "${CMAKE_COMMAND}" -P "${HER_CONTROL_SCRIPT}"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${HER_FMU_DIR}"
  COMMAND "${Python3_EXECUTABLE}" "${HER_PACK_FMU}" "${HER_CONTROL_FMU}" "${HER_CONTROL_STAGE}"
          --assumptions "${CMAKE_CURRENT_SOURCE_DIR}/../doc/HERControl.txt"
  WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/fmu_stage"
  DEPENDS HERControl "${HER_CONTROL_MD}" "${HER_CONTROL_SCRIPT}" ${HER_PACK_FMU_DEPENDS}
          "${CMAKE_CURRENT_SOURCE_DIR}/../doc/HERControl.txt" ${HER_CONTROL_SOURCE_PATHS}
          ${HER_CONTROL_HEADER_PATHS} ${HER_FMI2_FILES} ${HER_CONTROL_BASE_FILES}
  COMMENT "Packing ${HER_CONTROL_FMU}"
  VERBATIM)
add_custom_target(control_fmu ALL DEPENDS "${HER_CONTROL_FMU}")

# ---- micro-benchmark of one law call (not a test: `make bench` reads its JSON) -----------------------------
add_executable(bench_control bench_control.cpp)
target_link_libraries(bench_control PRIVATE her_control)
target_compile_options(bench_control PRIVATE ${HER_WARNINGS})

# ---- tests ----------------------------------------------------------------------------------------------------
if(HER_BUILD_TESTS)
  foreach(name test_control_laws test_control_fmi2)
    add_executable(${name} tests/${name}.cpp)
    target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/../tests"
                                               "${CMAKE_CURRENT_SOURCE_DIR}/../include")
    target_compile_options(${name} PRIVATE ${HER_WARNINGS})
    add_dependencies(her_tests ${name})
    add_test(NAME ${name} COMMAND ${name})
  endforeach()
  target_link_libraries(test_control_laws PRIVATE her_control)
  target_link_libraries(test_control_fmi2 PRIVATE HERControl her_control)
  target_include_directories(test_control_fmi2 PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
endif()
