site_name: tendax
site_description: A differentiable, vectorised JAX simulator of tendons and muscle-tendon units
docs_dir: docs
# scripts that live beside the pages but are not part of the site
exclude_docs: |
  make_figures.py
  check_math.js
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Models:
      - String model [P14]: string.md
      - String sweep figures [P14]: figures.md
      - Multiscale tendon [M12]: tendon.md
      - Hill muscle [M12]: muscle.md
      - Muscle-tendon unit [M12]: mtu.md
      - Figures: gallery.md
      - OpenSim models: opensim.md
  - Parameter grids: grid.md
  - Calibration: calibration.md
  - Examples (notebooks):
      - 01 String sweep [P14]: notebooks/01_string_sweep.md
      - 02 Multiscale tendon [M12]: notebooks/02_multiscale_tendon.md
      - 03 Fixed-end contraction [M12]: notebooks/03_mtu_fixed_end.md
      - 04 Calibration: notebooks/04_calibration.md
      - 05 Fitting an oscillatory record: notebooks/05_string_fit.md
      - 06 Gradients through the solvers: notebooks/06_gradients.md
      - 07 An OpenSim muscle: notebooks/07_opensim.md
      - 08 Tendon damage and rupture: notebooks/08_tendon_damage.md
      - 09 Collagen microstructure in an OpenSim model: notebooks/09_opensim_microstructure.md
  - API reference:
      - Overview: api/index.md
      - tendax.string: api/string.md
      - tendax.tendon: api/tendon.md
      - tendax.muscle: api/muscle.md
      - tendax.mtu: api/mtu.md
      - tendax.dynamics: api/dynamics.md
      - tendax.calibrate: api/calibrate.md
      - tendax.grid: api/grid.md
      - tendax.solvers: api/solvers.md
      - tendax.plot: api/plot.md
  - Benchmarks: performance.md
  - Command line: cli.md

# Broken links and anchors between pages are errors (strict turns warnings into errors).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true

# Equations: arithmatex (generic) leaves \( \) / \[ \] in class "arithmatex" for MathJax 3.
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

hooks:
  - mkdocs_hooks.py

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_root_heading: false
            show_root_full_path: true
            heading_level: 2
            show_source: false
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
