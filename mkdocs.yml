# The docs site: `make docs` builds it into site/ with --strict (a broken link, a page
# missing from the nav, or an API name that does not resolve fails the build, and CI).
site_name: snowcover
site_description: Accumulated snow for any 3D scene (Ohlsson & Seipel 2004), headless or on a GPU
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Getting started: index.md
  - Input files: input-files.md
  - Coarse meshes: coarse-meshes.md
  - Photographs and captures: photographs.md
  - Snow in time: time.md
  - Snow that melts: melt.md
  - Data sets: datasets.md
  - "Exports: Blender, engines, USD": exports.md
  - LiDAR: lidar.md
  - Recorded drives: drives.md
  - Gaussian splats: splats.md
  - Truth: truth.md
  - Performance: benchmarks.md
  - Big scenes and limits: big_scenes.md
  - How it works: how-it-works.md
  - Reference:
      - Python API: reference/api.md
      - Command line: reference/cli.md
  - Changelog: changelog.md
  - Writing these pages: contributing-docs.md

# The build machinery is no part of the site. The figure scripts and data files in docs/
# (*.py, *.json, *.txt, *.csv) stay: the pages link to them as the sources of their figures.
exclude_docs: |
  hooks/

# Every kind of link problem fails a strict build, anchors included.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

hooks:
  - docs/hooks/cli_reference.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  # changelog.md includes the repository's CHANGELOG.md, so the changelog has one source
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 2
