site_name: multirotor_gym
site_description: Gymnasium environments for multirotor flight with blade-element/momentum rotor physics and DC motors
repo_name: multirotor_gym
docs_dir: docs
strict: true

# Broken links and anchors fail the strict build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              # Types live in the signatures (or in the prose, as units); one docstring lists
              # two parameters on one line (RotorCoefficients.from_blade_geometry: 'C_nux, C_nuz').
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments: environments.md
  - Vehicles and TOML: vehicles.md
  - Physics: physics.md
  - Verification: verification.md
  - Wind: wind.md
  - Controllers: controllers.md
  - Training and results: training.md
  - Training with rl-zoo: rl-zoo.md
  - Distributed training (Ray): distributed.md
  - Benchmarks and speed: benchmarks.md
  - Experiment log: experiments.md
  - System identification: identification.md
  - PX4 ULog flight logs: identification-ulog.md
  - API reference:
      - api/index.md
      - Environments: api/envs.md
      - Physics: api/physics.md
      - Vehicles: api/vehicles.md
      - Wind: api/wind.md
      - Wrappers and SB3 adapter: api/wrappers.md
      - Training: api/training.md
      - Controllers: api/controllers.md
      - Benchmark: api/benchmark.md
      - Identification: api/identification.md
      - Rendering: api/rendering.md

exclude_docs: |
  hooks.py
