# The same gates CI runs (tests/test_quality_gates.py), with the tools pinned in the `test`
# extra: `pip install -e '.[test]' && pre-commit install`.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
        files: ^(src|tests|benchmarks)/
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
        files: ^(src|tests|benchmarks)/
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
        files: ^src/
