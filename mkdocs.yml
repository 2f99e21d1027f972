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
  # highlight.js would come from a CDN: Pygments highlights at build time instead
  # (stylesheet written by docs/_hooks/offline_assets.py)
  highlightjs: false

nav:
  - Overview: index.md
  - Install: install.md
  - Quickstart: quickstart.md
  - Conventions: conventions.md
  - Theory: theory.md
  - Robot parameters: parameters.md
  - CLI: cli.md
  - Failure modes: failure-modes.md
  - Cycle time: cycle-time.md
  - Performance: performance.md
  - Paper notes: paper-notes.md
  - What the results depend on: results-depend-on.md
  - Contributing: contributing.md
  # generated and executed at build time from notebooks/*.ipynb (docs/_hooks/notebooks.py)
  - Notebooks:
      - 01 Kinematics: notebooks/01_kinematics.md
      - 02 Simplified dynamics: notebooks/02_simplified_dynamics.md
      - 03 Complete model: notebooks/03_complete_model.md
      - 04 Controllers: notebooks/04_controllers.md
      - 05 Bat optimisation: notebooks/05_bat_optimisation.md
      - 06 Identification: notebooks/06_identification.md
      - Cycle time: notebooks/cycle_time.md
  - Python API:
      - par4_pino.robot: api/robot.md
      - par4_pino.kinematics.symbolic: api/kinematics.md
      - par4_pino.simplified.model: api/simplified.md
      - par4_pino.trajectory.pick_and_place: api/trajectory.md
      - par4_pino.params.robot: api/params.md
      - par4_pino.errors: api/errors.md
      - par4_pino.codegen: api/codegen.md
      - par4_pino.complete: api/complete.md
      - par4_pino.planning: api/planning.md
      - par4_pino.control: api/control.md
      - par4_pino.simulation: api/simulation.md
      - par4_pino.optimisation: api/optimisation.md
      - par4_pino.analysis: api/analysis.md
      - par4_pino.identification: api/identification.md
      - par4_pino.report: api/report.md
      - par4_pino.viewer: api/viewer.md

# docs/_hooks holds build code, not pages.
exclude_docs: |
  /_hooks/

hooks:
  - docs/_hooks/parameters_table.py
  - docs/_hooks/cli_help.py
  - docs/_hooks/offline_assets.py
  - docs/_hooks/notebooks.py

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences

# Everything is served from the site (docs/_hooks/offline_assets.py): the pages open offline.
extra_javascript:
  - _assets/mathjax-config.js
  - _assets/mathjax/tex-mml-svg.js

extra_css:
  - _assets/pygments.css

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
            extensions:
              - docs/_hooks/sphinx_markup.py:SphinxMarkup
