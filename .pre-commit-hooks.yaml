# pre-commit hooks shipped by hybond (https://pre-commit.com): other
# repositories run `hybond lint` on their bond-graph model files. Narrow the
# files in your .pre-commit-config.yaml, e.g. `files: ^models/.*\.ya?ml$`,
# since not every YAML file is a model. See docs/lint-codes.md.
- id: hybond-lint
  name: hybond lint (bond-graph causality)
  description: Causality lint of hybond model files in every mode (conflicts, under-determined junctions, derivative causality, algebraic loops)
  entry: hybond lint
  language: python
  types: [yaml]
- id: hybond-lint-strict
  name: hybond lint --strict (warnings are errors)
  description: As hybond-lint, failing on warnings (derivative causality, algebraic loops) too
  entry: hybond lint --strict
  language: python
  types: [yaml]
