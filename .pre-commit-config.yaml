# The same checks as `make lint` (minus mypy), run from the project's own venv, so the hook
# versions are the ones pyproject.toml pins and nothing is downloaded.  Set up with `make`.
#   .venv/bin/pre-commit run --files <paths>   check what you touched (never stashes)
#   .venv/bin/pre-commit install               run on every commit (see CONTRIBUTING.md first)
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      - id: lint-imports
        name: import-linter contracts (pyproject.toml [tool.importlinter])
        entry: .venv/bin/lint-imports
        language: system
        types: [python]
        pass_filenames: false
