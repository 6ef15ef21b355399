# The API reference, built from the docstrings by mkdocstrings: `make docs` (strict: warnings are
# errors). The pages under docs/ that are not listed in nav are still built.
site_name: neuroedge
site_description: Neuromorphic cloud-edge control, API reference
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
