site_name: aej
site_description: Inverse kinematics of redundant robots with the adaptive extended Jacobian
repo_name: aej
strict: true
docs_dir: docs
exclude_docs: |
  hooks.py
  make_figures.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
hooks:
  - docs/hooks.py
# The maths of the pages (pymdownx.arithmatex): MathJax, loaded by the reader's browser.
extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            docstring_style: google
            heading_level: 2
            show_root_full_path: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - The paper's case study: tutorials/paper-case-study.md
      - Adding a robot: tutorials/adding-a-robot.md
      - Adding your arm from URDF: tutorials/adding-an-arm.md
      - The Python API: tutorials/python.md
      - In a control loop: tutorials/control-loop.md
      - Writing a method: tutorials/writing-a-method.md
      - C export: tutorials/c-export.md
      - Examples: tutorials/examples.md
  - Concepts:
      - The method: concepts/method.md
      - Choosing the constraints: concepts/constraints.md
      - Methods: concepts/methods.md
      - fixed and fixed-search: concepts/fixed.md
      - adaptive-grid: concepts/adaptive-grid.md
      - adaptive: concepts/adaptive.md
      - Steering the self-motion: concepts/steering.md
      - "adaptive, steer: false": concepts/adaptive-search.md
      - optimal: concepts/optimal.md
      - pinv, dls, nullspace: concepts/baselines.md
      - Cyclicity and the lock: concepts/cyclicity.md
      - The start search: concepts/start-search.md
      - Glossary: concepts/glossary.md
  - Reference:
      - Robot file: reference/robot-file.md
      - Task file: reference/task-file.md
      - Options: reference/options.md
      - Task paths: reference/paths.md
      - Files and folders: reference/folders.md
      - Outputs: reference/outputs.md
      - Command line: reference/cli.md
      - Safety and limits: reference/safety.md
      - Python API: reference/api.md
  - Results:
      - The paper's tests: results/paper.md
      - "The paper's tests: every table": results/paper-table.md
      - Real arms: results/arms.md
      - "Real arms: the table": results/arms-table.md
      - "Real arms: inside the limits, a vertical circle": results/arms-vertical-table.md
      - "The paper's robot: the front between the two measures": results/front.md
      - optimal's time: results/optimal.md
      - The kernels' optimization level: results/compile-flags.md
      - "Where an adaptive point's time goes": results/point-time.md
      - Beside other solvers: results/peers.md
      - "Beside other solvers: every table": results/peers-table.md
      - The C library: results/c-export.md
      - "One target at a time: the Tracker's step": results/tracker.md
  - Development:
      - Architecture: development/architecture.md
      - Testing: development/testing.md
      - Benchmarks: development/benchmarks.md
      - Design notes: development/design-notes.md
  - Changelog: changelog.md
