"""Front end: the spec as written, checked, with positions kept for errors.

Takes the bytes of a YAML spec; gives a frozen `Spec` (treeringc.frontend.spec) whose every value remembers
its file, line and column. It owns the YAML reader that keeps positions (yamltree), the expression language
(expr: spec text is parsed by our own parser, never passed to eval or sympify), the rules for names that
must work in every target (names), the reading of each section of a spec (reader, which calls read_dynamics,
read_laws and read_requests over the helpers of read_nodes), the types read into (spec_types, re-exported by
spec beside load_spec) and the JSON Schema of the format (schema).
"""
