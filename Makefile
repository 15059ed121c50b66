# handfit: the two quick-start commands and a few conveniences.
#   make report   install what is missing, build, and write the paper-reproduction report
#   make test     install what is missing, build, and run every test
#   make bench    build the benchmarks (build/bin/*_bench; not part of `make test`)
#   make test-cluster  also install Slurm and munge, and run the one-node Slurm cluster test (root)
#   make regress  the quick report (seed 1) against the regression bounds, every margin printed;
#                 BASELINE=DIR also compares it with an earlier report
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release
# Ninja when installed: it compiles a target's files while the libraries it links still build
# (Make waits for them), which keeps both cores busy through the fitter's long files.
GENERATOR ?= $(if $(shell command -v ninja),-G Ninja)
REPORT_DIR ?= report
REGRESS_DIR ?= $(BUILD)/regress
BASELINE ?=

.PHONY: deps assets configure build bench test test-cluster report regress clean

deps:
	@./scripts/install-deps.sh

# The WebXR generic hand the mesh tests use and the report page's 3-D viewer (npm); without
# network the tests that need them skip, and the page says how to get the viewer.
assets: | deps
	@./assets/fetch-webxr-hand.sh || echo "make: WebXR hand asset not fetched; tests that need it will skip"
	@./assets/fetch-model-viewer.sh || echo "make: 3-D viewer not fetched; the report page says so"

$(BUILD)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD) $(GENERATOR) $(CMAKE_FLAGS)

configure: deps $(BUILD)/CMakeCache.txt

build: configure
	cmake --build $(BUILD) -j $(JOBS)

bench: configure
	cmake --build $(BUILD) -j $(JOBS) --target bench

# The assets download (network) while the build compiles.
test: configure
	@$(MAKE) --no-print-directory -j 2 build assets
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) $(CTEST_FLAGS)

test-cluster: configure
	cmake --build $(BUILD) -j $(JOBS) --target handfit
	cd $(BUILD) && HANDFIT_CLUSTER_TEST=1 ctest --output-on-failure -L cluster $(CTEST_FLAGS)

report: build assets
	$(BUILD)/bin/handfit report --out $(REPORT_DIR)

# Exit 1 when a bound in tests/reports/report_thresholds.json is crossed or a bounded metric is missing.
regress: configure
	cmake --build $(BUILD) -j $(JOBS) --target handfit
	$(BUILD)/bin/handfit report --quick --seed 1 --out $(REGRESS_DIR)
	$(BUILD)/bin/handfit compare --all $(BASELINE) $(REGRESS_DIR)

clean:
	rm -rf $(BUILD)
