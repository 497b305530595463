# Unit and conformance tests: one cmocka binary per file, registered with ctest.
find_program(DECO_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT DECO_PYTHON)
  find_program(DECO_PYTHON NAMES python3 REQUIRED)
endif()

file(GLOB DECO_UNIT_TESTS CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.c
     ${CMAKE_CURRENT_SOURCE_DIR}/conformance/test_*.c)
foreach(src ${DECO_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit
                             ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE decosim PkgConfig::CMOCKA)
  target_compile_definitions(${name} PRIVATE
    DECO_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
    DECO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 300)
endforeach()
# A degree-1000 realisation: one BLAS thread, which spins less on a busy machine
# (12.8 s against 6.4 s in the sanitizer build).
set_tests_properties(test_pole_bounds PROPERTIES ENVIRONMENT OPENBLAS_NUM_THREADS=1)

# Script-driven tests of the decosim command (errors, golden examples, layering,
# the user docs).
set(DECO_BIN $<TARGET_FILE:decosim_cli>)
file(GLOB DECO_CLI_SCRIPTS CONFIGURE_DEPENDS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}
     ${CMAKE_CURRENT_SOURCE_DIR}/cli/run_*.py)
foreach(script errors/run_errors.py golden/run_golden.py check_layering.py check_docs.py
               ${DECO_CLI_SCRIPTS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${script})
    get_filename_component(name ${script} NAME_WE)
    add_test(NAME ${name}
             COMMAND ${DECO_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${script}
                     --decosim ${DECO_BIN} --source ${CMAKE_SOURCE_DIR})
    set_tests_properties(${name} PROPERTIES TIMEOUT 600)
  endif()
endforeach()

# The sanitizer build compares the small models' bits; the METIS chain runs
# in Release (tests/cli/run_backends.py).
if(DECO_SANITIZE AND TEST run_backends)
  set_tests_properties(run_backends PROPERTIES ENVIRONMENT DECO_SANITIZED=1)
endif()

# The whole-path fuzz target (tests/fuzz/fuzz_whole.c) as a plain program, run
# over the committed corpus and the examples, so that what the fuzzer found
# stays fixed (under the sanitizers in the ASan build).
add_executable(whole_replay fuzz/fuzz_whole.c)
target_compile_definitions(whole_replay PRIVATE DECO_FUZZ_MAIN)
target_link_libraries(whole_replay PRIVATE decosim)
file(GLOB DECO_FUZZ_INPUTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/*
     ${CMAKE_SOURCE_DIR}/examples/*.deco)
add_test(NAME fuzz_whole_replay COMMAND whole_replay ${DECO_FUZZ_INPUTS})
set_tests_properties(fuzz_whole_replay PROPERTIES TIMEOUT 600)

if(DECO_FUZZ)
  add_subdirectory(fuzz)
endif()

# make install (cmake/install.cmake): this build installed into temporary prefixes,
# a user's program built with pkg-config against it, the man page rendered, an
# installed example run.  A sanitized library needs the sanitizers at link time.
set(DECO_INSTALL_CFLAGS "")
if(DECO_SANITIZE)
  set(DECO_INSTALL_CFLAGS "-fsanitize=address,undefined")
endif()
add_test(NAME run_install
         COMMAND ${DECO_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/install/run_install.py
                 --decosim ${DECO_BIN} --source ${CMAKE_SOURCE_DIR} --build ${CMAKE_BINARY_DIR}
                 --cmake ${CMAKE_COMMAND} --cc ${CMAKE_C_COMPILER} --cflags=${DECO_INSTALL_CFLAGS})
set_tests_properties(run_install PROPERTIES TIMEOUT 120)
