site_name: vgt7sim
site_description: A MuJoCo-validated simulator of the VGT-7 redundant hybrid manipulator
repo_url: https://github.com/vgt7sim/vgt7sim
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
exclude_docs: |
  data/
  figures/renders/README.md
not_in_nav: |
  stiffness.md
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guides:
      - vgt7sim run: guide/run.md
      - vgt7sim analyze: guide/analyze.md
      - vgt7sim render, view, export: guide/replay.md
      - vgt7sim mismatch: guide/mismatch.md
      - vgt7sim calibrate: guide/calibrate.md
      - vgt7sim identify: guide/identify.md
      - info, mjcf, crosscheck: guide/other.md
      - Gymnasium environments: guide/gym.md
      - Errors: errors.md
  - Your own parts:
      - A controller: extending/controller.md
      - A task: extending/task.md
      - A hardware file: extending/hardware.md
      - A path file: extending/path-file.md
  - Results:
      - The paper's case studies: results/case-studies.md
      - The disturbance observer: results/observer.md
      - SCM with bounded forces: results/scm-smooth.md
      - The GA beside the loop: results/ga.md
      - Drilling: results/drilling.md
      - Force-optimal plans: results/force-plans.md
      - Hardware: results/hardware.md
      - The drive train: results/drive.md
      - The floor: results/bound.md
      - Tasks within the drives: results/feasibility.md
      - Mismatch studies: results/mismatch.md
      - Calibration: results/calibration.md
  - Validation:
      - What the tests assert: validation.md
      - Convergence in the time step: timestep.md
  - Architecture:
      - Layout: architecture/layout.md
      - A run built from parts: architecture/parts.md
      - Design notes: architecture/design.md
  - Performance: performance.md
  - Development: development.md
