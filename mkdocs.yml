# The documentation site: `make docs` builds it into site/ with every warning an error.
site_name: sfuq
site_description: Monte Carlo uncertainty quantification of the spacefaring envelope
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  scripts/
  conftest.py

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

plugins:
  - search
  - gen-files:
      scripts:
        - docs/scripts/gen_pages.py
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/scripts/sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - User guide: guide.md
  - The model: model.md
  - "Known planets: composition and radius": planets.md
  - The integrated ascent: ascent.md
  - "The paper's claims tested: model form": model-form.md
  - How it is fast, and how it is checked: checked.md
  - How sfuq is built: architecture.md
  - Tutorial:
      - The scientist's loop: tutorial.md
      - From Python: python.md
  - Reference:
      - File formats: reference/files.md
      - Results: reference/results.md
      - Python API: reference/api.md
