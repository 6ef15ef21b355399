# The documentation site: `make docs` (docs/make_api.py writes the generated pages, then a strict
# build: a warning is an error). Written for users of neuroedge, in four parts: learning it
# (install, getting started, the tutorial), doing a task (how-tos), results and explanation, and
# the reference (command line, summary keys, scenario schema, Python API).
site_name: neuroedge
site_description: Cloud-edge control with a spiking network at the edge, after Ahmadvand, Sharif & Banad
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  make_api.py
  griffe_roles.py
  hooks.py
  summary_keys.toml
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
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
nav:
  - Home: index.md
  - Learn:
      - Install: install.md
      - Getting started: getting-started.md
      - "Tutorial: from the paper's workbench to an autonomous edge": tutorial.md
      - Examples: examples.md
  - How-to guides:
      - Your own plant: howto-own-plant.md
      - A Gymnasium environment: howto-gym.md
      - Two processes over zenoh: howto-zenoh.md
      - A fault grid: howto-faults.md
      - A sweep: howto-sweep.md
      - The paper's figures: howto-figures.md
  - Results:
      - The linear workbench: results-workbench.md
      - Satellite rendezvous: results-rendezvous.md
      - An edge that rides through a lost link: results-autonomy.md
      - Plants nobody tuned it for: results-own-plants.md
      - The link under faults: results-link.md
      - "Why not run K on the edge? The alternatives side by side": compare.md
      - A suite of plant classes: suite.md
      - Speed: speed.md
  - Explanation:
      - The method: method.md
      - Auto-configuration: autoconfig.md
      - Integrators: integrators.md
      - The link protocol: protocol.md
      - Safety at the edge: safety.md
      - Faults: faults.md
      - Readings: readings.md
      - Verdicts: verdicts.md
  - Reference:
      - Command line: cli.md
      - Summary keys: summary-keys.md
      - Scenario schema: scenario-schema.md
      - Python API: api/index.md
      - Modules:
          - errors, io, _checks: api/base.md
          - neuroedge.config: api/config.md
          - neuroedge.plants: api/plants.md
          - neuroedge.control: api/control.md
          - neuroedge.snn: api/snn.md
          - neuroedge.link: api/link.md
          - neuroedge.energy: api/energy.md
          - neuroedge.sim: api/sim.md
          - neuroedge.studies: api/studies.md
          - neuroedge.report: api/report.md
          - neuroedge.peers: api/peers.md
  - Changelog: changelog.md
plugins:
  - search
  - autorefs
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/griffe_roles.py:SphinxRoles
            show_source: false
            show_root_heading: true
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            separate_signature: true
            heading_level: 2
