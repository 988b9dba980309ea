site_name: mm-lab
site_description: A browser lab for adaptive motion/force control of a nonholonomic mobile manipulator
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
not_in_nav: |
  figures/report.md
hooks:
  - docs/hooks.py
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: sphinx
nav:
  - Home: index.md
  - Students:
      - The live app: app.md
      - Write your own controller: controller.md
      - Lessons: lessons.md
      - In Jupyter: notebook.md
  - Teachers:
      - Teaching with mm-lab: classroom.md
      - Exercises and grading: grading.md
      - Sweeps: sweeps.md
      - Publish a run: publish.md
  - Reference:
      - Headless runs: run.md
      - Command line: cli.md
      - Controller API: api.md
  - The paper's figures: paper.md
  - Performance: performance.md
  - Architecture: architecture.md
