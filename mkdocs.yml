site_name: bodyimage
site_description: Toolkit and simulator for musculoskeletal humanoids
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
use_directory_urls: false
theme:
  name: material
  font: false
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/hooks/griffe_docstrings.py:DocstringConventions
            docstring_style: google
            filters: public
            show_submodules: false
            show_root_heading: true
            heading_level: 1
            show_root_full_path: true
            members_order: source
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
extra_css:
  - stylesheets/extra.css
hooks:
  - docs/hooks/site.py
watch:
  - src/bodyimage
  - examples
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - attr_list
  - tables
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences
nav:
  - Home: index.md
  - Guides:
      - Architecture: architecture.md
      - Robot descriptions: robot.md
      - File formats: formats.md
      - Experiments: experiments.md
  - Examples: examples.md
  - API reference:
      - api/index.md
      - bodyimage.posture: api/posture.md
      - bodyimage.robot: api/robot.md
      - bodyimage.sim: api/sim.md
      - bodyimage.selfimage: api/selfimage.md
      - bodyimage.control: api/control.md
      - bodyimage.vision: api/vision.md
      - bodyimage.loop: api/loop.md
      - bodyimage.experiments: api/experiments.md
      - bodyimage.envs: api/envs.md
      - bodyimage.report: api/report.md
