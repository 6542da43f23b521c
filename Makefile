# The two commands of the README:
#   make demo   generate the demo dataset and run every tool on it
#   make test   build and pass all tests (plain build, then ASan + UBSan)
JOBS ?= $(shell nproc)
BUILD ?= build
ASAN_BUILD ?= build-asan
DEMO ?= demo-output
# Left out of the sanitizer run only, as they take minutes there and add no
# code of ours that other tests skip: the full synthetic-dataset round trips
# (the same writer code runs in the small synth tests), and the tests whose
# work is in torch, Slurm and Chromium. The plain build runs all of them.
ASAN_SKIP = ^(SmallDatasetTest|NuScenesWriterTest.Blobs|ArgoverseRoundTripTest|py_slurm_test|py_bevforge_data_test|py_view_gallery_test)

.PHONY: all deps build test test-fast test-asan demo bench clean

all: build

deps:
	@bash scripts/install-deps.sh

build: deps
	@cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
	@cmake --build $(BUILD) -j $(JOBS)

test-fast: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

test-asan: deps
	@cmake -S . -B $(ASAN_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" -DBEV_SANITIZE=ON -DBEV_BENCHMARKS=OFF >/dev/null
	@cmake --build $(ASAN_BUILD) -j $(JOBS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  ctest --output-on-failure -j $(JOBS) -E '$(ASAN_SKIP)'

test: test-fast test-asan

demo: build
	@bash scripts/demo.sh $(BUILD)/tools/bevforge $(DEMO)

bench: build
	@bash scripts/bench.sh $(BUILD)

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(DEMO)
