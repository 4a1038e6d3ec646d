# pre-commit hooks: the same checks as .ci/run (ruff format, ruff lint, mypy), configured in pyproject.toml.
# Install once with `pip install -e ".[dev]" && pre-commit install`. Local hooks run the tools of the
# environment, so the versions are those pyproject.toml's dev extra pins, and no hook download is needed.
repos:
  - repo: local
    hooks:
      - id: ruff-format
        name: ruff format
        entry: python -m ruff format
        language: system
        types: [python]
      - id: ruff-check
        name: ruff check
        entry: python -m ruff check --fix
        language: system
        types: [python]
      - id: mypy
        name: mypy
        entry: python -m mypy
        language: system
        types: [python]
        pass_filenames: false
