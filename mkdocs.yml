# The documentation site: `pip install -e ".[docs]"`, then `mkdocs serve` (or `mkdocs build --strict`).
# CI builds it with --strict: any warning (a docstring reference that resolves to nothing, a
# broken link between pages, a docstring section griffe cannot parse) fails the build.
site_name: dmsh-cad
site_description: All-quadrilateral surface meshes of CAD models
docs_dir: docs
# docs/_ext holds the build's own code (the griffe extension, the hook), not pages
exclude_docs: |
  /_ext/

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Install: install.md
  - Quick start: quickstart.md
  - Command line: cli.md
  - Options: options.md
  - Quality figures: quality.md
  - Executors: executors.md
  - Agents: agents.md
  - Architecture: architecture.md
  - Reference:
      - Python API: api.md
      - occ_bridge: occ_bridge.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

hooks:
  - docs/_ext/cli_help.py

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # the docstrings give shapes and dtypes in prose ("``(n, 2)`` points") where a
              # parameter has no annotation; a documented parameter the signature lacks still warns
              warn_missing_types: false
              warn_unknown_params: true
            extensions:
              - docs/_ext/griffe_dmsh.py:DmshDocstrings
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 2
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            merge_init_into_class: true
            filters: ["!^_"]
