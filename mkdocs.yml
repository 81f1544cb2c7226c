site_name: grasp-features
site_description: >-
  A Gymnasium grasping environment on pybullet and a grasp learner with Grasping Features: baseline training,
  transfer with the CNN frozen and continual learning with online EWC.
docs_dir: docs
strict: true
validation:
  links:
    anchors: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            separate_signature: true
            show_signature_annotations: true
            merge_init_into_class: true

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments:
      - GraspTuple-v0: envs/grasp-tuple.md
      - GraspClear-v0: envs/grasp-clear.md
  - Conventions: conventions.md
  - Guides:
      - Collecting data: guides/collect.md
      - Training: guides/train.md
      - Teaching a new object: guides/teach.md
      - Continual sequences: guides/continual.md
      - Clutter and clearing: guides/clutter.md
      - Many machines (Ray): guides/ray.md
      - Exporting (LeRobot, Minari): guides/export.md
      - Reinforcement learning (SB3): guides/sb3.md
      - Your own objects: guides/custom-objects.md
      - From simulation to a real robot: guides/sim-to-real.md
      - Benchmarks: guides/benchmarks.md
  - Reproducing the paper: reproducing.md
  - Results: results/index.md
  - API reference:
      - grasp_env.envs: reference/envs.md
      - grasp_env.sim: reference/sim.md
      - grasp_env.collection: reference/collection.md
      - grasp_env.objects: reference/objects.md
      - grasp_env.store: reference/store.md
      - learners.model: reference/model.md
      - learners.training: reference/training.md
      - learners.continual: reference/continual.md
      - learners.evaluation: reference/evaluation.md
      - learners.experiment: reference/experiment.md
      - learners.rl: reference/rl.md
  - Design notes:
      - design/index.md
      - Conventions: design/conventions.md
      - Simulation: design/simulation.md
      - Grasping: design/grasping.md
      - Scenes: design/scenes.md
      - Objects: design/objects.md
      - Generated objects: design/generated_objects.md
      - Policies: design/policies.md
      - Collection: design/collection.md
      - Workers: design/workers.md
      - Clearing: design/clearing.md
      - Store: design/store.md
      - Scripts and configs: design/cli.md
      - Network: design/network.md
      - Loss: design/loss.md
      - Training: design/training.md
      - Continual strategies: design/continual.md
      - Evaluation: design/evaluation.md
      - Teaching: design/teaching.md
      - RL agents and memory: design/rl_memory.md
      - Benchmarks: design/benchmarks.md
  - Changelog: changelog.md
