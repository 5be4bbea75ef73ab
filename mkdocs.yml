site_name: sweeper-env
site_description: Obstacle avoidance under turning constraints, a Gymnasium benchmark with an exact analytic planner as its yardstick
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            heading_level: 2
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
nav:
  - Home: index.md
  - Environments:
      - envs/index.md
      - sweeper_env/Sweeper-v0: envs/Sweeper-v0.md
      - sweeper_env/SweeperOA-v0: envs/SweeperOA-v0.md
      - sweeper_env/SweeperOB-v0: envs/SweeperOB-v0.md
      - sweeper_env/SweeperOC-v0: envs/SweeperOC-v0.md
      - sweeper_env/SweeperTour-v0: envs/SweeperTour-v0.md
      - sweeper_env/SweeperRandom-v0: envs/SweeperRandom-v0.md
      - sweeper_env/SweeperScenes-v0: envs/SweeperScenes-v0.md
      - sweeper_env/SweeperScenesDense-v0: envs/SweeperScenesDense-v0.md
      - sweeper_env/SweeperMoving-v0: envs/SweeperMoving-v0.md
      - The environment in depth: environment.md
      - The vector env: vector.md
  - The planner: planner.md
  - Scene files: scenes.md
  - Moving obstacles: moving.md
  - Agents, training and evaluation: agents.md
  - Other trainers: trainers.md
  - Sweeps: sweeps.md
  - Results:
      - results/index.md
      - The generalist: results/generalist.md
      - The scene generalist: results/scenes.md
      - Among moving obstacles: results/moving.md
      - The generalist's first recipe: results/generalist-2026-11.md
      - The tour: results/tour.md
  - Benchmarks: benchmarks.md
  - Errors and guarantees: guarantees.md
  - Architecture: architecture.md
  - Tests: tests.md
  - API reference: api.md
exclude_docs: |
  results/*.json
  make_env_pages.py
