site_name: par4_pino
site_description: >-
  Modelling and control of a four-limb Schönflies-motion parallel pick-and-place robot
  (Lin, Cui, Wu): kinematics, simplified and complete dynamics, feedforward fuzzy PD control.
repo_name: par4_pino
docs_dir: docs
strict: true

theme:
  name: readthedocs
  navigation_depth: 3

nav:
  - Overview: index.md
  - Install: install.md
  - Quickstart: quickstart.md
  - Conventions: conventions.md
  - Theory: theory.md
  - Robot parameters: parameters.md
  - CLI: cli.md
  - Failure modes: failure-modes.md
  - Performance: performance.md
  - Paper notes: paper-notes.md
  - Python API:
      - par4_pino.robot: api/robot.md
      - par4_pino.kinematics.symbolic: api/kinematics.md
      - par4_pino.simplified.model: api/simplified.md
      - par4_pino.trajectory.pick_and_place: api/trajectory.md
      - par4_pino.params.robot: api/params.md
      - par4_pino.errors: api/errors.md
      - par4_pino.codegen: api/codegen.md
      - par4_pino.complete: api/complete.md
      - par4_pino.control: api/control.md
      - par4_pino.simulation: api/simulation.md
      - par4_pino.optimisation: api/optimisation.md
      - par4_pino.analysis: api/analysis.md
      - par4_pino.report: api/report.md
      - par4_pino.viewer: api/viewer.md

# docs/_hooks holds build code, not pages.
exclude_docs: |
  /_hooks/

hooks:
  - docs/_hooks/parameters_table.py
  - docs/_hooks/cli_help.py

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences

extra_javascript:
  - _assets/mathjax-config.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 1
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
