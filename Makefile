# handfit: the two quick-start commands and a few conveniences.
#   make report   install what is missing, build, and write the paper-reproduction report
#   make test     install what is missing, build, and run every test
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release
REPORT_DIR ?= report

.PHONY: deps configure build test report clean

deps:
	@./scripts/install-deps.sh

$(BUILD)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)

configure: deps $(BUILD)/CMakeCache.txt

build: configure
	cmake --build $(BUILD) -j $(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) $(CTEST_FLAGS)

report: build
	$(BUILD)/bin/handfit report --out $(REPORT_DIR)

clean:
	rm -rf $(BUILD)
