site_name: quadturn
site_description: Turning control for trotting quadrupeds (Lee & Park) as an FMI Co-Simulation FMU, on DART physics
docs_dir: docs
site_dir: reports/site
strict: true
theme:
  name: readthedocs
  navigation_depth: 3
extra_css: [css/extra.css]
hooks:
  - scripts/docs_hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - fenced_code
nav:
  - Home: index.md
  - Tutorials:
      - First run and report: tutorials/first-run.md
      - Your own scenario: tutorials/own-scenario.md
      - Your own robot: tutorials/own-robot.md
      - A sweep on a cluster: tutorials/sweep-on-cluster.md
  - How-to guides:
      - Install without a checkout: how-to/install.md
      - Take the FMU to another tool: how-to/fmu-in-other-tools.md
      - Checkpoint and fork a run: how-to/checkpoint-and-fork.md
      - Sensors and actuators: how-to/sensors-and-actuators.md
      - Interpret the report: how-to/interpret-the-report.md
      - The 3D replay: replay.md
  - Reference:
      - Command line: reference/cli.md
      - Scenario files: reference/scenario.md
      - Sweep files: reference/sweep.md
      - Controller FMU variables: reference/fmu-variables.md
      - Exit codes: reference/exit-codes.md
      - File formats and time stamps: reference/file-formats.md
      - Bad input, signals and files: reference/reliability.md
      - FMI support of the master: reference/fmi-support.md
  - Background:
      - Design: background/design.md
      - The paper's method: background/method.md
      - What DART needed beyond the paper: background/dart.md
      - Results: background/results.md
      - Turning envelope: background/envelope.md
      - Robustness on random terrain: background/robustness.md
      - Plant fidelity, sensing, motors: background/fidelity.md
      - Performance: background/performance.md
  - Development: development.md
