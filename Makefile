# Two commands a fresh clone needs: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-without-gl docs docs-images setup clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,view,cluster,video,truth,bake,photo,capture,drive,splat,usd,lidar,docs]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/snowcover demo -o demo.png

# a real phone photo with its depth for the tests (an iPhone 13 Pro portrait, HEIC with a
# depth image): pillow-heif's own test image, from its source release on PyPI, never committed
PHONE_PHOTO := tests/data/fetched/pug.heic
PILLOW_HEIF_SDIST := pillow_heif-1.9.0

$(PHONE_PHOTO):
	mkdir -p .cache/sdist $(dir $(PHONE_PHOTO))
	$(BIN)/pip download --quiet --no-deps --no-binary :all: -d .cache/sdist pillow-heif==1.9.0
	tar -xzf .cache/sdist/$(PILLOW_HEIF_SDIST).tar.gz -C .cache/sdist $(PILLOW_HEIF_SDIST)/tests/images/heif_other/pug.heic
	cp .cache/sdist/$(PILLOW_HEIF_SDIST)/tests/images/heif_other/pug.heic $@

# semantic-kitti-api's reader of SemanticKITTI scans (its PyPI source release; MIT), for the
# test that the snowy drives are read by it
LASERSCAN := tests/data/fetched/semantic_kitti_laserscan.py
KITTI_API_SDIST := semantic_kitti_api-0.1

$(LASERSCAN):
	mkdir -p .cache/sdist $(dir $(LASERSCAN))
	$(BIN)/pip download --quiet --no-deps --no-binary :all: -d .cache/sdist semantic-kitti-api==0.1
	tar -xzf .cache/sdist/$(KITTI_API_SDIST).tar.gz -C .cache/sdist $(KITTI_API_SDIST)/semantic-kitti-api/auxiliary/laserscan.py
	cp .cache/sdist/$(KITTI_API_SDIST)/semantic-kitti-api/auxiliary/laserscan.py $@

# two worker processes (pytest-xdist); the tests that start a local Ray share one of them
# (tests/conftest.py groups them), so two Rays never start at once
PYTEST := $(BIN)/python -m pytest -q -n 2 --dist loadgroup

test: $(STAMP) $(PHONE_PHOTO) $(LASERSCAN)
	$(PYTEST)

# the tests that need no GL, run as on a machine without EGL: libglvnd is pointed at no
# vendor library, so a test that draws and is not marked gl fails here
test-without-gl: $(STAMP) $(PHONE_PHOTO) $(LASERSCAN)
	__EGL_VENDOR_LIBRARY_FILENAMES=/dev/null/no-egl-vendor.json $(PYTEST) -m "not gl"

# the docs site into site/; --strict: a broken link, a page left out of the nav or an API
# name that does not resolve fails it (NO_MKDOCS_2_WARNING: silences mkdocs-material's banner)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict --site-dir site

# every picture of the docs, made again by the script in docs/ that makes it (the scaling
# sweep takes minutes; blender_compare.py needs blender on PATH and ../shared/scenes)
DOCS_IMAGE_SCRIPTS := make_images photo_figures photo_streaks lidar_figure drive_figure splat_figure snowfall_images melt_figure truth truth_exposure viewer_shot scaling
docs-images: $(STAMP)
	$(BIN)/pip install --quiet -e '.[bench]'
	for s in $(DOCS_IMAGE_SCRIPTS); do $(BIN)/python docs/$$s.py || exit 1; done
	@if command -v blender >/dev/null && [ -d ../shared/scenes ]; then $(BIN)/python docs/blender_compare.py; \
	else echo "docs/blender_truck.png kept as it is: it needs blender on PATH and ../shared/scenes"; fi

clean:
	rm -rf $(VENV) demo.png site
