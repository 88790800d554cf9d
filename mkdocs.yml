site_name: workbench
site_description: An optimal-control comparison workbench for underactuated robots (AI Olympics v2 acrobot and pendubot, the EvolSAC cart-pole)
docs_dir: docs
site_dir: out/docs
repo_url: null
copyright: BSD-3-Clause

theme:
  name: material
  font: false          # no web fonts: the site builds and reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - User guide:
      - Getting started: guide/getting-started.md
      - Add your controller: guide/your-controller.md
      - Python API: guide/python-api.md
      - Command line: guide/cli.md
      - Protocols and scores: guide/protocols.md
      - The leaderboards and the site: guide/leaderboards.md
      - Caching and reproducibility: guide/reproducibility.md
      - Scale out on Ray: guide/ray.md
      - Training learned controllers: guide/training.md
      - Controllers written for the official API: guide/official-api.md
  - Results:
      - The v2 boards: results/v2-boards.md
      - Robust entries: results/robust-entries.md
      - Held-out figures, the resampled grid: results/resampled.md
      - Cart-pole and EvolSAC: results/cartpole.md
      - Cart-pole plant calibration: cartpole-calibration.md
      - Cart-pole RL diagnosis: cartpole-rl-diagnosis.md
      - The v3 protocol (ICRA 2025): results/v3.md
      - Conformance with the official protocol: results/conformance.md
      - Performance and timing: results/performance.md
  - Design: design.md
  - Architecture: architecture.md
  - API reference:
      - The workbench package: reference/index.md
      - Verbs (workbench.api): reference/api.md
      - Controller contract (workbench.check): reference/check.md
      - Registry (workbench.registry): reference/registry.md
      - Errors (workbench.errors): reference/errors.md
      - Simulator (workbench.simulator): reference/simulator.md
      - Trajectories (workbench.trajectory): reference/trajectory.md
      - Scores (workbench.scores): reference/scores.md
      - Comparison (workbench.comparison): reference/comparison.md
      - Leaderboard (workbench.leaderboard): reference/leaderboard.md
      - Bootstrap intervals (workbench.bootstrap): reference/bootstrap.md
      - Ray backend (workbench.distributed): reference/distributed.md
      - HTML site (workbench.site): reference/site.md
      - Protocol suites (workbench.suites): reference/suites.md
      - Controllers and models: reference/controllers.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_if_no_docstring: false
