# The same checks as .ci/run, with the tools of the project's venv (pip install -e ".[dev]"; no hook repository
# is fetched): pre-commit install, then every commit runs them on the files it changes.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: mypy
        name: mypy (grasp_env, learners)
        entry: mypy
        language: system
        pass_filenames: false
        files: ^(grasp_env|learners)/
