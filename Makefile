# The two commands of the README:
#   make demo   generate the demo dataset and run every tool on it
#   make test   build and pass all tests (plain build, then a clang ASan + UBSan
#               build: the tests again, then a short fuzzing pass)
#   make fuzz   the libFuzzer targets, FUZZ_RUNS executions each (fuzz/README.md)
JOBS ?= $(shell nproc)
BUILD ?= build
ASAN_BUILD ?= build-asan
DEMO ?= demo-output
FUZZ_RUNS ?= 100000
FUZZ_SECONDS ?= 10
# ccache, where installed, makes rebuilds of all three builds cheap; without it
# nothing changes.
CCACHE := $(if $(shell command -v ccache),-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
# Left out of the sanitizer run only, as they take minutes there and add no
# code of ours that other tests skip: the full synthetic-dataset round trips
# (the same writer code runs in the small synth tests), the fused-map and
# synthetic-city round trips (their C++ runs under the sanitizers in
# bev_fuse_test, bev_fusemap_test and bev_synth_test), the visibility truth
# measurements (statistics over four scenes; the trace code runs under the
# sanitizers in bev_visibility_test and every generate test), and the tests
# whose work is in torch, Slurm and Chromium. The plain build runs all of them.
ASAN_SKIP = ^(SmallDatasetTest|VisibilityTruthTest|NuScenesWriterTest.Blobs|ArgoverseRoundTripTest|py_slurm_test|py_bevforge_data_test|py_view_gallery_test|py_fuse_e2e_test|py_synth_objects_test|py_synth_map_layers_test)

.PHONY: all deps configure build test test-fast asan-configure test-asan fuzz-build fuzz fuzz-short demo bench clean

all: build

deps:
	@bash scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release $(CCACHE) >/dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

test-fast: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

# One clang build for the sanitizer tests and the fuzzers: libraries, tests and
# CLI with ASan + UBSan (UB aborts) and libFuzzer's coverage hooks (no-ops
# outside a fuzzer); the fuzz targets linked with -fsanitize=fuzzer. A fuzzing
# finding fails the run and leaves its input in $(ASAN_BUILD)/findings/.
asan-configure: deps
	@cmake -S . -B $(ASAN_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" \
	  -DCMAKE_CXX_COMPILER=clang++-14 -DBEV_FUZZ=ON -DBEV_BENCHMARKS=OFF $(CCACHE) >/dev/null

test-asan: asan-configure
	@cmake --build $(ASAN_BUILD) -j $(JOBS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  ctest --output-on-failure -j $(JOBS) -E '$(ASAN_SKIP)'

fuzz-build: asan-configure
	@cmake --build $(ASAN_BUILD) -j $(JOBS) --target bev_fuzzers

fuzz: fuzz-build
	bash fuzz/run.sh $(ASAN_BUILD) -runs=$(FUZZ_RUNS)

fuzz-short: fuzz-build
	bash fuzz/run.sh $(ASAN_BUILD) -max_total_time=$(FUZZ_SECONDS)

test: test-fast test-asan fuzz-short

# The demo builds only the CLI it runs, not the tests and benchmarks.
demo: configure
	@cmake --build $(BUILD) -j $(JOBS) --target bevforge
	@bash scripts/demo.sh $(BUILD)/tools/bevforge $(DEMO)

bench: build
	@bash scripts/bench.sh $(BUILD)

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(DEMO)
