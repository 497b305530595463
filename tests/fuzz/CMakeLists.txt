# The libFuzzer target for the parser and builder (-DDECO_FUZZ=ON, clang only).
# The library is rebuilt here with coverage instrumentation and the
# sanitizers, as a separate target, so the normal targets are unchanged.
if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
  message(WARNING "DECO_FUZZ needs clang (configure with -DCMAKE_C_COMPILER=clang); "
                  "the fuzz target is not built")
  return()
endif()

set(DECO_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer -g -O1)
set(DECO_FUZZ_SOURCES)
foreach(mod ${DECO_MODULES})
  file(GLOB mod_src CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${mod}/*.c)
  list(APPEND DECO_FUZZ_SOURCES ${mod_src})
endforeach()
add_library(decosim_fuzzlib STATIC ${DECO_FUZZ_SOURCES})
target_include_directories(decosim_fuzzlib PUBLIC ${CMAKE_SOURCE_DIR}/include
                           PRIVATE ${CMAKE_SOURCE_DIR}/src ${LAPACKE_INCLUDE_DIR})
target_compile_options(decosim_fuzzlib PRIVATE ${DECO_FUZZ_FLAGS})
target_link_libraries(decosim_fuzzlib PUBLIC PkgConfig::JANSSON ${LAPACK_LIB} ${BLAS_LIB} ${M_LIB})

add_executable(fuzz_parser fuzz_parser.c)
target_compile_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
target_link_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_parser PRIVATE decosim_fuzzlib)
