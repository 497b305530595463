# The libFuzzer targets (-DDECO_FUZZ=ON, clang only): fuzz_parser for the
# parser and builder, fuzz_whole for the whole path of check and run.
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
  file(GLOB mod_src CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${mod}/*.c
       ${CMAKE_SOURCE_DIR}/src/${mod}/*.cc)
  list(APPEND DECO_FUZZ_SOURCES ${mod_src})
endforeach()
# The single-precision kernels, as the top-level CMakeLists.txt builds them.
add_library(decosim_fuzz_single OBJECT ${DECO_SINGLE_SOURCES})
target_compile_definitions(decosim_fuzz_single PRIVATE DECO_SINGLE)
target_include_directories(decosim_fuzz_single PRIVATE ${CMAKE_SOURCE_DIR}/include
                           ${CMAKE_SOURCE_DIR}/src ${LAPACKE_INCLUDE_DIR} ${KLU_INCLUDE_DIR})
target_link_libraries(decosim_fuzz_single PRIVATE OpenMP::OpenMP_C)
target_compile_options(decosim_fuzz_single PRIVATE ${DECO_FUZZ_FLAGS})
# The live view's page: the top level's table (data, nothing to instrument).
add_library(decosim_fuzzlib STATIC ${DECO_FUZZ_SOURCES} $<TARGET_OBJECTS:decosim_fuzz_single>
            $<TARGET_OBJECTS:decosim_web>)
target_include_directories(decosim_fuzzlib PUBLIC ${CMAKE_SOURCE_DIR}/include
                           PRIVATE ${CMAKE_SOURCE_DIR}/src ${LAPACKE_INCLUDE_DIR} ${KLU_INCLUDE_DIR}
                           ${METIS_INCLUDE_DIR} ${DCONV_INCLUDE_DIR})
target_compile_options(decosim_fuzzlib PRIVATE ${DECO_FUZZ_FLAGS})
target_link_libraries(decosim_fuzzlib PUBLIC PkgConfig::JANSSON PkgConfig::PLPLOT PkgConfig::MHD
                      ${ARPACK_LIB} ${LAPACK_LIB}
                      ${BLAS_LIB} ${M_LIB} ${KLU_LIBS} ${METIS_LIB} ${DCONV_LIB} Threads::Threads
                      OpenMP::OpenMP_C ${SLICOT_LIB} ${LAPACK_LIB} ${BLAS_LIB} ${GFORTRAN_LIB})
if(MPI_C_FOUND)
  target_link_libraries(decosim_fuzzlib PUBLIC MPI::MPI_C)
  target_compile_definitions(decosim_fuzzlib PUBLIC DECO_HAVE_MPI)
endif()

add_executable(fuzz_parser fuzz_parser.c)
target_compile_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
target_link_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_parser PRIVATE decosim_fuzzlib)

# The whole path: load, assemble, check's analysis, a bounded run.
add_executable(fuzz_whole fuzz_whole.c)
target_compile_options(fuzz_whole PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
target_link_options(fuzz_whole PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_whole PRIVATE decosim_fuzzlib)
