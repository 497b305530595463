# The installed files (make install, or `cmake --install BUILD [--prefix P]`;
# DESTDIR is honoured for staging, as a Debian package build does):
#
#   bin/decosim                          the command
#   lib/libdecosim.a                     the library (decosim_single and decosim_web folded in)
#   lib/pkgconfig/decosim.pc             its flags for pkg-config
#   include/decosim/*.h                  the public headers
#   share/man/man1/decosim.1             the manual page
#   share/decosim/examples/              the examples and the data files they read
#   share/doc/decosim/                   README.md, and uPlot's licence (the live view's page,
#                                        uPlot included, is embedded in the binary)
#
# lib is CMAKE_INSTALL_LIBDIR (lib/x86_64-linux-gnu when configured with the prefix /usr).
include(GNUInstallDirs)

install(TARGETS decosim_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS decosim ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${CMAKE_SOURCE_DIR}/include/decosim
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(FILES ${CMAKE_SOURCE_DIR}/man/decosim.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
# Each example with what it reads: table_input.deco reads data/profile.csv relative to
# itself, so the tree is kept.
install(DIRECTORY ${CMAKE_SOURCE_DIR}/examples/
        DESTINATION ${CMAKE_INSTALL_DATADIR}/decosim/examples
        FILES_MATCHING PATTERN "*.deco" PATTERN "*.csv" PATTERN "*.mtx")
install(FILES ${CMAKE_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
if(EXISTS ${CMAKE_SOURCE_DIR}/LICENSE)
  install(FILES ${CMAKE_SOURCE_DIR}/LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR})
endif()
install(FILES ${DECO_UPLOT}/LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR} RENAME uPlot-LICENSE)

# ---- decosim.pc ----
# libdecosim is an archive and nothing else, so whatever it links against is needed
# by every program that links it: not private, as a shared library's dependencies
# are.  Libs therefore lists the whole line, in link order (libslicot.a before
# LAPACK, BLAS and gfortran's runtime, which it calls), and a plain
# `pkg-config --cflags --libs decosim` links against Debian's shared libraries.
# Requires.private names the dependencies pkg-config knows, so that `--static` adds
# what their own static archives need, for a fully static program (their -dev
# packages' static dependencies must then be installed too: libmicrohttpd's
# libunistring, for one).
#
# A library found as a full path becomes -lNAME when it is libNAME.so (with -LDIR when
# DIR is not one the compiler searches anyway); any other (libslicot.a,
# libgfortran.so.5 with no libgfortran.so beside it) stays a full path, which the
# linker takes as it is.
function(deco_pc_flags out)
  set(flags)
  foreach(lib ${ARGN})
    if(lib MATCHES "^-")
      list(APPEND flags ${lib})
    elseif(IS_ABSOLUTE ${lib})
      get_filename_component(dir ${lib} DIRECTORY)
      get_filename_component(file ${lib} NAME)
      if(file MATCHES "^lib(.+)\\.so$")
        if(NOT dir IN_LIST CMAKE_C_IMPLICIT_LINK_DIRECTORIES)
          list(APPEND flags -L${dir})
        endif()
        list(APPEND flags -l${CMAKE_MATCH_1})
      else()
        list(APPEND flags ${lib})
      endif()
    else()
      list(APPEND flags -l${lib})
    endif()
  endforeach()
  list(REMOVE_DUPLICATES flags)
  string(REPLACE ";" " " flags "${flags}")
  set(${out} "${flags}" PARENT_SCOPE)
endfunction()

set(DECO_PC_REQUIRES_PRIVATE "jansson plplot libmicrohttpd")
set(deco_pc_libs ${SLICOT_LIB} ${ARPACK_LIB} ${LAPACK_LIB} ${BLAS_LIB} ${KLU_LIBS} ${METIS_LIB}
    ${DCONV_LIB} ${JANSSON_LINK_LIBRARIES} ${PLPLOT_LINK_LIBRARIES} ${MHD_LINK_LIBRARIES})
if(MPI_C_FOUND)
  list(APPEND deco_pc_libs ${MPI_C_LIBRARIES})
endif()
# src/core/dtoa.cc is C++: a C compiler's link needs the C++ runtime.
list(APPEND deco_pc_libs ${GFORTRAN_LIB} stdc++ ${M_LIB})
deco_pc_flags(DECO_PC_LIBS ${deco_pc_libs})
string(APPEND DECO_PC_LIBS " ${OpenMP_C_FLAGS} ${CMAKE_THREAD_LIBS_INIT}")
string(STRIP "${DECO_PC_LIBS}" DECO_PC_LIBS)

foreach(kind LIBDIR INCLUDEDIR)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_${kind}}")
    set(DECO_PC_${kind} "${CMAKE_INSTALL_${kind}}")
  else()
    set(DECO_PC_${kind} "\${prefix}/${CMAKE_INSTALL_${kind}}")
  endif()
endforeach()

# The prefix is the one of the install, not of the configure: `cmake --install
# --prefix P` may change it.  So the file is made in two passes: now everything but
# the prefix (the token @DECO_PC_PREFIX@ survives), and at install time the prefix.
set(DECO_PC_PREFIX "@DECO_PC_PREFIX@")
configure_file(${CMAKE_SOURCE_DIR}/cmake/decosim.pc.in ${CMAKE_BINARY_DIR}/decosim.pc.stage1
               @ONLY)
install(CODE "
  set(DECO_PC_PREFIX \"\${CMAKE_INSTALL_PREFIX}\")
  configure_file(\"${CMAKE_BINARY_DIR}/decosim.pc.stage1\" \"${CMAKE_BINARY_DIR}/decosim.pc\"
                 @ONLY)
")
install(FILES ${CMAKE_BINARY_DIR}/decosim.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
