cmake_minimum_required(VERSION 3.18)
project(decosim VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(DECO_WERROR "Treat warnings as errors" OFF)
option(DECO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DECO_FUZZ "Build the libFuzzer parser target (clang only)" OFF)

# Strict warnings; one contraction setting everywhere so that every backend
# computes the same bits; never fast-math.
set(DECO_WARN -Wall -Wextra -Wpedantic -Wshadow -Wconversion
    $<$<COMPILE_LANGUAGE:C>:-Wstrict-prototypes> $<$<COMPILE_LANGUAGE:C>:-Wmissing-prototypes>
    -Wno-sign-conversion)
# C++ only for the one shim over libdouble-conversion (src/core/dtoa.cc).
set(CMAKE_CXX_STANDARD 11)
set(CMAKE_CXX_EXTENSIONS OFF)
add_compile_options(${DECO_WARN} -ffp-contract=off -fno-fast-math)
add_compile_definitions(_POSIX_C_SOURCE=200809L DECO_VERSION="${PROJECT_VERSION}")
if(DECO_WERROR)
  add_compile_options(-Werror)
endif()
if(DECO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
# PLplot with its cairo drivers: the figures (src/observe/plot.c).
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
# libmicrohttpd: the live view's server (src/observe/live_serve.c).
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd)
find_path(LAPACKE_INCLUDE_DIR lapack.h PATHS /usr/include /usr/include/x86_64-linux-gnu)
find_library(LAPACK_LIB NAMES lapack REQUIRED)
find_library(BLAS_LIB NAMES blas openblas REQUIRED)
find_library(ARPACK_LIB NAMES arpack REQUIRED)
# METIS: the partition stage splits `decompose`d blocks (src/partition/split.c).
find_path(METIS_INCLUDE_DIR metis.h REQUIRED)
find_library(METIS_LIB metis REQUIRED)
# SuiteSparse KLU: the sparse LU of the implicit methods (src/integrate/linsolve_klu.c).
find_path(KLU_INCLUDE_DIR klu.h PATHS /usr/include/suitesparse REQUIRED)
set(KLU_LIBS)
foreach(lib klu amd colamd btf suitesparseconfig)
  find_library(KLU_${lib}_LIB NAMES ${lib} REQUIRED)
  list(APPEND KLU_LIBS ${KLU_${lib}_LIB})
endforeach()
find_library(M_LIB m)
# double-conversion: the digits of the CSV's and JSON's numbers (src/core/dtoa.cc).
find_path(DCONV_INCLUDE_DIR double-conversion/double-conversion.h REQUIRED)
find_library(DCONV_LIB double-conversion REQUIRED)
# SLICOT, the library Octave's control package uses: minimal realisations
# (TB01PD) and transmission zeros (AB08ND) in src/analysis/slicot.c.  Debian
# ships it static and in Fortran, so gfortran's runtime is linked by hand.
find_library(SLICOT_LIB NAMES libslicot.a slicot REQUIRED)
find_library(GFORTRAN_LIB NAMES gfortran libgfortran.so.5 REQUIRED)
# The estimate and single-precision comparison runs take turns with the main
# run on a second thread (src/experiment/companion.c).
set(THREADS_PREFER_PTHREAD_FLAG ON)
find_package(Threads REQUIRED)
# The openmp backend, and the element-wise loops of the integration kernels
# over its threads (src/integrate/stepper_impl.h, DECO_PAR).
find_package(OpenMP REQUIRED COMPONENTS C)
# The mpi and hybrid backends, when Open MPI is there (libopenmpi-dev); the
# build without it still has serial and openmp.
find_package(MPI COMPONENTS C)

# The library: every module under src/, in pipeline order.
set(DECO_MODULES core model signal analysis integrate partition exec observe experiment lang)
set(DECO_SOURCES)
foreach(mod ${DECO_MODULES})
  file(GLOB mod_src CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${mod}/*.c
       ${CMAKE_SOURCE_DIR}/src/${mod}/*.cc)
  list(APPEND DECO_SOURCES ${mod_src})
endforeach()
# The integration kernels in single precision: the same sources compiled a
# second time with DECO_SINGLE (src/integrate/real.h says how).
set(DECO_TWICE field rk dopri5 implicit linsolve_dense multistep exact series taylor chebyshev
    driver control registry linsolve_klu)
set(DECO_SINGLE_SOURCES)
foreach(f ${DECO_TWICE})
  if(EXISTS ${CMAKE_SOURCE_DIR}/src/integrate/${f}.c)
    list(APPEND DECO_SINGLE_SOURCES ${CMAKE_SOURCE_DIR}/src/integrate/${f}.c)
  endif()
endforeach()
add_library(decosim_single OBJECT ${DECO_SINGLE_SOURCES})
target_compile_definitions(decosim_single PRIVATE DECO_SINGLE)
target_link_libraries(decosim_single PRIVATE OpenMP::OpenMP_C)
target_include_directories(decosim_single PRIVATE ${CMAKE_SOURCE_DIR}/include
                           ${CMAKE_SOURCE_DIR}/src ${LAPACKE_INCLUDE_DIR} ${KLU_INCLUDE_DIR})
# The live view's page, embedded into the binary (no network, no files beside
# it): web/ and uPlot from npm (web/package-lock.json pins it), turned into a
# C table by cmake/embed.cmake.
set(DECO_WEB ${CMAKE_SOURCE_DIR}/web)
set(DECO_UPLOT ${DECO_WEB}/node_modules/uplot)
if(NOT EXISTS ${DECO_UPLOT}/dist/uPlot.iife.min.js)
  message(FATAL_ERROR "uPlot is missing (${DECO_UPLOT}): the live view's page needs it. "
                      "Run `npm ci --prefix web` (or `sh scripts/install-deps.sh`) first.")
endif()
set(DECO_WEB_ASSETS live.html=${DECO_WEB}/live.html live.js=${DECO_WEB}/live.js
    live.css=${DECO_WEB}/live.css uPlot.iife.min.js=${DECO_UPLOT}/dist/uPlot.iife.min.js
    uPlot.min.css=${DECO_UPLOT}/dist/uPlot.min.css uPlot-LICENSE=${DECO_UPLOT}/LICENSE)
set(DECO_WEB_FILES)
foreach(pair ${DECO_WEB_ASSETS})
  string(REGEX REPLACE "^[^=]*=" "" f ${pair})
  list(APPEND DECO_WEB_FILES ${f})
endforeach()
set(DECO_WEB_C ${CMAKE_BINARY_DIR}/generated/web_assets.c)
# "|" between the pairs: a list's ";" would split the command's argument.
string(REPLACE ";" "|" DECO_WEB_ARG "${DECO_WEB_ASSETS}")
add_custom_command(OUTPUT ${DECO_WEB_C}
                   COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/generated
                   COMMAND ${CMAKE_COMMAND} -DOUT=${DECO_WEB_C} "-DASSETS=${DECO_WEB_ARG}"
                           -P ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
                   DEPENDS ${DECO_WEB_FILES} ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
                   COMMENT "Embedding the live view's page" VERBATIM)
add_library(decosim_web OBJECT ${DECO_WEB_C})
target_include_directories(decosim_web PRIVATE ${CMAKE_SOURCE_DIR}/src)
add_library(decosim STATIC ${DECO_SOURCES} $<TARGET_OBJECTS:decosim_single>
            $<TARGET_OBJECTS:decosim_web>)
target_include_directories(decosim PUBLIC ${CMAKE_SOURCE_DIR}/include
                           PRIVATE ${CMAKE_SOURCE_DIR}/src ${LAPACKE_INCLUDE_DIR} ${KLU_INCLUDE_DIR})
target_link_libraries(decosim PUBLIC PkgConfig::JANSSON PkgConfig::PLPLOT PkgConfig::MHD
                      ${ARPACK_LIB} ${LAPACK_LIB} ${BLAS_LIB} ${M_LIB}
                      ${KLU_LIBS} Threads::Threads OpenMP::OpenMP_C)
target_include_directories(decosim PRIVATE ${METIS_INCLUDE_DIR} ${DCONV_INCLUDE_DIR})
target_link_libraries(decosim PUBLIC ${METIS_LIB} ${DCONV_LIB})
target_link_libraries(decosim PUBLIC ${SLICOT_LIB} ${LAPACK_LIB} ${BLAS_LIB} ${GFORTRAN_LIB})

file(GLOB DECO_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cli/*.c)
add_executable(decosim_cli ${DECO_CLI_SOURCES})
set_target_properties(decosim_cli PROPERTIES OUTPUT_NAME decosim)
target_include_directories(decosim_cli PRIVATE ${CMAKE_SOURCE_DIR}/cli)
target_link_libraries(decosim_cli PRIVATE decosim)
if(MPI_C_FOUND)
  target_link_libraries(decosim PUBLIC MPI::MPI_C)
  target_compile_definitions(decosim PUBLIC DECO_HAVE_MPI)
endif()

enable_testing()
add_subdirectory(tests)
include(cmake/install.cmake)
add_subdirectory(bench)
