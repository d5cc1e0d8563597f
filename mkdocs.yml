# The documentation site: `pip install -e '.[docs]'`, then `mkdocs serve` (or `mkdocs build`).
# tests/test_docs_site.py builds it with --strict: a warning (a broken link, a page the nav names
# that is missing, a docstring mkdocstrings cannot read) fails the suite.
site_name: lorm
site_description: A simulated Darwin-OP humanoid learns to walk from, then faster than, a reference gait
docs_dir: docs
theme:
  name: mkdocs
  navigation_depth: 3
strict: true
validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - fenced_code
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
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - Guide:
      - Getting started: guide/getting-started.md
      - Training and tuning: guide/training.md
      - The commanded walk: guide/walk.md
      - The paper's experiments: guide/experiments.md
      - Export and the robot: guide/robot.md
      - The environment: guide/environment.md
      - Benchmarks: guide/benchmarks.md
  - Results: RESULTS.md
  - Reproduction of the paper: REPRODUCTION.md
  - Reference:
      - Command line: CLI.md
      - Python API: guide/api.md
      - Sources (FACTS): FACTS.md
      - The paper: PAPER.md
      - Servo models: SERVOS.md
      - Darwin-OP hardware: HARDWARE.md
      - Environment throughput: BENCHMARKS-env.md
  - Lab notebook: notebook/index.md
