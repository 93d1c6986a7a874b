"""Build: writing generated files safely, their stamps checked, depfiles, batches of specs.

Takes `GeneratedFile`s and an output location; gives files on disk written atomically (writer), the check
that a compile would change nothing (uptodate), Make rules and the report that decides the exit code
(buildmeta), and compiles of several specs at once (batch).
"""
