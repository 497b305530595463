# Benchmarks: built with the same flags as the library (the directory inherits the
# top level's warnings, -ffp-contract=off and the build type's optimisation, so a
# Release build compiles csr_hand exactly as it compiles decosim); run through
# bench/run.sh, which reports the flags it measured with.
add_executable(csr_hand csr_hand.c)
target_link_libraries(csr_hand PRIVATE ${M_LIB})
