# libFuzzer harnesses (FORCEHIL_FUZZ=ON, clang). Run: fuzz/run.sh (make fuzz-smoke, make fuzz).
function(fh_fuzz name)
  add_executable(${name} ${name}.c)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

fh_fuzz(fuzz_drive_frames fh_app fh_port_fake)
fh_fuzz(fuzz_isotp fh_proto fh_port_fake)
fh_fuzz(fuzz_uds fh_app fh_boot fh_port_fake)
fh_fuzz(fuzz_image_header fh_boot fh_port_fake)
