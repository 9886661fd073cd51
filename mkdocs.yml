site_name: two-link-arm
site_description: >-
  A planar two-link arm as a Gymnasium environment (TwoLinkArm-v0), with classical controllers
  and a PPO agent compared against them.
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environment:
      - Guide: environment.md
      - The model: model.md
      - "API: environments": api/env.md
      - "API: tasks, disturbances, parameters": api/config.md
      - "API: physics and metrics": api/physics.md
  - Controllers: controllers.md
  - Your own controller: plugins.md
  - Comparing policies: comparison.md
  - Command line: cli.md
  - Thesis reproduction: thesis.md
  - PPO: ppo.md
  - SAC and TD3: algorithms.md
  - Benchmarks: benchmarks.md
  - Scale-out: scale-out.md
  - Guarantees: guarantees.md
  - Development: development.md

exclude_docs: |
  make_cli_reference.py
  hooks.py
  griffe_roles.py
  ray.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: false

hooks:
  - docs/hooks.py

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false  # the Numba kernels take untyped arrays
            extensions:
              - docs/griffe_roles.py:QualifyRoleTargets
            docstring_section_style: table
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_symbol_type_heading: true
            show_symbol_type_toc: true
