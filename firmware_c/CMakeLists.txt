cmake_minimum_required(VERSION 3.16)
project(forcehil_fw C)

set(FORCEHIL_FW_VERSION "1.0.0" CACHE STRING "Firmware version X.Y.Z")
option(FORCEHIL_SANITIZE "Build with AddressSanitizer and UBSan (UB fails tests)" OFF)

if(NOT FORCEHIL_FW_VERSION MATCHES "^([0-9]+)\\.([0-9]+)\\.([0-9]+)$")
  message(FATAL_ERROR "FORCEHIL_FW_VERSION must be X.Y.Z, got '${FORCEHIL_FW_VERSION}'")
endif()
set(FW_VERSION_MAJOR ${CMAKE_MATCH_1})
set(FW_VERSION_MINOR ${CMAKE_MATCH_2})
set(FW_VERSION_PATCH ${CMAKE_MATCH_3})

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

add_compile_options(-Wall -Wextra -Werror)
if(FORCEHIL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

find_library(M_LIB m)

# common + core: pure C99, no I/O
add_library(fh_core STATIC
  common/fh_err.c
  core/qfilter.c core/lead_filter.c core/dob.c core/rfob.c core/force_ctrl.c core/core_step.c)
target_include_directories(fh_core PUBLIC common core)
if(M_LIB)
  target_link_libraries(fh_core PUBLIC ${M_LIB})
endif()

# proto: generated codec + typed wrappers + parameters
add_library(fh_proto STATIC
  proto/gen/forcehil_can.c proto/gen/params_table.c proto/frames.c proto/params.c)
target_include_directories(fh_proto PUBLIC proto proto/gen)
target_link_libraries(fh_proto PUBLIC fh_core)
# The generated codec is not ours to fix; keep -Werror but silence its known noise.
set_source_files_properties(proto/gen/forcehil_can.c PROPERTIES COMPILE_OPTIONS "-Wno-unused-function")

# app: drive state machine (talks to hardware only through port/hal.h)
add_library(fh_app STATIC app/drive.c)
target_include_directories(fh_app PUBLIC app port)
target_link_libraries(fh_app PUBLIC fh_proto fh_core)

# ports
add_library(fh_port_fake STATIC port/fake/can_fake.c)
target_include_directories(fh_port_fake PUBLIC port port/fake)
target_link_libraries(fh_port_fake PUBLIC fh_core)

add_executable(forcehil-fw port/linux/main.c port/linux/can_socketcan.c port/linux/clock_linux.c)
target_include_directories(forcehil-fw PRIVATE port/linux)
target_compile_definitions(forcehil-fw PRIVATE
  FW_VERSION_MAJOR=${FW_VERSION_MAJOR} FW_VERSION_MINOR=${FW_VERSION_MINOR}
  FW_VERSION_PATCH=${FW_VERSION_PATCH})
target_link_libraries(forcehil-fw PRIVATE fh_app)

# tests
enable_testing()
function(fh_test name src)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE test_support)
  target_link_libraries(${name} PRIVATE ${ARGN})
  add_test(NAME ${name} COMMAND ${name})
endfunction()

fh_test(test_qfilter core/test/test_qfilter.c fh_core)
fh_test(test_lead_filter core/test/test_lead_filter.c fh_core)
fh_test(test_dob core/test/test_dob.c fh_core)
fh_test(test_rfob core/test/test_rfob.c fh_core)
fh_test(test_closed_loop core/test/test_closed_loop.c fh_core)
fh_test(test_frames proto/test/test_frames.c fh_proto)
target_compile_definitions(test_frames PRIVATE
  FRAMES_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/../protocols/vectors/frames.txt")
fh_test(test_params proto/test/test_params.c fh_proto)
fh_test(test_drive app/test/test_drive.c fh_app fh_port_fake)
target_compile_definitions(test_drive PRIVATE
  FW_VERSION_MAJOR=${FW_VERSION_MAJOR} FW_VERSION_MINOR=${FW_VERSION_MINOR}
  FW_VERSION_PATCH=${FW_VERSION_PATCH})

# CLI behaviour without a CAN bus: --help, --version, bad options/parameters, no interface
add_test(NAME test_cli
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/port/linux/test/test_cli.sh $<TARGET_FILE:forcehil-fw>
          ${FORCEHIL_FW_VERSION})
