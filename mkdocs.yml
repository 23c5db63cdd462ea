site_name: ftsmc_pin
site_description: Fixed-time sliding mode control with a fixed-time disturbance observer, on Pinocchio
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false
exclude_docs: |
  _gen/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  nav:
    omitted_files: warn
    not_found: warn
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy
extra_css:
  - stylesheets/extra.css
hooks:
  - docs/_gen/hooks.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_signature_annotations: false
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The paper in code:
      - Equations and choices: paper.md
      - Paper notes: paper-notes.md
  - Guides:
      - Your robot: robots.md
      - How a URDF is read: your-robot.md
      - Change the controller: controller.md
      - End-effector paths: task-space.md
      - Check it on MuJoCo: mujoco.md
      - Robustness campaigns: campaign.md
      - Tuning against a spec: tune.md
  - Reference:
      - Scenario files: scenario-reference.md
      - Command line: cli.md
      - Outputs, interrupts and errors: outputs.md
      - API: api.md
  - Results:
      - Examples 1 and 2, fixed-time study: results.md
      - Sampling and discretization: sampling.md
      - Speed: speed.md
      - Compile cache: compile-cache.md
  - Architecture: architecture.md
  - Tour notebook: notebook.md
