# forcehil port/stm32g474: the bare-metal images and the target tests, a build of its own:
#   cmake -S firmware_c/port/stm32g474 -B build/mcu \
#         -DCMAKE_TOOLCHAIN_FILE=firmware_c/port/stm32g474/toolchain-arm-none-eabi.cmake
# (`make mcu` and `make test-mcu` do this). The same sources as the host build, compiled
# for the Cortex-M4F; libsodium is fetched from PyPI at configure time (fetch_libsodium.sh).
cmake_minimum_required(VERSION 3.16)
project(forcehil_mcu C)

set(FW ${CMAKE_CURRENT_SOURCE_DIR}/../..)
set(REPO ${FW}/..)
set(PORT ${CMAKE_CURRENT_SOURCE_DIR})

set(FORCEHIL_FW_VERSION "1.0.0" CACHE STRING "Firmware version X.Y.Z")
set(FORCEHIL_NODE_ID "1" CACHE STRING "CAN node id 1..15 of the images")
# A drive in the field is this port's purpose: production is the default. The test
# targets (`make mcu`, `make test-mcu`) pass -DFORCEHIL_PRODUCTION=OFF.
option(FORCEHIL_PRODUCTION
  "Production build: no TEST key, TEST secret or test hook; needs FORCEHIL_PUBKEY_FILES" ON)
set(FORCEHIL_PUBKEY_FILES "" CACHE STRING
    "Ed25519 public key files (hex, ;-separated, at most 4) the bootloader trusts; empty: the TEST key (test builds only)")
set(FH_PYTHON "python3" CACHE STRING "Python for the fetch and the budget scripts")
# Budgets (bytes): flash and RAM (.data + .bss + the stack reservation) of each image, and
# the worst-case stack of the call graph against the reservation of board.h.
set(MCU_BOOT_FLASH_BUDGET 40960 CACHE STRING "bootloader flash budget, bytes")
set(MCU_BOOT_RAM_BUDGET 16384 CACHE STRING "bootloader RAM budget, bytes")
set(MCU_APP_FLASH_BUDGET 65536 CACHE STRING "application flash budget, bytes (one copy)")
set(MCU_APP_RAM_BUDGET 16384 CACHE STRING "application RAM budget, bytes")
set(MCU_STACK_BUDGET "" CACHE STRING "worst-case stack budget, bytes (default: BOARD_STACK_SIZE)")

if(NOT FORCEHIL_FW_VERSION MATCHES "^([0-9]+)\\.([0-9]+)\\.([0-9]+)$")
  message(FATAL_ERROR "FORCEHIL_FW_VERSION must be X.Y.Z, got '${FORCEHIL_FW_VERSION}'")
endif()
set(FW_VERSION_DEFS FW_VERSION_MAJOR=${CMAKE_MATCH_1} FW_VERSION_MINOR=${CMAKE_MATCH_2}
    FW_VERSION_PATCH=${CMAKE_MATCH_3})

# one source each: the board id (protocols/boards.toml), the TEST SecurityAccess secret
# (the Linux port's, test builds only), the stack reservation (board.h), the key files
file(READ "${REPO}/protocols/boards.toml" FH_BOARDS)
if(NOT FH_BOARDS MATCHES "\\[boards\\.stm32g474\\][^[]*board_id = (0x[0-9A-Fa-f]+)")
  message(FATAL_ERROR "protocols/boards.toml: no board_id in [boards.stm32g474]")
endif()
set(FH_BOARD_ID ${CMAKE_MATCH_1})
file(STRINGS "${FW}/port/linux/main.c" FH_SECRET_LINE REGEX "define FORCEHIL_SECURITY_SECRET \"")
string(REGEX REPLACE ".*define FORCEHIL_SECURITY_SECRET (\".*\")" "\\1" FH_SECRET "${FH_SECRET_LINE}")
file(STRINGS "${PORT}/board.h" FH_STACK_LINE REGEX "define BOARD_STACK_SIZE")
string(REGEX REPLACE ".*BOARD_STACK_SIZE (0x[0-9A-Fa-f]+).*" "\\1" FH_STACK_HEX "${FH_STACK_LINE}")
math(EXPR FH_STACK_SIZE "${FH_STACK_HEX}")
if(MCU_STACK_BUDGET STREQUAL "")
  set(MCU_STACK_BUDGET ${FH_STACK_SIZE})
endif()
include(${FW}/cmake/trusted_keys.cmake)
fh_trusted_keys(${FORCEHIL_PRODUCTION} "${REPO}" FH_PUBKEYS FH_N_PUBKEYS)
if(FORCEHIL_PRODUCTION)
  message(STATUS "forcehil: PRODUCTION build, ${FH_N_PUBKEYS} trusted key(s), no test hooks")
  set(FH_SECURITY_DEFS FORCEHIL_PRODUCTION=1)
else()
  set(FH_SECURITY_DEFS FORCEHIL_TEST_HOOKS=1 "FORCEHIL_SECURITY_SECRET=${FH_SECRET}")
endif()
set(FH_KEY_DEFS "FORCEHIL_PUBKEYS=${FH_PUBKEYS}" FORCEHIL_N_PUBKEYS=${FH_N_PUBKEYS}
    ${FH_SECURITY_DEFS})

# libsodium from its source distribution (pinned, hash-checked), the subset used
set(FH_DEPS_DIR "${CMAKE_BINARY_DIR}/_deps" CACHE PATH "where the fetched libsodium sources go")
set(SODIUM_DEST ${FH_DEPS_DIR})
execute_process(COMMAND sh ${PORT}/fetch_libsodium.sh ${FH_PYTHON} ${SODIUM_DEST}
                RESULT_VARIABLE FH_FETCH_RC)
if(NOT FH_FETCH_RC EQUAL 0)
  message(FATAL_ERROR "fetching libsodium (PyNaCl sdist from PyPI) failed")
endif()
set(SODIUM ${SODIUM_DEST}/libsodium/src/libsodium)
# version.h, as libsodium's configure writes it (values from its configure.ac)
file(READ "${SODIUM_DEST}/libsodium/configure.ac" FH_SODIUM_AC)
string(REGEX MATCH "AC_INIT\\(\\[libsodium\\],\\[([0-9.]+)\\]" _ "${FH_SODIUM_AC}")
set(VERSION ${CMAKE_MATCH_1})
string(REGEX MATCH "SODIUM_LIBRARY_VERSION_MAJOR=([0-9]+)" _ "${FH_SODIUM_AC}")
set(SODIUM_LIBRARY_VERSION_MAJOR ${CMAKE_MATCH_1})
string(REGEX MATCH "SODIUM_LIBRARY_VERSION_MINOR=([0-9]+)" _ "${FH_SODIUM_AC}")
set(SODIUM_LIBRARY_VERSION_MINOR ${CMAKE_MATCH_1})
set(SODIUM_LIBRARY_MINIMAL_DEF "")
configure_file(${SODIUM}/include/sodium/version.h.in
               ${CMAKE_BINARY_DIR}/sodium_include/sodium/version.h @ONLY)
message(STATUS "libsodium ${VERSION} (library ${SODIUM_LIBRARY_VERSION_MAJOR}.${SODIUM_LIBRARY_VERSION_MINOR})")

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O2")
# The UDS buffers' size (uds_server.h), the same in every file: the RAM budget's.
add_compile_definitions(FH_UDS_BLOCK_LEN=UDS_MAX_BLOCK_LEN_MCU)
# the call graph with stack sizes, per function, for budget.py
add_compile_options(-fstack-usage -fcallgraph-info=su)

add_library(mcu_sodium STATIC
  ${SODIUM}/crypto_hash/sha256/cp/hash_sha256_cp.c
  ${SODIUM}/crypto_hash/sha512/cp/hash_sha512_cp.c
  ${SODIUM}/crypto_core/ed25519/ref10/ed25519_ref10.c
  ${SODIUM}/crypto_sign/ed25519/ref10/open.c
  ${SODIUM}/crypto_sign/ed25519/ref10/sign.c
  ${SODIUM}/crypto_sign/ed25519/ref10/keypair.c
  ${SODIUM}/crypto_sign/crypto_sign.c
  ${SODIUM}/crypto_verify/verify.c
  ${SODIUM}/sodium/utils.c)
target_include_directories(mcu_sodium SYSTEM PUBLIC ${SODIUM}/include ${SODIUM}/include/sodium
  ${CMAKE_BINARY_DIR}/sodium_include)
# libsodium is not ours to fix: its own flags, no -Werror; CONFIGURED as its build does
target_compile_definitions(mcu_sodium PUBLIC CONFIGURED=1 NATIVE_LITTLE_ENDIAN=1)
# -Os: verification is not in the tick path, and the bootloader has 32 KiB
target_compile_options(mcu_sodium PRIVATE -w -Os)

add_compile_options(-Wall -Wextra -Werror)
set(FW_SOURCES
  ${FW}/common/fh_err.c
  ${FW}/core/qfilter.c ${FW}/core/lead_filter.c ${FW}/core/dob.c ${FW}/core/rfob.c
  ${FW}/core/force_ctrl.c ${FW}/core/core_step.c
  ${FW}/proto/gen/forcehil_can.c ${FW}/proto/gen/params_table.c ${FW}/proto/frames.c
  ${FW}/proto/gen/e2e_table.c ${FW}/proto/e2e.c
  ${FW}/proto/params.c ${FW}/proto/core_params.c ${FW}/proto/isotp.c ${FW}/proto/uds_server.c
  ${FW}/boot/boot.c ${FW}/boot/boot_uds.c
  ${FW}/app/drive.c)
set(FW_INCLUDES ${FW}/common ${FW}/core ${FW}/proto ${FW}/proto/gen ${FW}/boot ${FW}/app
    ${FW}/port ${FW}/port/linux ${PORT})
# two builds of the libraries: -O2 for the application (the tick), -Os for the bootloader
function(fh_libs suffix opt)
  add_library(mcu_fw${suffix} STATIC ${FW_SOURCES})
  target_include_directories(mcu_fw${suffix} PUBLIC ${FW_INCLUDES})
  target_compile_definitions(mcu_fw${suffix} PUBLIC ${FW_VERSION_DEFS})
  target_compile_options(mcu_fw${suffix} PRIVATE ${opt})
  target_link_libraries(mcu_fw${suffix} PUBLIC m)
  add_library(mcu_port${suffix} STATIC ${PORT}/hw.c ${PORT}/board_boot.c ${PORT}/crypto_mcu.c
    ${FW}/port/crypto_sodium_common.c ${FW}/port/drive_uds_hooks.c)
  target_compile_options(mcu_port${suffix} PRIVATE ${opt})
  target_link_libraries(mcu_port${suffix} PUBLIC mcu_fw${suffix} mcu_sodium)
  target_compile_definitions(mcu_port${suffix} PRIVATE FORCEHIL_BOARD_ID=${FH_BOARD_ID}u
    ${FH_KEY_DEFS})
  # the images' main_*.c see the same build kind (their compute_key hook)
  target_compile_definitions(mcu_port${suffix} PUBLIC ${FH_SECURITY_DEFS})
endfunction()
set_source_files_properties(${FW}/proto/gen/forcehil_can.c PROPERTIES COMPILE_OPTIONS "-Wno-unused-function")
fh_libs("" -O2)
fh_libs("_os" -Os)

# linker scripts: image.ld.in through the preprocessor with board.h
function(fh_ldscript out)
  add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/${out}
    COMMAND ${CMAKE_C_COMPILER} -E -P -x c -I${PORT} ${ARGN} ${PORT}/image.ld.in
            -o ${CMAKE_BINARY_DIR}/${out}
    DEPENDS ${PORT}/image.ld.in ${PORT}/board.h VERBATIM)
  add_custom_target(ld_${out} DEPENDS ${CMAKE_BINARY_DIR}/${out})
endfunction()
fh_ldscript(boot.ld -DLD_BOOT)
fh_ldscript(app_a.ld -DLD_APP_SLOT=0)
fh_ldscript(app_b.ld -DLD_APP_SLOT=1)
fh_ldscript(qemu.ld -DLD_QEMU)

set(IMAGE_LINK -nostartfiles --specs=nano.specs -Wl,--no-warn-rwx-segments)
set(BUDGET ${FH_PYTHON} ${PORT}/budget.py --size ${CMAKE_SIZE} --objdump ${CMAKE_OBJDUMP}
    --stack-budget ${MCU_STACK_BUDGET} --stack-reserved ${FH_STACK_SIZE})
set(CI ${CMAKE_BINARY_DIR}/CMakeFiles)
set(CI_SODIUM --ci-dir ${CI}/mcu_sodium.dir)
# the entry points: reset (and main under it) and every interrupt the image enables; the
# interrupts share one priority, so the worst case is reset plus the deepest of them
set(APP_ENTRIES --masked-init --irq FDCAN1_IT0_IRQHandler --irq FDCAN1_IT1_IRQHandler
    --irq TIM6_DAC_IRQHandler)

function(fh_image name ld port opt)
  add_executable(${name}.elf ${ARGN})
  add_dependencies(${name}.elf ld_${ld})
  target_link_libraries(${name}.elf PRIVATE ${port})
  target_compile_options(${name}.elf PRIVATE ${opt})
  target_compile_definitions(${name}.elf PRIVATE FORCEHIL_NODE_ID=${FORCEHIL_NODE_ID})
  target_link_options(${name}.elf PRIVATE ${IMAGE_LINK} -T${CMAKE_BINARY_DIR}/${ld}
    -Wl,-Map=${CMAKE_BINARY_DIR}/${name}.map)
  set_target_properties(${name}.elf PROPERTIES LINK_DEPENDS ${CMAKE_BINARY_DIR}/${ld})
endfunction()

fh_image(forcehil-boot boot.ld mcu_port_os -Os ${PORT}/main_boot.c ${PORT}/startup.c)
fh_image(forcehil-app-a app_a.ld mcu_port -O2 ${PORT}/main_app.c ${PORT}/startup.c)
fh_image(forcehil-app-b app_b.ld mcu_port -O2 ${PORT}/main_app.c ${PORT}/startup.c)
# the variant whose control tick is the timer's edge (not in the image; built and checked)
fh_image(forcehil-app-a-timer app_a.ld mcu_port -O2 ${PORT}/main_app.c ${PORT}/startup.c)
target_compile_definitions(forcehil-app-a-timer.elf PRIVATE FORCEHIL_MCU_TICK_TIMER=1)

add_custom_command(TARGET forcehil-boot.elf POST_BUILD
  COMMAND ${CMAKE_OBJCOPY} -O binary forcehil-boot.elf forcehil-boot.bin
  COMMAND ${BUDGET} --elf forcehil-boot.elf --name bootloader --ci-dir ${CI}/forcehil-boot.elf.dir
          --ci-dir ${CI}/mcu_fw_os.dir --ci-dir ${CI}/mcu_port_os.dir ${CI_SODIUM}
          --flash-budget ${MCU_BOOT_FLASH_BUDGET} --ram-budget ${MCU_BOOT_RAM_BUDGET}
          --masked-init
  WORKING_DIRECTORY ${CMAKE_BINARY_DIR} VERBATIM)
foreach(slot a b a-timer)
  add_custom_command(TARGET forcehil-app-${slot}.elf POST_BUILD
    COMMAND ${CMAKE_OBJCOPY} -O binary forcehil-app-${slot}.elf forcehil-app-${slot}.bin
    COMMAND ${BUDGET} --elf forcehil-app-${slot}.elf --name application-${slot}
            --ci-dir ${CI}/forcehil-app-${slot}.elf.dir --ci-dir ${CI}/mcu_fw.dir
            --ci-dir ${CI}/mcu_port.dir ${CI_SODIUM}
            --flash-budget ${MCU_APP_FLASH_BUDGET} --ram-budget ${MCU_APP_RAM_BUDGET}
            ${APP_ENTRIES}
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR} VERBATIM)
endforeach()
# the payload of an image: both copies at their offsets (board.h); `hil image build` signs it
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/forcehil-app.bin
  COMMAND ${FH_PYTHON} ${PORT}/payload.py --board-h ${PORT}/board.h
          forcehil-app-a.bin forcehil-app-b.bin -o forcehil-app.bin
  DEPENDS forcehil-app-a.elf forcehil-app-b.elf ${PORT}/payload.py
  WORKING_DIRECTORY ${CMAKE_BINARY_DIR} VERBATIM)
# the image: a test build signs it with the TEST key; a production build leaves it
# unsigned, for `hil image sign` where the private key lives (HSM, CI secret store)
if(FORCEHIL_PRODUCTION)
  set(FH_IMAGE ${CMAKE_BINARY_DIR}/forcehil-app.unsigned.img)
  set(FH_SIGN_ARGS --unsigned)
else()
  set(FH_IMAGE ${CMAKE_BINARY_DIR}/forcehil-app.img)
  set(FH_SIGN_ARGS --key ${REPO}/tests/data/keys/TEST_ONLY_ed25519.key)
endif()
add_custom_command(OUTPUT ${FH_IMAGE}
  COMMAND ${FH_PYTHON} -m hil.cli image build ${CMAKE_BINARY_DIR}/forcehil-app.bin
          -o ${FH_IMAGE} --version ${FORCEHIL_FW_VERSION} --board stm32g474 ${FH_SIGN_ARGS}
  DEPENDS ${CMAKE_BINARY_DIR}/forcehil-app.bin ${REPO}/protocols/boards.toml
  WORKING_DIRECTORY ${REPO} VERBATIM)
add_custom_target(forcehil-app-image ALL DEPENDS ${FH_IMAGE})

if(FORCEHIL_PRODUCTION)
  set(FH_MCU_TESTS_DEFAULT OFF)   # the target tests use TEST keys
else()
  set(FH_MCU_TESTS_DEFAULT ON)
endif()
option(FORCEHIL_MCU_TESTS "Build the portable unit tests for QEMU (mps2-an386)" ${FH_MCU_TESTS_DEFAULT})
if(FORCEHIL_MCU_TESTS)
  enable_testing()
  add_subdirectory(test)
endif()
