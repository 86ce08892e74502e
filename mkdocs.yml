site_name: jaxcable
site_description: Tension and shape of elastic sagging cables (Irvine model) in JAX, batched and differentiable
copyright: Copyright &copy; 2026 the jaxcable developers (MIT License)

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

# The hook publishes the repository's committed figures (examples/images, benchmarks/results,
# paper_fit) under images/ in the site, so the pictures live in one place only.
hooks:
  - docs/_hooks/figures.py
exclude_docs: |
  /_hooks/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Theory: theory.md
  - Mooring lines: mooring.md
  - How-to guides:
      - Batches and devices: howto/batches-and-devices.md
      - Scale out: howto/scale-out.md
      - Gradients and calibration: howto/gradients-and-calibration.md
      - "Cable robots: tensions, workspace, pulleys": howto/cdpr-control.md
      - The command line: cli.md
      - float32: howto/float32.md
      - Accuracy and robustness: howto/accuracy-and-robustness.md
      - Performance settings: howto/performance.md
  - Examples: examples.md
  - Architecture: architecture.md
  - API reference:
      - jaxcable: api/jaxcable.md
      - jaxcable.cdpr: api/cdpr.md
      - jaxcable.moorpy: api/moorpy.md
      - jaxcable.plot: api/plot.md
      - jaxcable.reference: api/reference.md
      - jaxcable.testsets: api/testsets.md
      - Command line (jaxcable.cli): api/cli.md
  - Changelog: changelog.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              # Types come from the annotations. Several docstrings document arguments in
              # groups ("x, z, L: ..."), which griffe reads as one unknown name.
              warn_missing_types: false
              warn_unknown_params: false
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
            show_submodules: false
            heading_level: 2
