site_name: octo_casadi
site_description: The dynamic model of the octopus arm (Yekutieli et al. 2005) in CasADi
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Commands: commands.md
  - Examples: examples.md
  - The model at a glance: at_a_glance.md
  - The model: model.md
  - Parameters: parameters.md
  - Analysis: analysis.md
  - Sweeps: sweeps.md
  - Optimal control: optimal_control.md
  - Export: export.md
  - Reproduction of the paper: reproduction.md
  - Performance: performance.md
  - Reliability: reliability.md
  - Layout of the package: layout.md
  - Citing: citing.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
exclude_docs: |
  *.json
  *.csv
