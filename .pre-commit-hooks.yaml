# pre-commit hooks shipped by hybond (https://pre-commit.com): other
# repositories run `hybond lint` on their bond-graph model files. The default
# pattern takes YAML files outside scenarios/ and campaigns/ directories
# (scenario and campaign files are not models; `hybond lint` skips them with
# a note anyway). Narrow it with `files:` in your .pre-commit-config.yaml when
# other YAML files live beside the models. See docs/lint-codes.md.
- id: hybond-lint
  name: hybond lint (bond-graph causality)
  description: Causality lint of hybond model files in every mode (conflicts, under-determined junctions, derivative causality, algebraic loops, suspicious values)
  entry: hybond lint
  language: python
  types: [yaml]
  exclude: (^|/)(scenarios|campaigns|\.[^/]+)/
- id: hybond-lint-strict
  name: hybond lint --strict (warnings are errors)
  description: As hybond-lint, failing on warnings (derivative causality, algebraic loops, suspicious values) too
  entry: hybond lint --strict
  language: python
  types: [yaml]
  exclude: (^|/)(scenarios|campaigns|\.[^/]+)/
- id: hybond-lint-system
  name: hybond lint (the installed hybond, no hook environment)
  description: As hybond-lint, with the hybond found on PATH (a CI image or a developer venv); builds nothing
  entry: hybond lint
  language: system
  types: [yaml]
  exclude: (^|/)(scenarios|campaigns|\.[^/]+)/
