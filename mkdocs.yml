site_name: tacit
site_description: Learn what matters in a task from one demonstration and replay it on a robot arm.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
hooks:
  - scripts/mkdocs_namespace.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [build/namespace]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: google
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Guides:
      - Demonstrations and perception: guide/perception.md
      - What tacit notices in a recording: guide/first-day.md
      - Feature detection: guide/features.md
      - Batch and tune: guide/batch.md
      - The oracle and the task spec: guide/oracle.md
      - Phases and details: phases.md
      - Reconstruction: guide/reconstruction.md
      - Collisions: collisions.md
      - Efforts, export and edited tasks: guide/export.md
      - Viewer: guide/viewer.md
      - The time a user waits: walltime.md
      - Adding a feature kind or a constraint kind: guide/extending.md
  - Formats and command line: formats.md
  - Speed: speed.md
  - API reference:
      - tacit (the pipeline): reference/api.md
      - Features and the spec: reference/features.md
      - Reconstruction: reference/reconstruction.md
      - Robots: reference/robots.md
