# pre-commit (https://pre-commit.com) hooks of treeringc. treeringc has no public repository: in a project's
# .pre-commit-config.yaml either name a clone by its path, with one of its commits or tags,
#   - repo: ../treeringc
#     rev: <a commit or tag of that clone>
#     hooks:
#       - id: treeringc-check
#         args: [specs/dubins.yaml, --lang, c, -o, src/generated]
# or use a `repo: local` hook with `entry: treeringc compile --check` and `language: system` (the treeringc
# installed from a clone or a wheel); args are the specs and options of your compile. See docs/build.md.
- id: treeringc-check
  name: treeringc outputs are up to date
  description: Fail when a checked-in moment propagator differs from what `treeringc compile` would write now.
  entry: treeringc compile --check
  language: python
  pass_filenames: false
  files: \.(ya?ml|jinja|py|h|c|hpp)$
