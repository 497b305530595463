# decosim: the top-level entry points.  CMake does the building; this file only
# chains the steps.  Every target first installs the Debian packages that are
# missing, then the live view's uPlot into web/node_modules before CMake
# configures (scripts/install-deps.sh; it does nothing when all are present).
#
#   make build   Release build in build/ (warnings are errors)
#   make demo    build, then simulate examples/aircraft.deco
#   make test    Release build in build/ and ASan+UBSan build in build-asan/,
#                ctest in both; fails if either fails
#   make fuzz    clang libFuzzer build in build-fuzz/, run each fuzz target (the parser;
#                the whole path of check and run) for 60 s
#   make bench   build, then bench/run.sh (writes bench/results/; see docs/performance.md)
#   make install build, then install under PREFIX (default /usr/local; DESTDIR=D
#                stages the files under D, as a package build does): the command, the
#                library with its decosim.pc, the headers, the man page, the examples
#   make clean   remove the build directories

JOBS ?= 2
CMAKE ?= cmake
BUILD ?= build
ASAN ?= build-asan
FUZZ ?= build-fuzz
ASAN_BUILD_TYPE ?= Debug
FUZZ_SECONDS ?= 60
# Sanitizer reports: stack traces, stop at the first error (the build already makes
# every UBSan check fatal with -fno-sanitize-recover=all).  Not strict_string_checks:
# it makes every strtod scan to the end of its buffer, and the Matrix Market and CSV
# readers parse whole files with strtod, so a 1.5 M-entry test becomes quadratic.
SANITIZER_ENV = ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 \
                LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp \
                UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

.PHONY: all deps build demo test fuzz bench clean

all: build

deps:
	@sh scripts/install-deps.sh

build: deps
	$(CMAKE) -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DDECO_WERROR=ON
	$(CMAKE) --build $(BUILD) -j $(JOBS)

demo: build
	$(BUILD)/decosim run examples/aircraft.deco --plot $(BUILD)/aircraft.png
	@echo "figure: $(BUILD)/aircraft.png"

# Both suites always run, so one report shows every failure; the target fails if
# either build or either suite fails.
test: build
	@rc=0; \
	(cd $(BUILD) && ctest --output-on-failure -j $(JOBS)) || rc=1; \
	$(CMAKE) -S . -B $(ASAN) -DCMAKE_BUILD_TYPE=$(ASAN_BUILD_TYPE) -DDECO_SANITIZE=ON \
	    -DDECO_WERROR=ON && $(CMAKE) --build $(ASAN) -j $(JOBS) || exit 1; \
	(cd $(ASAN) && $(SANITIZER_ENV) ctest --output-on-failure -j $(JOBS)) || rc=1; \
	if [ $$rc -ne 0 ]; then echo "make test: FAILED (see above)"; fi; \
	exit $$rc

# libFuzzer writes what it finds into its first corpus directory, so the committed
# seeds (tests/fuzz/corpus, and the examples) are read from the later ones and never
# modified.  tests/fuzz/CMakeLists.txt instruments its own copy of the library.
fuzz: deps
	CC=clang CXX=clang++ $(CMAKE) -S . -B $(FUZZ) -DCMAKE_C_COMPILER=clang \
	    -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDECO_FUZZ=ON
	$(CMAKE) --build $(FUZZ) -j $(JOBS)
	@mkdir -p $(FUZZ)/corpus $(FUZZ)/artifacts
	@bins=$$(find $(FUZZ) -path '*/CMakeFiles' -prune -o -type f -perm -u+x -name '*fuzz*' \
	    ! -name '*.so' ! -name '*.sh' -print | sort); \
	if [ -z "$$bins" ]; then echo "make fuzz: no *fuzz* executable was built in $(FUZZ)"; exit 1; fi; \
	seeds=examples; if [ -d tests/fuzz/corpus ]; then seeds="tests/fuzz/corpus $$seeds"; fi; \
	dict=; if [ -f tests/fuzz/deco.dict ]; then dict=-dict=tests/fuzz/deco.dict; fi; \
	for b in $$bins; do \
	  echo "fuzzing with $$b for $(FUZZ_SECONDS) s"; \
	  OPENBLAS_NUM_THREADS=1 $(SANITIZER_ENV) $$b -max_total_time=$(FUZZ_SECONDS) -timeout=10 \
	      -rss_limit_mb=2048 \
	      -artifact_prefix=$(FUZZ)/artifacts/ $$dict $(FUZZ)/corpus $$seeds || exit 1; \
	done

bench: build
	sh bench/run.sh $(BUILD)

# The prefix is given when configuring, so that GNUInstallDirs picks the library
# directory that goes with it; what goes where is cmake/install.cmake.
PREFIX ?= /usr/local
.PHONY: install
install: deps
	$(CMAKE) -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DDECO_WERROR=ON \
	    -DCMAKE_INSTALL_PREFIX=$(PREFIX)
	$(CMAKE) --build $(BUILD) -j $(JOBS)
	DESTDIR="$(DESTDIR)" $(CMAKE) --install $(BUILD)

clean: deps
	rm -rf $(BUILD) $(ASAN) $(FUZZ)
