# The documentation site: `pip install -e ".[docs]"`, then `mkdocs serve` (a local preview)
# or `mkdocs build --strict --site-dir DIR` (CI builds it so: a broken link, a missing
# anchor or a page left out of the nav fails the build).
#
# Three hooks (docs/hooks/) fill the pages at build time; nothing they make is kept in git:
# - commands.py: docs/commands.md's reference, typer's own Markdown of the liftbench app,
#   so it is what `liftbench COMMAND --help` says;
# - bench_tables.py: docs/performance.md's tables, from the `liftbench bench` CSVs in
#   docs/data/bench/ (replace a CSV, rebuild);
# - figures.py: the figures stay in results/figures/ (in git beside the results, and shown
#   by README.md); pages link them by their repository path (../results/figures/NAME.png)
#   and the hook publishes them as figures/NAME.png and points the links there.
site_name: liftbench
site_description: A benchmark of mesoscopic traffic models against SUMO micro and kinematic-wave theory
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
exclude_docs: |
  hooks/
  data/
hooks:
  - docs/hooks/commands.py
  - docs/hooks/bench_tables.py
  - docs/hooks/figures.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
nav:
  - Home: index.md
  - Using it:
      - Scenarios and kinds: scenarios.md
      - Your own network: own-network.md
      - Parameter presets: presets.md
      - Commands: commands.md
  - The models:
      - Overview: models/index.md
      - SUMO's micro and meso: models/sumo.md
      - LIFT: models/lift.md
      - Junctions: models/junctions.md
      - lwr: models/lwr.md
      - uxsim: models/uxsim.md
  - Findings: findings.md
  - Methods:
      - Calibration: calibration.md
      - Sweeps and clusters: sweeps.md
  - Running it:
      - The results store: results-store.md
      - Performance: performance.md
      - Reliability promises: reliability.md
      - Known SUMO issues: known-sumo-issues.md
  - Code layout: layout.md
