# The granlog documentation site: `make docs` builds it into site/ in strict mode
# (any warning, broken link or broken cross-reference fails the build), offline.
site_name: granlog
site_description: The Peng-Ohta lattice model of granular compaction under tapping
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false
# the build hook that fills the generated reference pages (not a page itself)
exclude_docs: |
  _hooks/
hooks:
  - docs/_hooks/reference.py

theme:
  name: material
  font: false            # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - attr_list
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - markdown-exec
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true

nav:
  - Home: index.md
  - Tutorial:
      - Getting started: getting-started.md
  - How-to:
      - Sweep and fit over its dimensions: howto/sweep-fits.md
      - Continue a run: howto/continue-run.md
      - Compare relaxation laws: howto/compare-laws.md
      - Run the validation suite: howto/validate.md
  - Explanation:
      - The model: model.md
      - Design: design.md
      - Solvers and accuracy: solvers.md
      - Fitting: fitting.md
      - Which law?: laws.md
      - Paper reproduction: paper.md
      - Validation: validation.md
      - Stability: stability.md
      - Reliability: reliability.md
      - Sweeps and clusters: sweeps.md
      - Tapping protocols: protocols.md
      - Benchmarks: benchmarks.md
      - Calibration: calibration.md
  - Reference:
      - Python API: reference/api.md
      - Command line: reference/cli.md
      - Scene fields: reference/scene.md
      - Scene files: scenes.md
      - Archive format: archive.md
