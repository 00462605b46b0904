# The documentation site: `python -m mkdocs build --strict` (tests/test_docs.py runs it) or
# `python -m mkdocs serve`. The navigation and the env pages come from docs/hooks/site.py.
site_name: FluidRoll
site_description: The fluid-actuated rolling robot as a fast, accurate Gymnasium environment
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
  navigation_depth: 3
  highlightjs: false  # code is highlighted at build time (codehilite, Pygments): the site loads nothing from outside
extra_css:
  - css/extra.css
exclude_docs: |
  *.py
  hooks/
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
hooks:
  - docs/hooks/site.py
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - codehilite:
      guess_lang: false
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
