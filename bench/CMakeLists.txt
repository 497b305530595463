# Benchmarks: built with the same flags as the library; run through bench/run.sh.
