site_name: radarfly
site_description: Plan and fly radar-avoidant quadrotor missions in simulation.
docs_dir: docs
site_dir: site
strict: true
# file URLs, so the built site can be browsed from the file system
use_directory_urls: false

theme:
  name: material
  font: false          # the system fonts: nothing is fetched from a font service
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: { icon: material/brightness-7, name: Dark mode }
    - scheme: slate
      toggle: { icon: material/brightness-4, name: Light mode }

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false

hooks:
  - scripts/mkdocs_mathjax.py

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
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

extra:
  generator: false   # no footer link to the theme's site

extra_css:
  - stylesheets/extra.css

extra_javascript:
  - javascripts/mathjax.js
  - assets/mathjax/tex-svg.js

# decision records are reached from the table of decisions/index.md, not listed one by one in the nav
not_in_nav: |
  /decisions/0*.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started:
      - Install: getting-started/install.md
      - Reading the report: getting-started/report.md
  # Tutorials: the pages the tests execute (tests/test_tutorials.py).
  - Tutorials:
      - The first mission: tutorials/01-first-mission.md
      - Your own airframe, tuned: tutorials/02-your-airframe.md
      - Your own controller: tutorials/03-your-controller.md
      - A pop-up threat: tutorials/04-pop-up-threat.md
      - A GeoTIFF and QGroundControl: tutorials/05-geotiff-and-qgroundcontrol.md
      - A campaign on Dask: tutorials/06-campaign-on-dask.md
  - User guide:
      - Scenario files: guide/scenarios.md
      - Airframes and tuning: guide/airframes.md
      - Controllers and baselines: guide/controllers.md
      - Planning: guide/planning.md
      - Threats and replanning: guide/threats.md
      - Detection and risk: guide/detection.md
      - Maps and export: guide/maps.md
      - Campaigns and Dask: guide/campaigns.md
      - Many flights in lockstep: guide/batch.md
      - Reproducing the paper: guide/paper.md
      - Reproducibility: guide/reproducibility.md
      - Risk as a budget: guide/risk.md
      - Learning environments: guide/learning.md
      - Training PPO: guide/train-ppo.md
      - The planner page: guide/serve.md
  - Concepts:
      - Architecture: architecture.md
      - The model: concepts/model.md
      - The world and radars: concepts/world.md
      - The planner: concepts/planner.md
      - IT-ASMC: concepts/itasmc.md
      - The LPV-MPC: concepts/mpc.md
      - The CBF filter: concepts/cbf.md
      - Detection: concepts/detection.md
  - API reference:
      - reference/index.md
      - Scenarios: reference/scenario.md
      - World: reference/world.md
      - Planning: reference/planning.md
      - Vehicle: reference/vehicle.md
      - Control: reference/control.md
      - Flight: reference/flight.md
      - Errors: reference/errors.md
      - Models: reference/models.md
      - Pipeline, campaigns, export: reference/tools.md
  - Scenario reference: scenario.md
  - Benchmarks: BENCHMARKS.md
  - Results: results.md
  - Decisions: decisions/index.md
  - Changelog: changelog.md
  - Contributing: contributing.md
