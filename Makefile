# Set-up and everyday commands. Everything goes through a local virtual environment.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
SYSLIBS := libusb-1.0-0 libgomp1 libgl1 libegl1 libvulkan1 mesa-vulkan-drivers
# Only the tests need it (tests/output/test_ply_readers.py runs it on the PLY files).
TESTLIBS := cloudcompare

.PHONY: demo test lint bench syslibs testlibs clean

# System libraries Open3D needs (CPU offscreen rendering goes through Mesa's lavapipe).
syslibs:
	@missing=""; for p in $(SYSLIBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system libraries:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi

# Test-only system packages, without their recommends (half the download: Qt's extras).
testlibs:
	@missing=""; for p in $(TESTLIBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing test system packages:$$missing"; \
	  ls /var/lib/apt/lists/*_Packages >/dev/null 2>&1 || apt-get update -qq; \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	fi

$(STAMP): pyproject.toml
	$(MAKE) syslibs
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test,ray]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/pcseg label --color data_samples/nyu_0001/rgb.png \
	  --depth data_samples/nyu_0001/depth_filled.png --depth-scale 10000 \
	  --intrinsics data_samples/nyu_0001/intrinsics.json \
	  --solver expansion --per-region --out out/demo
	$(BIN)/pcseg label --color data_samples/nyu_0001/rgb.png \
	  --depth data_samples/nyu_0001/depth_filled.png --depth-scale 10000 \
	  --intrinsics data_samples/nyu_0001/intrinsics.json --labels structure --out out/demo_structure
	@echo "outputs in out/demo: labels.png overlay.png cloud.ply regions/ render.png summary.json"
	@echo "structure labels in out/demo_structure: views.png structure.glb legend.json ..."

test: lint testlibs
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/pip install -q -e '.[bench]' || echo "pydensecrf2 did not install: no dense CRF baseline"
	$(BIN)/pcseg bench --threads 1 --json out/bench.json

clean:
	rm -rf $(VENV) out .pytest_cache
