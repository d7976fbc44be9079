cmake_minimum_required(VERSION 3.16)
project(forcehil_fw C)

set(FORCEHIL_FW_VERSION "1.0.0" CACHE STRING "Firmware version X.Y.Z")
set(FORCEHIL_BOARD_ID "0x46480001" CACHE STRING "Board/variant id the boot stage accepts")
set(FORCEHIL_PUBKEY_FILES "" CACHE STRING
    "Ed25519 public key files (hex, ;-separated, at most 4) the boot stage trusts; empty: the TEST key (test builds only)")
set(FORCEHIL_PUBKEY_FILE "" CACHE FILEPATH "one trusted public key (older name; added to FORCEHIL_PUBKEY_FILES)")
option(FORCEHIL_PRODUCTION
  "Production build: no TEST key, TEST secret or test hook; needs FORCEHIL_PUBKEY_FILES" OFF)
option(FORCEHIL_SANITIZE "Build with AddressSanitizer and UBSan (UB fails tests)" OFF)
option(FORCEHIL_FUZZ "Build the libFuzzer harnesses in fuzz/ (needs clang)" OFF)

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
if(FORCEHIL_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FORCEHIL_FUZZ needs clang (cmake -DCMAKE_C_COMPILER=clang)")
  endif()
  # coverage + sanitizers everywhere; only the fuzz targets link libFuzzer's main
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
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
  proto/gen/forcehil_can.c proto/gen/params_table.c proto/gen/e2e_table.c proto/e2e.c
  proto/frames.c proto/params.c proto/core_params.c
  proto/isotp.c proto/uds_server.c)
target_include_directories(fh_proto PUBLIC proto proto/gen common)
target_link_libraries(fh_proto PUBLIC fh_core)
# The generated codec is not ours to fix; keep -Werror but silence its known noise.
set_source_files_properties(proto/gen/forcehil_can.c PROPERTIES COMPILE_OPTIONS "-Wno-unused-function")

# boot: image header, slots, verification, boot decision, UDS programming (no OS)
add_library(fh_boot STATIC boot/boot.c boot/boot_uds.c)
target_include_directories(fh_boot PUBLIC boot common)
target_link_libraries(fh_boot PUBLIC fh_proto)

# libsodium (Ed25519, SHA-256) for the Linux port's boot stage
find_path(SODIUM_INCLUDE_DIR sodium.h)
find_library(SODIUM_LIB sodium)
if(NOT SODIUM_INCLUDE_DIR OR NOT SODIUM_LIB)
  message(FATAL_ERROR "libsodium not found (apt-get install libsodium-dev)")
endif()
include(cmake/trusted_keys.cmake)
if(FORCEHIL_PUBKEY_FILE)
  list(APPEND FORCEHIL_PUBKEY_FILES "${FORCEHIL_PUBKEY_FILE}")
endif()
fh_trusted_keys(${FORCEHIL_PRODUCTION} "${CMAKE_CURRENT_SOURCE_DIR}/.." FH_PUBKEYS FH_N_PUBKEYS)
if(FORCEHIL_PRODUCTION)
  message(STATUS "forcehil: PRODUCTION build, ${FH_N_PUBKEYS} trusted key(s), no test hooks")
  set(FH_BUILD_DEFS FORCEHIL_PRODUCTION=1)
else()
  # the TEST secret of an unprovisioned drive and FORCEHIL_TEST_FAIL_SELFTEST
  set(FH_BUILD_DEFS FORCEHIL_TEST_HOOKS=1)
endif()
add_library(fh_port_linux_boot STATIC port/linux/flash_file.c port/linux/crypto_sodium.c
  port/crypto_sodium_common.c port/linux/boot_stage.c)
target_include_directories(fh_port_linux_boot PUBLIC port/linux ${SODIUM_INCLUDE_DIR})
target_compile_definitions(fh_port_linux_boot PRIVATE FORCEHIL_BOARD_ID=${FORCEHIL_BOARD_ID}u
  "FORCEHIL_PUBKEYS=${FH_PUBKEYS}" FORCEHIL_N_PUBKEYS=${FH_N_PUBKEYS})
target_link_libraries(fh_port_linux_boot PUBLIC fh_boot ${SODIUM_LIB})

# app: drive state machine (talks to hardware only through common/hal.h)
add_library(fh_app STATIC app/drive.c)
target_include_directories(fh_app PUBLIC app common)
target_link_libraries(fh_app PUBLIC fh_proto fh_core)

# software-in-the-loop: the core (+ the SIL plant/drive mirror) as a shared library for
# ctypes (hil/sil.py); compiled from source so that it is position independent
add_library(forcehil_core_shared SHARED sil/sil.c proto/core_params.c
  common/fh_err.c
  core/qfilter.c core/lead_filter.c core/dob.c core/rfob.c core/force_ctrl.c core/core_step.c)
target_include_directories(forcehil_core_shared PRIVATE common core proto proto/gen sil)
set_target_properties(forcehil_core_shared PROPERTIES OUTPUT_NAME forcehil_sil)
if(M_LIB)
  target_link_libraries(forcehil_core_shared PRIVATE ${M_LIB})
endif()

# ports
add_library(fh_port_fake STATIC port/fake/can_fake.c port/fake/flash_fake.c)
target_include_directories(fh_port_fake PUBLIC common port port/fake)
target_link_libraries(fh_port_fake PUBLIC fh_core)

add_executable(forcehil-fw port/linux/main.c port/linux/can_socketcan.c port/linux/clock_linux.c
  port/drive_uds_hooks.c)
target_include_directories(forcehil-fw PRIVATE port port/linux)
target_compile_definitions(forcehil-fw PRIVATE
  FW_VERSION_MAJOR=${FW_VERSION_MAJOR} FW_VERSION_MINOR=${FW_VERSION_MINOR}
  FW_VERSION_PATCH=${FW_VERSION_PATCH} ${FH_BUILD_DEFS})
target_link_libraries(forcehil-fw PRIVATE fh_app fh_port_linux_boot)

# benchmark peer (bench/vm_lockstep.py): the plant's side of the lockstep in C, or a C
# echo drive; a host tool, not firmware
add_executable(lockstep_peer tools/lockstep_peer.c)
target_link_libraries(lockstep_peer PRIVATE fh_proto)

# the lockstep loop's clean path in C for plant_emulator.lockstep (ctypes); bit-identical
# with the Python plant only without contracted multiply-adds
add_library(forcehil_lockstep SHARED tools/lockstep_block.c proto/e2e.c proto/gen/e2e_table.c)
target_include_directories(forcehil_lockstep PRIVATE proto proto/gen)
target_compile_options(forcehil_lockstep PRIVATE -ffp-contract=off)
if(M_LIB)
  target_link_libraries(forcehil_lockstep PRIVATE ${M_LIB})
endif()

# the recorder's bus listener (hil/recorder.py) and its benchmark's paced sender; a host tool
add_executable(can_spool tools/can_spool.c)
target_link_libraries(can_spool PRIVATE fh_proto)

# the trace writer's per-message work (hil/trace/mcapwrite.py, ctypes); a host tool
add_library(forcehil_mcapblock SHARED tools/mcap_block.c)
target_include_directories(forcehil_mcapblock PRIVATE tools)

# tests: not in a production build (they link test keys and test hooks)
if(FORCEHIL_PRODUCTION)
  return()
endif()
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
  FRAMES_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/../protocols/vectors/frames.txt"
  E2E_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/../protocols/vectors/e2e.txt")
fh_test(test_params proto/test/test_params.c fh_proto)
fh_test(test_drive app/test/test_drive.c fh_app fh_port_fake)
target_compile_definitions(test_drive PRIVATE
  FW_VERSION_MAJOR=${FW_VERSION_MAJOR} FW_VERSION_MINOR=${FW_VERSION_MINOR}
  FW_VERSION_PATCH=${FW_VERSION_PATCH})

fh_test(test_isotp proto/test/test_isotp.c fh_proto fh_port_fake)
fh_test(test_uds_server proto/test/test_uds_server.c fh_proto fh_port_fake)
add_library(fh_mcap_block STATIC tools/mcap_block.c)  # the library's code, for its test
target_include_directories(fh_mcap_block PUBLIC tools)
fh_test(test_mcap_block tools/test/test_mcap_block.c fh_mcap_block)
fh_test(test_boot boot/test/test_boot.c fh_boot fh_port_fake fh_port_linux_boot)
target_compile_definitions(test_boot PRIVATE
  SECURITY_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/../protocols/vectors/security.txt"
  TEST_KEYS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../tests/data/keys")

# CLI behaviour without a CAN bus: --help, --version, bad options/parameters, no interface
add_test(NAME test_cli
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/port/linux/test/test_cli.sh $<TARGET_FILE:forcehil-fw>
          ${FORCEHIL_FW_VERSION})

if(FORCEHIL_FUZZ)
  add_subdirectory(fuzz)
endif()
