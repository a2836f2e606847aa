# The documentation site: `mkdocs serve` to read it while editing, `mkdocs build --strict`
# to build it (tests/project/test_docs_site.py does, into a temporary folder). Needs the
# [docs] extra: pip install -e '.[docs]'.
site_name: graindrag
site_description: DEM simulations of granular drag on intruders (steady, accelerating, vertical)
docs_dir: docs
strict: true

theme:
  name: material
  font: false               # no web fonts fetched: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

extra_css:
  - stylesheets/extra.css

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - Examples: examples.md
  - User guide:
      - Drag experiments: guide/experiments.md
      - Running studies: guide/studies.md
      - LAMMPS backend: guide/lammps.md
      - CUDA engine: guide/cuda.md
      - Sleeping grains: guide/sleep.md
      - Python API: guide/python.md
  - Studies and results:
      - Overview: studies/index.md
      - Answer (standard): studies/answer.md
      - Response (running): studies/response.md
      - Answer (quick): studies/answer-quick.md
      - Finite size: studies/finite-size.md
      - Insertion: studies/insertion.md
      - Depth: studies/depth.md
      - Fluidised: studies/fluidised.md
      - Intruders: studies/intruders.md
      - Pull: studies/pull.md
      - Angle of repose: studies/repose.md
      - Impact: studies/impact.md
      - Thesis studies (small): studies/thesis-small.md
  - The engine: engine.md
  - Verification: verification.md
  - Benchmarks: benchmarks.md
  - Reference:
      - Scenario: reference/scenario.md
      - API: reference/api.md
      - Code layout and dependencies: reference/layout.md
  - Changelog: changelog.md

# the studies' folders are data (their run files, logs, notes): the site links their
# reports, summaries and figures; PDFs of the figures are left out too
exclude_docs: |
  studies/*/runs/
  studies/*/*.md
  studies/*/sweep.log
  studies/*/study.json
  *.pdf

validation:
  omitted_files: warn        # every page in the nav
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:      # bench/README.md, CHANGELOG.md, examples/*.toml included as they are
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null
            show_source: false
            show_bases: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
