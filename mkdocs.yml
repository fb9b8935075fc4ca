site_name: slamviz
site_description: See how 2D landmark EKF-SLAM thinks, every predict and update step, in Rerun
docs_dir: docs
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The course homework: course.md
  - The model: model.md
  - Teaching and grading: teaching.md
  - The tour notebook: tour.ipynb
  - Recordings: recordings.md
  - Scale and section 3.3: scale.md
  - Data association: association.md
  - Range-only and bearing-only: models.md
  - Studies, sweeps and Monte Carlo: studies.md
  - Consistent EKF-SLAM: consistency.md
  - Filter vs smoother: smoother.md
  - Datasets and formats: datasets.md
  - With other tools: interop.md
  - Command line: cli.md
  - Python API: api.md
  - Architecture and extending: architecture.md
  - Gallery: gallery/README.md
exclude_docs: |
  gallery.py
hooks:
  - docs_hooks/cli_reference.py
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include_source: true
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 3
