# The portable unit tests built for the Cortex-M4F and run under QEMU (mps2-an386, a
# Cortex-M4 with the FPU) with semihosting: the same objects as the images (mcu_fw, -O2).
find_program(QEMU_ARM qemu-system-arm REQUIRED)
set(QEMU_RUN ${QEMU_ARM} -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none
    -semihosting-config enable=on,target=native -kernel)
set(TEST_LINK -nostartfiles --specs=nano.specs --specs=rdimon.specs -Wl,--no-warn-rwx-segments
    -T${CMAKE_BINARY_DIR}/qemu.ld)
enable_testing()
# a program for QEMU (semihosting start-up, the tests' heap)
function(fh_mcu_exe name src)
  add_executable(${name} ${src} ${PORT}/startup.c ${CMAKE_CURRENT_SOURCE_DIR}/semihost.c)
  add_dependencies(${name} ld_qemu.ld)
  target_include_directories(${name} PRIVATE ${FW}/test_support ${FW}/port/fake)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE ${TEST_LINK})
endfunction()
# ... run as a test: its exit code is the verdict
function(fh_mcu_test name src)
  fh_mcu_exe(${name} ${src} ${ARGN})
  add_test(NAME mcu_${name} COMMAND ${QEMU_RUN} $<TARGET_FILE:${name}>)
endfunction()

add_library(mcu_fake STATIC ${FW}/port/fake/can_fake.c ${FW}/port/fake/flash_fake.c)
target_include_directories(mcu_fake PUBLIC ${FW}/port/fake)
target_link_libraries(mcu_fake PUBLIC mcu_fw)

fh_mcu_test(test_qfilter ${FW}/core/test/test_qfilter.c mcu_fw)
fh_mcu_test(test_lead_filter ${FW}/core/test/test_lead_filter.c mcu_fw)
fh_mcu_test(test_dob ${FW}/core/test/test_dob.c mcu_fw)
fh_mcu_test(test_rfob ${FW}/core/test/test_rfob.c mcu_fw)
fh_mcu_test(test_closed_loop ${FW}/core/test/test_closed_loop.c mcu_fw)
fh_mcu_test(test_frames ${FW}/proto/test/test_frames.c mcu_fw)
target_compile_definitions(test_frames PRIVATE
  FRAMES_VECTORS_PATH="${REPO}/protocols/vectors/frames.txt"
  E2E_VECTORS_PATH="${REPO}/protocols/vectors/e2e.txt")
fh_mcu_test(test_params ${FW}/proto/test/test_params.c mcu_fw)
fh_mcu_test(test_isotp ${FW}/proto/test/test_isotp.c mcu_fake)
fh_mcu_test(test_uds_server ${FW}/proto/test/test_uds_server.c mcu_fake)
fh_mcu_test(test_drive ${FW}/app/test/test_drive.c mcu_fake)

# the budget check fails the build above a budget: run it on the built application with a
# flash budget it exceeds and expect exit 1 and the message
add_test(NAME mcu_budget_exceeded_fails
  COMMAND sh -c "${FH_PYTHON} ${PORT}/budget.py --elf forcehil-app-a.elf --name app \
    --ci-dir CMakeFiles/forcehil-app-a.elf.dir --ci-dir CMakeFiles/mcu_fw.dir \
    --ci-dir CMakeFiles/mcu_port.dir --ci-dir CMakeFiles/mcu_sodium.dir \
    --size ${CMAKE_SIZE} --objdump ${CMAKE_OBJDUMP} --flash-budget 1024 --ram-budget 16384 \
    --stack-budget 6144 --stack-reserved 6144 --masked-init > budget_fail.txt 2>&1; \
    rc=$?; cat budget_fail.txt; [ $rc -eq 1 ] && \
    grep -q 'BUDGET EXCEEDED (app): flash [0-9]* B over the budget 1024 B' budget_fail.txt"
  WORKING_DIRECTORY ${CMAKE_BINARY_DIR})

# crypto and boot on the target: libsodium and crypto_mcu.c as the images have them
add_library(mcu_test_crypto STATIC ${PORT}/crypto_mcu.c ${FW}/port/crypto_sodium_common.c
  ${CMAKE_CURRENT_SOURCE_DIR}/sodium_test_runtime.c)
target_link_libraries(mcu_test_crypto PUBLIC mcu_fw mcu_sodium)
fh_mcu_test(test_crypto_mcu ${CMAKE_CURRENT_SOURCE_DIR}/test_crypto_mcu.c mcu_test_crypto mcu_fake)
# test_boot: header checks, verdicts and the reset-injection sweep, with crypto_mcu.c
fh_mcu_test(test_boot ${FW}/boot/test/test_boot.c mcu_fake mcu_test_crypto)
target_compile_definitions(test_boot PRIVATE   # read through semihosting, as test_frames
  SECURITY_VECTORS_PATH="${REPO}/protocols/vectors/security.txt"
  TEST_KEYS_DIR="${REPO}/tests/data/keys")

# float32 step responses of the core, target against host (bit for bit)
fh_mcu_exe(step_response ${CMAKE_CURRENT_SOURCE_DIR}/step_response.c mcu_fw)
set(CORE_SRCS ${FW}/common/fh_err.c ${FW}/core/qfilter.c ${FW}/core/lead_filter.c
    ${FW}/core/dob.c ${FW}/core/rfob.c ${FW}/core/force_ctrl.c ${FW}/core/core_step.c)
string(REPLACE ";" " " CORE_SRCS "${CORE_SRCS}")
add_test(NAME mcu_step_response_matches_host
  COMMAND sh -c "cc -std=c99 -O2 -Wall -Wextra -Werror -I${FW}/common -I${FW}/core \
      ${CMAKE_CURRENT_SOURCE_DIR}/step_response.c ${CORE_SRCS} -lm -o step_host && \
    ./step_host > step_host.txt && \
    ${QEMU_ARM} -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
      -semihosting-config enable=on,target=native -kernel $<TARGET_FILE:step_response> \
      > step_target.txt && \
    ${FH_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/compare_step.py step_host.txt step_target.txt"
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# the tick budget: `make mcu-tick` runs it with -icount shift=0 and prints the figures
fh_mcu_exe(tick_bench ${CMAKE_CURRENT_SOURCE_DIR}/tick_bench.c mcu_fake)
target_link_options(tick_bench PRIVATE -u _printf_float)

# the signed MCU image of `make mcu` through this board's boot code (board_boot.c's map)
add_library(mcu_test_board STATIC ${PORT}/board_boot.c)
target_compile_definitions(mcu_test_board PUBLIC BOARD_CONFIG_ONLY FORCEHIL_BOARD_ID=${FH_BOARD_ID}u
  ${FH_KEY_DEFS})
target_link_libraries(mcu_test_board PUBLIC mcu_fw)
fh_mcu_test(test_image_mcu ${CMAKE_CURRENT_SOURCE_DIR}/test_image_mcu.c mcu_test_board
  mcu_fake mcu_test_crypto)
target_compile_definitions(test_image_mcu PRIVATE
  MCU_IMAGE_PATH="${CMAKE_BINARY_DIR}/forcehil-app.img")

# ... and a build configured with a budget the image exceeds fails (a real cmake build)
add_test(NAME mcu_budget_fails_the_build
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/budget_fails_build.sh ${PORT}
          ${CMAKE_CURRENT_BINARY_DIR}/budget_probe ${CMAKE_TOOLCHAIN_FILE} ${FH_PYTHON}
          ${FH_DEPS_DIR})
