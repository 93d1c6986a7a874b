# pre-commit (https://pre-commit.com) hooks of treeringc. Use in a project's .pre-commit-config.yaml:
#   - repo: https://github.com/treeringc/treeringc
#     rev: v0.1.0
#     hooks:
#       - id: treeringc-check
#         args: [specs/dubins.yaml, --lang, c, -o, src/generated]
# (the specs and options of your compile); see docs/build.md.
- id: treeringc-check
  name: treeringc outputs are up to date
  description: Fail when a checked-in moment propagator differs from what `treeringc compile` would write now.
  entry: treeringc compile --check
  language: python
  pass_filenames: false
  files: \.(ya?ml|jinja|py|h|c|hpp)$
